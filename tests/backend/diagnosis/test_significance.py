"""The significance test of an effect over held-out segments (motor_diagnose.segment_t)."""

import numpy as np

from backend.analysis.diagnosis.motor_diagnose import segment_t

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
