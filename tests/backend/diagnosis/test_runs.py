"""Several runs (issue 12): filters, derivatives, warm-ups and blocks never cross a run boundary;
a glued log (time or position restarting inside one file) is split into runs with a warning."""

from __future__ import annotations

import numpy as np
import pytest

from api_schema.diagnosis import TRANSMITTER_LOG_COLUMNS, LinearAxisModel
from backend.analysis.diagnosis import diagnose
from backend.analysis.diagnosis.axis import AxisData
from backend.analysis.diagnosis.logio import check_log, concat_logs, log_from_arrays
from backend.analysis.diagnosis.motor_data import MotorData, scored_indices, segment_starts
from backend.analysis.diagnosis.split import NESTED_PATTERN, run_blocks
from sim.effects import make_effect

from .conftest import sim_log

REQ = TRANSMITTER_LOG_COLUMNS


def _two_runs():
    a = sim_log(make_effect("coulomb_friction", torque_nm=3e-4), n=1200, seed=1)
    b = sim_log(make_effect("coulomb_friction", torque_nm=3e-4), n=1200, seed=2)
    b = {k: -v if k in ("voltage_v", "current_a", "theta_rad") else v for k, v in b.items()}
    return a, b


def test_filters_never_cross_a_run_boundary():
    a, b = _two_runs()
    la, lb = (check_log(log_from_arrays(x), REQ, "theta_rad") for x in (a, b))
    glued = concat_logs([la, lb])
    assert glued.run_ranges == [(0, 1200), (1200, 2400)]
    whole, sa, sb = (MotorData.from_log(x) for x in (glued, la, lb))
    for attr in ("speed_causal_rad_s", "theta_causal_fit_rad"):
        joined = np.concatenate([getattr(sa, attr), getattr(sb, attr)])
        assert np.array_equal(getattr(whole, attr), joined), attr
    # the same for the zero-phase filter and the derivatives of the force-domain model
    cols = {"t_s": glued["t_s"], "f": glued["voltage_v"], "q": glued["theta_rad"]}
    m = LinearAxisModel(kind="linear_axis", input_column="f", position_column="q", position_filter_hz=40.0,
                        decimation=2, drop_start_samples=10)
    ax = AxisData(check_log(log_from_arrays(cols), ("t_s", "f", "q"), "q"), m)
    parts = [AxisData(check_log(log_from_arrays({k: v[s] for k, v in cols.items()}), ("t_s", "f", "q"), "q"), m)
             for s in (slice(0, 1200), slice(1200, 2400))]
    for key in ("qd", "qdd"):
        assert np.allclose(ax.columns()[key], np.concatenate([p.columns()[key] for p in parts]), atol=1e-9)


def test_blocks_and_segments_stay_inside_their_run():
    runs = [(0, 1300), (1300, 2100), (2100, 4000)]
    blocks = run_blocks(runs, 500, NESTED_PATTERN)
    for label, ranges in blocks.items():
        for a, b in ranges:
            assert any(r0 <= a and b <= r1 for r0, r1 in runs), (label, a, b)
        starts = segment_starts(ranges, 50, 25)
        used = scored_indices(starts, 50)
        assert all(any(r0 <= k - 40 and k + 50 < r1 for r0, r1 in runs) for k in starts)
        assert used.size


def test_glued_log_is_split_with_a_warning(model_doc):
    a, b = _two_runs()
    glued = {k: np.concatenate([a[k], b[k]]) for k in a}  # time and position restart at 0
    log = check_log(log_from_arrays(glued), REQ, "theta_rad")
    assert log.run_ranges == [(0, 1200), (1200, 2400)]
    assert any("row 1200" in w and "split into runs" in w for w in log.warnings)
    # position only restarting (time goes on) is found too
    glued["t_s"] = np.arange(2400) * 0.002
    glued["theta_rad"][1200:] += 5.0
    log = check_log(log_from_arrays(glued), REQ, "theta_rad")
    assert log.run_ranges == [(0, 1200), (1200, 2400)] and "position jumps" in log.warnings[0]
    rep = diagnose(glued, model_doc, n_pairs=1)
    assert rep.split.runs == [(0, 1200), (1200, 2400)]
    assert any("split into runs" in w for w in rep.warnings)
    assert rep.found[0] == "coulomb_friction"


def test_a_coarse_encoder_whose_reading_rarely_changes_is_one_run():
    """A 24-count head encoder changes its reading in fewer than 1 % of the samples; each count is a
    change, not a jump (the 99th percentile of all steps fell between 0 and one count, and every
    count split the log: fresh seed 472 case 10 was refused). A restart far beyond the reading's
    changes is still a jump."""
    n = 3000
    t = np.arange(n) * 0.002
    q = 2 * np.pi / 24
    angle = 0.6 * np.sin(2 * np.pi * 0.4 * t)
    theta = np.floor(angle / q) * q
    cols = {"t_s": t, "voltage_v": np.sin(t), "current_a": np.zeros(n), "theta_rad": theta}
    assert np.mean(np.diff(theta) != 0) < 0.01
    log = check_log(log_from_arrays(cols), REQ, "theta_rad")
    assert log.run_ranges == [(0, n)] and not log.warnings
    cols["theta_rad"] = theta + np.where(np.arange(n) >= 1500, 40 * q, 0.0)
    log = check_log(log_from_arrays(cols), REQ, "theta_rad")
    assert log.run_ranges == [(0, 1500), (1500, n)] and "position jumps" in log.warnings[0]


def test_several_run_files_and_a_repeated_time_stamp(model_doc):
    a, b = _two_runs()
    rep = diagnose([a, b], model_doc, n_pairs=1)
    assert rep.split.runs == [(0, 1200), (1200, 2400)]
    a["t_s"][700] = a["t_s"][699]
    with pytest.raises(ValueError, match="row 700"):
        diagnose([a, b], model_doc, n_pairs=1)


def test_a_log_whose_reading_rarely_changes_says_what_it_cannot_identify(model_doc):
    """A 24-count head encoder: the grid is found, and the report says that a further effect cannot
    be told from its steps (47 reading changes in 6 s); a 256-count one (504 changes) says nothing."""
    from backend.analysis.diagnosis.quant import quantization_evidence, sparse_reading_note

    coarse = sim_log(make_effect("encoder_quantization", counts_per_rev=24, location="head"), n=3000)
    rep = diagnose(coarse, model_doc, n_pairs=1)
    assert "encoder_quantization" in rep.found
    notes = [n for n in rep.not_identified if "changes only" in n]
    assert len(notes) == 1 and "24 counts per head turn" in notes[0]
    # nor can it place a detent torque: the report says so beside the grid (the model's gear ratio)
    cog = [n for n in rep.not_identified if n.startswith("cogging_torque:")]
    assert len(cog) == 1 and "cannot be placed" in cog[0] and rep.cogging["max_periods_resolved"] == 0
    fine = sim_log(make_effect("encoder_quantization", counts_per_rev=256, location="head"), n=3000)
    q = quantization_evidence(fine["theta_rad"], [(0, 3000)], 1.0)
    assert q["found"] == "yes" and sparse_reading_note(q) == ""
