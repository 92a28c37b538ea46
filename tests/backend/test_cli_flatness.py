"""``laseralign flatness``: JSON output, the summary, drift rows and clear errors for bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import backend.cli as cli
from api_schema.flatness import FlatnessResult

BUMP_MM = 0.05
REGISTERED_COMMANDS = list(cli.COMMANDS)  # before the fixture narrows it


@pytest.fixture(autouse=True)
def only_flatness(monkeypatch):
    """Run main() with just this command, so the tests do not depend on the other sub-commands."""
    monkeypatch.setattr(cli, "COMMANDS", ["flatness"])


def write_csv(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def bump_rows() -> list[str]:
    """3x3 grid measured in serpentine order, tilted, with a bump on the centre point (data row 4)."""
    rows = []
    for k in range(9):
        col = k % 3 if (k // 3) % 2 == 0 else 2 - k % 3
        x, y = 100.0 * col, 100.0 * (k // 3)
        rows.append(f"{x},{y},{0.001 * x + (BUMP_MM if k == 4 else 0.0)}")
    return rows


@pytest.fixture
def bump_csv(tmp_path) -> Path:
    return write_csv(tmp_path / "points.csv", "x_mm,y_mm,height_mm", bump_rows())


def run_json(capsys, *argv) -> dict:
    assert cli.main(["flatness", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def run_error(capsys, *argv) -> str:
    assert cli.main(["flatness", *map(str, argv)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("laseralign flatness: error: ")
    return err


def test_flatness_is_a_registered_command():
    assert "flatness" in REGISTERED_COMMANDS


@pytest.mark.parametrize(
    "extra", [["--reference", "least-squares"], ["--reference", "three-point", "--ref-points", "0,2,6"],
              ["--reference", "minimum-zone"]]
)
def test_json_has_the_contract_keys_and_the_bump_flatness(capsys, bump_csv, extra):
    doc = run_json(capsys, bump_csv, *extra)
    assert {"flatness_mm", "plane", "deviations_mm", "contact_points"} <= doc.keys()
    assert {"a", "b", "c_mm", "slope_x_mm_per_m", "slope_y_mm_per_m"} <= doc["plane"].keys()
    assert doc["flatness_mm"] == pytest.approx(BUMP_MM)
    assert doc["plane"]["slope_x_mm_per_m"] == pytest.approx(1.0)
    assert len(doc["deviations_mm"]) == 9
    FlatnessResult.model_validate(doc)


def test_least_squares_contact_points_are_the_highest_and_lowest_rows(capsys, tmp_path):
    rows = bump_rows()
    rows[7] = "100.0,200.0,-0.03"  # a clear lowest point
    doc = run_json(capsys, write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", rows))
    assert doc["upper_contact_points"] == [4]
    assert doc["lower_contact_points"] == [7]
    assert doc["contact_points"] == [4, 7]


def test_three_point_json_echoes_the_reference_rows(capsys, bump_csv):
    doc = run_json(capsys, bump_csv, "--reference", "three-point", "--ref-points", "0, 2, 6")
    assert doc["ref_points"] == [0, 2, 6]
    assert [doc["deviations_mm"][i] for i in (0, 2, 6)] == pytest.approx([0, 0, 0], abs=1e-12)


def test_columns_may_come_in_any_order_with_extra_columns(capsys, tmp_path):
    rows = [",".join(["p", *reversed(r.split(","))]) for r in bump_rows()]
    doc = run_json(capsys, write_csv(tmp_path / "p.csv", "label,height_mm,y_mm,x_mm", rows))
    assert doc["flatness_mm"] == pytest.approx(BUMP_MM)


def test_tolerance_and_u_mm_column_give_pass_fail_with_uncertainty(capsys, tmp_path):
    rows = [f"{r},0.001" for r in bump_rows()]
    path = write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm,u_mm", rows)
    doc = run_json(capsys, path, "--reference", "minimum-zone", "--tolerance-mm", "0.0505", "--samples", "100")
    assert doc["passed"] is True
    assert doc["u_flatness_mm"] > 0
    assert doc["near_limit"] is True  # 0.5 um margin against u = O(1 um)
    assert doc["expanded_uncertainty_mm"] == pytest.approx(2 * doc["u_flatness_mm"])


def test_uncertainty_option_applies_to_every_point(capsys, bump_csv):
    doc = run_json(capsys, bump_csv, "--uncertainty-mm", "0.001", "--uncertainty-method", "linear")
    assert doc["uncertainty_method"] == "linear" and doc["u_flatness_mm"] > 0


def test_human_readable_summary(capsys, bump_csv):
    assert cli.main(["flatness", str(bump_csv), "--tolerance-mm", "0.04"]) == 0
    out = capsys.readouterr().out
    assert "flatness        0.050000 mm" in out
    assert "FAIL" in out


def test_drift_rows_are_used_and_corrected(capsys, tmp_path):
    rows = bump_rows()
    rate = 1e-3  # mm per row; along the serpentine path it is no plane, so it changes the flatness
    drifted = [f"{r.rsplit(',', 1)[0]},{float(r.rsplit(',', 1)[1]) + rate * k}" for k, r in enumerate(rows)]
    drifted.append(f"0.0,0.0,{rate * 9}")  # row 9: point 0 read again at the end
    path = write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", drifted)
    doc = run_json(capsys, path, "--reference", "minimum-zone", "--drift", "correct")
    assert doc["drift"]["drift_mm"] == pytest.approx(9 * rate)
    assert doc["point_rows"] == list(range(9))
    assert doc["flatness_mm"] == pytest.approx(BUMP_MM)
    raw = run_json(capsys, path, "--reference", "minimum-zone", "--drift", "report")
    assert raw["flatness_mm"] != pytest.approx(BUMP_MM)


def test_console_script_prints_json(bump_csv):
    script = Path(sys.executable).with_name("laseralign")
    if not script.exists():
        script = shutil.which("laseralign")
    assert script, "laseralign console script is not installed"
    proc = subprocess.run([str(script), "flatness", str(bump_csv), "--reference", "minimum-zone", "--json"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["flatness_mm"] == pytest.approx(BUMP_MM)


# ---------------------------------------------------------------- errors


def test_missing_file_is_named(capsys, tmp_path):
    assert "no such points file" in run_error(capsys, tmp_path / "nope.csv")


def test_missing_column_is_named(capsys, tmp_path):
    path = write_csv(tmp_path / "p.csv", "x_mm,y_mm,z_mm", ["0,0,0", "1,0,0", "0,1,0"])
    assert "missing column 'height_mm'" in run_error(capsys, path)


def test_missing_header_is_reported(capsys, tmp_path):
    path = write_csv(tmp_path / "p.csv", "0,0,0", ["1,0,0", "0,1,0"])
    assert "no header row" in run_error(capsys, path)


def test_non_numeric_cell_names_row_and_column(capsys, tmp_path):
    rows = bump_rows()
    rows[2] = "200.0,0.0,abc"
    err = run_error(capsys, write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", rows))
    assert "non-numeric value 'abc' in column height_mm, data row 2 (line 4)" in err


def test_nan_cell_names_row_and_column(capsys, tmp_path):
    rows = bump_rows()
    rows[5] = "200.0,nan,0.0"
    err = run_error(capsys, write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", rows))
    assert "NaN value in column y_mm, data row 5" in err


def test_fewer_than_three_points(capsys, tmp_path):
    path = write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", ["0,0,0", "1,0,0"])
    assert "need at least 3 points, got 2" in run_error(capsys, path)


def test_duplicate_points_name_both_rows(capsys, tmp_path):
    rows = bump_rows()
    rows.append("100.0,100.0,0.0")
    err = run_error(capsys, write_csv(tmp_path / "p.csv", "x_mm,y_mm,height_mm", rows))
    assert "duplicate points: data rows 4 and 9" in err


def test_three_point_needs_ref_points(capsys, bump_csv):
    assert "needs --ref-points" in run_error(capsys, bump_csv, "--reference", "three-point")


@pytest.mark.parametrize("refs", ["0,2", "a,b,c", "0,2,-6", "0;2;6"])
def test_malformed_ref_points(capsys, bump_csv, refs):
    err = run_error(capsys, bump_csv, "--reference", "three-point", "--ref-points", refs)
    assert "--ref-points must be three comma-separated" in err


def test_ref_points_out_of_range(capsys, bump_csv):
    err = run_error(capsys, bump_csv, "--reference", "three-point", "--ref-points", "0,2,9")
    assert "row 9 is not a measured point" in err


def test_collinear_ref_points(capsys, bump_csv):
    err = run_error(capsys, bump_csv, "--reference", "three-point", "--ref-points", "0,1,2")
    assert "collinear" in err


def test_drift_without_a_revisit(capsys, bump_csv):
    assert "measured again" in run_error(capsys, bump_csv, "--drift", "report")

