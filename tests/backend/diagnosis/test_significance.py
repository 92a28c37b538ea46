"""The significance test of an effect over held-out segments (motor_diagnose.segment_t, and the sign test
motor_diagnose.every_segment_better with ranking.verdict)."""

import numpy as np

from api_schema.diagnosis import EffectResult
from backend.analysis.diagnosis.motor_diagnose import every_segment_better, segment_t
from backend.analysis.diagnosis.ranking import SIGN_GAIN, verdict

H = 50


def _residuals(rng, n_seg, changed, gain):
    """Residuals without the effect (a) and with it (b): b differs from a only in the segments
    ``changed``, where it removes the share ``gain`` of the error (gain < 0: adds to it)."""
    a = rng.normal(0.0, 1.0, (n_seg, H))
    b = a.copy()
    b[changed] *= 1.0 - gain
    # elsewhere the prediction moves a little (the drive refitted beside the effect), at random
    others = np.setdiff1d(np.arange(n_seg), changed)
    b[others] += rng.normal(0.0, 0.02, (len(others), H))
    z = np.zeros(n_seg * H)
    return (a.ravel(), z), (b.ravel(), z)


def test_a_gain_in_few_segments_is_significant_only_when_the_test_looks_there():
    rng = np.random.default_rng(3)
    # cogging where the motor crawls: 4 of 40 segments, 60 % of their error removed
    a, b = _residuals(rng, 40, np.arange(4), 0.6)
    assert segment_t(a, b, H) > 3.0
    assert segment_t(a, b, H, focus=None) < 2.5


def test_a_change_that_helps_nowhere_is_not_significant():
    rng = np.random.default_rng(4)
    n_seg, changed = 40, np.arange(6)
    a = rng.normal(0.0, 1.0, (n_seg, H))
    b = a.copy()
    b[changed] += rng.normal(0.0, 1.0, (len(changed), H))  # a spurious effect: changes, does not help
    z = np.zeros(n_seg * H)
    assert segment_t((a.ravel(), z), (b.ravel(), z), H) < 2.0


def _spread_gains(rng, gains):
    """Residuals a and b over len(gains) + 12 segments: b removes the share gains[j] of segment j's
    error and leaves the others unchanged."""
    n_seg = len(gains) + 12
    a = rng.normal(0.0, 1.0, (n_seg, H))
    b = a.copy()
    for j, g in enumerate(gains):
        b[j] *= 1.0 - g
    z = np.zeros(n_seg * H)
    return (a.ravel(), z), (b.ravel(), z)


def test_a_gain_in_every_changed_segment_passes_the_sign_test_where_its_spread_weakens_the_t():
    # bench 1210/4: an input delay's log ratios 7.5, 4.0, 0.85, 0.61, 0.47, 0.18 (t = 1.9)
    rng = np.random.default_rng(5)
    gains = 1.0 - np.exp(-0.5 * np.array([7.5, 4.0, 0.85, 0.61, 0.47, 0.18]))
    a, b = _spread_gains(rng, gains)
    assert segment_t(a, b, H) < 2.0
    assert every_segment_better(a, b, H)
    # one of the changed segments worse: no longer every segment better
    a, b = _spread_gains(rng, np.r_[gains[:-1], -0.3])
    assert not every_segment_better(a, b, H)


def _ranked(error_after, baseline=1.0):
    return [EffectResult(name="input_delay", params={}, uncertainty={}, error_before=baseline, error_after=error_after,
                         shrink=1.0 - error_after / baseline, per_signal={}, per_regime={})]


def test_the_sign_test_names_an_effect_only_when_it_also_removes_half_the_error():
    # t below SINGLE_T: without the sign test nothing; with it the effect when it removes >= SIGN_GAIN
    assert verdict(_ranked(0.12), [], significance=1.9, baseline_error=1.0)[0] == []
    assert verdict(_ranked(0.12), [], significance=1.9, baseline_error=1.0, every_better=True)[0] == ["input_delay"]
    assert verdict(_ranked(1.0 - SIGN_GAIN + 0.05), [], significance=1.9, baseline_error=1.0,
                   every_better=True)[0] == []


def test_an_input_delay_with_spread_gains_is_found_by_the_sign_test_and_the_report_says_so():
    """End to end, bench 1210/4 (the independent bench plant, a 7 ms input delay alone): t = 1.9, every one of
    its six focused segments better, 88 % of the refitted nominal model's error removed. Until the eleventh
    session the answer was "nothing in the catalog explains it"."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(4, 1210, B.case_plan(18, 1210)[4], 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert rep.found == ["input_delay"], rep.found
    assert rep.significance < 2.0
    assert any(w.startswith("input_delay found by the sign test") for w in rep.warnings), rep.warnings
