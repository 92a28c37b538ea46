"""The held-out split is honoured: no sample index is used both to fit and to score."""

from __future__ import annotations

import numpy as np

from backend.analysis.diagnosis import diagnose
from backend.analysis.diagnosis.motor_data import SPEED_WINDOW, scored_indices, segment_starts
from backend.analysis.diagnosis.split import alternating_blocks, indices
from sim.effects import make_effect

from .conftest import sim_log


def test_blocks_are_disjoint_and_cover():
    fit, score = alternating_blocks(5000, 700)
    a, b = indices(fit), indices(score)
    assert not np.intersect1d(a, b).size
    assert np.array_equal(np.sort(np.concatenate([a, b])), np.arange(5000))


def test_prediction_segments_and_their_warm_up_stay_in_their_block():
    fit, score = alternating_blocks(5000, 700)
    for ranges in (fit, score):
        starts = segment_starts(ranges, 50, 25)
        used = set(scored_indices(starts, 50)) | {int(k) - j for k in starts for j in range(25 + SPEED_WINDOW)}
        assert used <= set(indices(ranges).tolist())
    used_fit = set(scored_indices(segment_starts(fit, 50, 25), 50))
    used_score = set(scored_indices(segment_starts(score, 50, 25), 50))
    assert not used_fit & used_score


def test_report_records_the_split(model_doc):
    rep = diagnose(sim_log(make_effect("coulomb_friction"), n=3000), model_doc, n_pairs=1)
    assert rep.split.kind == "nested_blocks"
    f, c, t = (indices(r) for r in (rep.split.fit_ranges, rep.split.score_ranges, rep.split.test_ranges))
    assert t.size and not np.intersect1d(f, c).size and not np.intersect1d(f, t).size
    assert not np.intersect1d(c, t).size
    assert rep.effects[0].shrink_test is not None and rep.shrink_test is not None
    val = diagnose(sim_log(make_effect("coulomb_friction"), n=3000), model_doc,
                   validate=sim_log(make_effect("coulomb_friction"), n=3000, seed=7), n_pairs=1)
    assert val.split.kind == "validation_log" and val.split.score_source == "validation_log"
