"""``laseralign shims``: the JSON document, the summary, and clear errors naming the bad row."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import backend.cli as cli
from api_schema.shims import ShimsResult

REGISTERED_COMMANDS = list(cli.COMMANDS)
HEADER = "x_mm,y_mm,height_mm,label"
FEET = ["0,0,0.10,A", "1000,0,0.30,B", "1000,600,-0.05,C", "0,600,0.20,D"]


@pytest.fixture(autouse=True)
def only_shims(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", ["shims"])


def write_csv(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


@pytest.fixture
def feet_csv(tmp_path) -> Path:
    return write_csv(tmp_path / "feet.csv", HEADER, FEET)


def run_json(capsys, *argv) -> dict:
    assert cli.main(["shims", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def run_error(capsys, *argv) -> str:
    assert cli.main(["shims", *map(str, argv)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("laseralign shims: error: ")
    return err


def test_shims_is_a_registered_command():
    assert "shims" in REGISTERED_COMMANDS


def test_json_document_has_the_issue_fields_and_validates(capsys, feet_csv):
    doc = run_json(capsys, feet_csv)
    assert {"shims_mm", "total_mm", "plane", "residual_mm"} <= doc.keys()
    ShimsResult.model_validate(doc)
    assert doc["reference"] == "minimum-shim"
    assert doc["total_mm"] == pytest.approx(0.45, abs=1e-9)
    assert doc["shims_mm"] == pytest.approx([0.1, 0.0, 0.35, 0.0], abs=1e-9)
    assert doc["residual_mm"] == [0.0] * 4
    assert doc["labels"] == ["A", "B", "C", "D"]
    heights = [0.10, 0.30, -0.05, 0.20]
    xy = [(0, 0), (1000, 0), (1000, 600), (0, 600)]
    pl = doc["plane"]
    for (x, y), h, s in zip(xy, heights, doc["shims_mm"], strict=True):
        assert h + s == pytest.approx(pl["a"] * x + pl["b"] * y + pl["c_mm"], abs=1e-9)


def test_shim_set_gives_stacks_and_residuals(capsys, feet_csv):
    doc = run_json(capsys, feet_csv, "--shim-set", "0.05,0.1,0.2,0.5,1.0")
    assert doc["shims_mm"] == pytest.approx([0.1, 0.0, 0.35, 0.0], abs=1e-9)  # reachable exactly
    assert doc["pieces_mm"] == [[0.1], [], [0.2, 0.1, 0.05], []]
    doc = run_json(capsys, feet_csv, "--shim-set", "0.2,0.5")
    # ideal 0.1 -> 0.0 or 0.2 equally near: no shim (fewer pieces); ideal 0.35 -> 0.4 (0.2 + 0.2)
    assert doc["shims_mm"] == pytest.approx([0.0, 0.0, 0.4, 0.0])
    assert doc["residual_mm"] == pytest.approx([-0.1, 0.0, 0.05, 0.0], abs=1e-9)
    assert doc["max_abs_residual_mm"] == pytest.approx(0.1, abs=1e-9)


def test_three_point_and_least_squares_references(capsys, feet_csv):
    tp = run_json(capsys, feet_csv, "--reference", "three-point", "--ref-points", "0,1,3")
    assert tp["ref_points"] == [0, 1, 3]
    assert tp["shims_mm"] == pytest.approx([0.0, 0.0, 0.45, 0.0], abs=1e-9)
    ls = run_json(capsys, feet_csv, "--reference", "least-squares")
    assert min(ls["shims_mm"]) == pytest.approx(0.0, abs=1e-12)
    assert ls["total_mm"] >= 0.45 - 1e-9


def test_summary_names_each_foot(capsys, feet_csv):
    assert cli.main(["shims", str(feet_csv), "--shim-set", "0.05,0.1,0.2"]) == 0
    out = capsys.readouterr().out
    assert "foot      C" in out and "0.2 + 0.1 + 0.05" in out and "total      0.4500 mm" in out


@pytest.mark.parametrize("rows, match", [
    (["0,0,0.1,A", "1000,0,abc,B", "0,600,0.2,C"],
     r"non-numeric value 'abc' in column height_mm, foot row 1 \(line 3\)"),
    (["0,0,0.1,A", "1000,0,0.3,B", "0,600,nan,C"], r"NaN value in column height_mm, foot row 2 \(line 4\)"),
    (["0,0,0.1,A", "1000,0,0.3", "0,600,0.2,C"], r"foot row 1 \(line 3\) has 3 cells but the header has 4"),
    (["0,0,0.1,A", "1000,0,0.3,B"], "need at least 3 feet, got 2"),
    (["0,0,0.1,A", "1000,0,0.3,B", "0,0,0.2,C"], r"foot rows 0 and 2 have the same x_mm, y_mm \(0, 0\)"),
    (["0,0,0.1,A", "1000,0,0.3,B", "2000,0,0.2,C"], "collinear"),
])
def test_bad_rows_are_named(capsys, tmp_path, rows, match):
    err = run_error(capsys, write_csv(tmp_path / "f.csv", HEADER, rows))
    assert re.search(match, err), err


@pytest.mark.parametrize("argv, match", [
    (["--reference", "three-point"], "needs --ref-points"),
    (["--reference", "three-point", "--ref-points", "0,1,7"], r"row 7 is not a foot \(foot rows 0..3\)"),
    (["--ref-points", "0,1,2"], "only used with --reference three-point"),
    (["--shim-set", "0.1,x"], "'x' is not a number"),
    (["--shim-set", "0.1,0"], "positive"),
    (["--max-pieces", "2"], "only used with --shim-set"),
    (["--shim-set", "0.1", "--max-pieces", "0"], "max_pieces must be >= 1"),
])
def test_bad_options_are_named(capsys, feet_csv, argv, match):
    err = run_error(capsys, feet_csv, *argv)
    assert re.search(match, err), err


def test_missing_column_and_missing_file(capsys, tmp_path):
    assert "missing column 'height_mm'" in run_error(capsys, write_csv(tmp_path / "f.csv", "x_mm,y_mm,z", ["0,0,0"]))
    assert "no such feet file" in run_error(capsys, tmp_path / "nope.csv")
