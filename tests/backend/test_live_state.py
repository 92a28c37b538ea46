"""The LiveState of a live job (backend/analysis/live.py): the same shims as ``laseralign shims``."""

from __future__ import annotations

import json

import pytest

import backend.cli as cli
from backend.analysis.live import FootTrack, live_state, with_ages
from backend.analysis.shims import compute_shims

FEET = [("A", 0.0, 0.0, 0.10), ("B", 1000.0, 0.0, 0.30), ("C", 1000.0, 600.0, -0.05), ("D", 0.0, 600.0, 0.20)]


def tracks(heights=None):
    out = []
    for i, (label, x, y, h) in enumerate(FEET):
        f = FootTrack(label, x, y, i)
        f.update(h if heights is None else heights[i], 0.001, 10.0 + i, [(10.0, 0.0, -h)], 0.0)
        out.append(f)
    return out


@pytest.mark.parametrize("reference", ["minimum-shim", "least-squares", "three-point"])
def test_live_shims_equal_the_shims_cli(tmp_path, capsys, monkeypatch, reference):
    monkeypatch.setattr(cli, "COMMANDS", ["shims"])
    csv = tmp_path / "feet.csv"
    csv.write_text("x_mm,y_mm,height_mm,label\n" + "\n".join(f"{x},{y},{h},{lb}" for lb, x, y, h in FEET) + "\n")
    argv = ["shims", str(csv), "--reference", reference, "--shim-set", "0.05,0.1,0.2", "--json"]
    if reference == "three-point":
        argv += ["--ref-points", "0,1,2"]
    assert cli.main(argv) == 0
    expected = json.loads(capsys.readouterr().out)
    st = live_state(7, "running", tracks(), reference, 0.02, [0.05, 0.1, 0.2], t_s=20.0)
    assert [f.shim_mm for f in st.feet] == pytest.approx(expected["shims_mm"], abs=1e-9)
    assert st.total_shim_mm == pytest.approx(expected["total_mm"], abs=1e-9)
    assert [f.in_tolerance for f in st.feet] == [abs(s) <= 0.02 for s in expected["shims_mm"]]
    plan = compute_shims([f[1] for f in FEET], [f[2] for f in FEET], [f[3] for f in FEET], reference,
                         ref_points=(0, 1, 2) if reference == "three-point" else None, shim_set_mm=[0.05, 0.1, 0.2])
    assert [f.deviation_mm for f in st.feet] == pytest.approx(list(-plan.ideal_shims_mm), abs=1e-9)


def test_ages_and_cycle_come_from_the_job_clock():
    feet = tracks()
    for k, f in enumerate(feet):
        f.update(FEET[k][3], 0.001, 11.0 + k, [], 0.0)  # a second refresh, 1 s after the first
    st = live_state(1, "running", feet, "minimum-shim", None, None, t_s=20.0)
    assert st.cycle_s == pytest.approx(1.0)
    assert [f.age_s for f in st.feet] == pytest.approx([9.0, 8.0, 7.0, 6.0])
    later = with_ages(st.model_dump(mode="json"), 25.0)
    assert [f["age_s"] for f in later["feet"]] == pytest.approx([14.0, 13.0, 12.0, 11.0])


def test_a_lost_foot_gets_no_shim_and_three_live_feet_still_make_a_plane():
    feet = tracks()
    feet[2].lose("detector lost")
    st = live_state(1, "running", feet, "minimum-shim", 0.05, None, t_s=20.0)
    assert st.feet[2].state == "lost" and st.feet[2].shim_mm is None and st.feet[2].in_tolerance is None
    assert st.plane is not None and not st.all_in_tolerance
    feet[1].lose("detector lost")
    st = live_state(1, "running", feet, "minimum-shim", 0.05, None, t_s=20.0)
    assert st.plane is None and all(f.shim_mm is None for f in st.feet)
