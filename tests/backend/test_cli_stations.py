"""``laseralign merge-stations``: station CSV files from a synthetic floor (known truth, made here,
independent of the merge code) merge back to the truth within the noise; residuals at the noise
level; too few common points, collinear common points and bad files are refused by name."""

from __future__ import annotations

import json

import numpy as np
import pytest

import backend.cli as cli

NOISE_MM = 0.005


@pytest.fixture(autouse=True)
def only_stations(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ["stations"])


def floor_mm(x, y, phases):
    """A synthetic floor: long waves of about 0.2 mm over 20 m, plus a 50 µm dip."""
    return (0.12 * np.sin(2 * np.pi * x / 14000 + phases[0]) * np.cos(2 * np.pi * y / 9000 + phases[1])
            + 0.08 * np.sin(2 * np.pi * (x + y) / 23000 + phases[2])
            - 0.05 * np.exp(-((x - 11000) ** 2 + (y - 4000) ** 2) / 2e6))


def three_station_floor(seed, noise_mm=NOISE_MM):
    """A 21 m x 8 m floor on a 1 m grid from three stations overlapping by 3 columns (27 common points
    each); each station has its own plane (offset up to 2 mm, tilt up to 0.1 mm/m) and noise.
    Returns [(labels, x, y, h)] per station and the truth by label."""
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0, 2 * np.pi, 3)
    out, truth = [], {}
    for cols in (range(0, 9), range(6, 16), range(13, 22)):
        grid = [(c, r) for c in cols for r in range(9)]
        labels = [f"C{c}R{r}" for c, r in grid]
        x = np.array([c * 1000.0 for c, _ in grid])
        y = np.array([r * 1000.0 for _, r in grid])
        z = floor_mm(x, y, phases)
        truth.update(zip(labels, z, strict=True))
        a, b, c = rng.uniform(-2, 2), rng.uniform(-1e-4, 1e-4), rng.uniform(-1e-4, 1e-4)
        out.append((labels, x, y, z - (a + b * x + c * y) + rng.normal(0, noise_mm, len(x))))
    return out, truth


def write_station(path, labels, x, y, h):
    rows = ["label,x_mm,y_mm,height_mm"] + [f"{k},{a},{b},{c}" for k, a, b, c in zip(labels, x, y, h, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def run_json(capsys, files):
    assert cli.main(["merge-stations", *files, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("seed", [41, 42, 43])
def test_merged_heights_recover_the_floor_within_the_noise(tmp_path, capsys, seed):
    stations, truth = three_station_floor(seed)
    files = [write_station(tmp_path / f"s{k}.csv", *s) for k, s in enumerate(stations)]
    doc = run_json(capsys, files)
    assert [s["file"] for s in doc["stations"]] == files
    assert [s["n_shared"] for s in doc["stations"]] == [27, 54, 27]
    p = doc["points"]
    assert len(p) == 22 * 9
    # the merge lives in station 0's frame: compare after removing the one plane between the frames
    x, y = np.array([q["x_mm"] for q in p]), np.array([q["y_mm"] for q in p])
    err = np.array([q["height_mm"] - truth[q["label"]] for q in p])
    design = np.column_stack([np.ones_like(x), x, y])
    left = err - design @ np.linalg.lstsq(design, err, rcond=None)[0]
    assert np.sqrt(np.mean(left ** 2)) < 2 * NOISE_MM
    assert np.abs(left).max() < 6 * NOISE_MM


@pytest.mark.parametrize("seed", [51, 52])
def test_residuals_are_at_the_noise_level_and_vanish_without_noise(tmp_path, capsys, seed):
    stations, _ = three_station_floor(seed)
    doc = run_json(capsys, [write_station(tmp_path / f"s{k}.csv", *s) for k, s in enumerate(stations)])
    # a common point seen twice: residuals ±d/2 with d the difference of two noisy heights (std σ√2)
    assert 0.4 * NOISE_MM < doc["residual_rms_mm"] < 1.0 * NOISE_MM
    assert len(doc["residuals"]) == 2 * 27 * 2
    stations, _ = three_station_floor(seed, noise_mm=0.0)
    doc = run_json(capsys, [write_station(tmp_path / f"q{k}.csv", *s) for k, s in enumerate(stations)])
    assert doc["residual_rms_mm"] < 1e-9


def test_the_summary_names_each_station_and_the_residuals(tmp_path, capsys):
    stations, _ = three_station_floor(61)
    files = [write_station(tmp_path / f"s{k}.csv", *s) for k, s in enumerate(stations[:2])]
    assert cli.main(["merge-stations", *files]) == 0
    out = capsys.readouterr().out
    assert f"station 1 ({files[1]}): 27 common points" in out
    assert "merge residuals: rms" in out and "minimum-zone flatness" in out


def test_fewer_than_three_common_points_are_refused(tmp_path, capsys):
    a = write_station(tmp_path / "a.csv", ["A", "B", "C"], [0, 1000, 0], [0, 0, 1000], [0, 0, 0])
    b = write_station(tmp_path / "b.csv", ["A", "B", "X"], [0, 1000, 5000], [0, 0, 0], [1, 1, 1])
    assert cli.main(["merge-stations", a, b, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "station 0 shares 2 measured point(s)" in captured.err and "at least 3" in captured.err


def test_collinear_common_points_are_refused(tmp_path, capsys):
    a = write_station(tmp_path / "a.csv", ["A", "B", "C", "D"], [0, 1000, 2000, 0], [0, 0, 0, 1000], [0] * 4)
    b = write_station(tmp_path / "b.csv", ["A", "B", "C", "E"], [0, 1000, 2000, 0], [0, 0, 0, 5000], [1] * 4)
    assert cli.main(["merge-stations", a, b]) == 2
    assert "on a line" in capsys.readouterr().err


@pytest.mark.parametrize("content, match", [
    ("label,x_mm,height_mm\nA,0,0\n", "missing column 'y_mm'"),
    ("x_mm,y_mm,height_mm\n0,0,0\n", "missing column 'label'"),
    ("label,x_mm,y_mm,height_mm\nA,0,zero,0\n", "non-numeric value 'zero' in column y_mm, point row 0 (line 2)"),
    ("label,x_mm,y_mm,height_mm\nA,0,0,0\n,0,0,0\n", "point row 1 has an empty label"),
])
def test_bad_station_files_are_refused_naming_the_problem(tmp_path, capsys, content, match):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    good = write_station(tmp_path / "good.csv", ["A", "B", "C"], [0, 1000, 0], [0, 0, 1000], [0, 0, 0])
    assert cli.main(["merge-stations", good, str(bad), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert match in captured.err


def test_one_station_file_is_refused(tmp_path, capsys):
    good = write_station(tmp_path / "good.csv", ["A", "B", "C"], [0, 1000, 0], [0, 0, 1000], [0, 0, 0])
    assert cli.main(["merge-stations", good]) == 2
    assert "at least 2 station files" in capsys.readouterr().err
