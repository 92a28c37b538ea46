"""The wander evidence of a grid job (backend/analysis/wander.py): how short a window may be."""

import math

import numpy as np
import pytest

from backend.analysis.averaging import AveragingRule, window_uncertainty
from backend.analysis.wander import WanderEvidence, block_statistics, correlation_time_s

RATE_HZ, WHITE_MM = 100.0, 0.01


def readings(seed, seconds, wander_mm=0.0, tau_s=0.3):
    """White PSD noise plus an AR(1) wander (stationary std ``wander_mm``, correlation time tau)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    a = math.exp(-1.0 / (RATE_HZ * tau_s))
    x = np.empty(n)
    x[0] = wander_mm * rng.standard_normal()
    xi = rng.standard_normal(n) * wander_mm * math.sqrt(1 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + xi[k]
    return 0.3 + x + WHITE_MM * rng.standard_normal(n)


def test_without_evidence_the_window_stays_the_gates():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    assert ev.c_upper() is None
    assert ev.window_s(10.0, 0.004, 3.0) == 3.0
    ev.add_window(readings(1, 0.2), 10.0)  # a short window: no evidence
    assert ev.c_upper() is None


def test_a_clean_floor_seen_for_six_seconds_allows_short_windows_nearby():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    ev.add_window(readings(2, 6.0), 12.0)
    assert 0.0 <= ev.c_upper() < 1e-8
    assert ev.window_s(12.0, 0.004, 3.0) <= 0.5
    # far beyond what was seen (the L^3 scaling) the bound no longer allows a short window
    assert ev.window_s(40.0, 0.004, 3.0) > ev.window_s(12.0, 0.004, 3.0)


def test_a_wandering_beam_keeps_the_long_window_and_its_bound_covers_the_truth():
    sigma_c, distance_m = 0.010, 10.0  # the workshop preset at 10 m, per axis
    covered = 0
    for seed in range(20):
        ev = WanderEvidence(WHITE_MM, RATE_HZ)
        ev.add_window(readings(100 + seed, 6.0, sigma_c), distance_m)
        assert ev.window_s(distance_m, 0.004, 3.0) == 3.0
        covered += ev.correlated_var_mm2(distance_m) >= sigma_c ** 2
    assert covered >= 18  # one-sided 97.5 % bound


def test_a_short_window_with_excess_spread_says_the_floor_changed():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    ev.add_window(readings(3, 6.0), 10.0)
    assert ev.c_upper() is not None
    ev.add_window(readings(4, 0.3) * 1.0 + np.random.default_rng(5).normal(0, 0.03, 30), 10.0)
    assert ev.changed and ev.c_upper() is None
    assert ev.window_s(10.0, 0.004, 3.0) == 3.0


def test_block_statistics_and_correlation_time():
    b, w, m, n_b = block_statistics(readings(6, 3.0), RATE_HZ)
    assert (m, n_b) == (10, 30)
    assert w == pytest.approx(WHITE_MM ** 2, rel=0.2)
    assert b == pytest.approx(WHITE_MM ** 2 / n_b, rel=1.5)
    assert block_statistics(readings(6, 1.0), RATE_HZ) is None
    assert correlation_time_s(readings(7, 12.0), RATE_HZ, WHITE_MM) is None  # white: nothing to tell
    tau = correlation_time_s(readings(8, 60.0, 0.03, tau_s=0.5), RATE_HZ, WHITE_MM)
    assert tau == pytest.approx(0.5, rel=0.35)


def test_the_evidence_enters_the_windows_uncertainty():
    v = readings(9, 0.3)
    plain = window_uncertainty(v, 0.3, AveragingRule(min_window_s=0.2, white_noise_mm=WHITE_MM))
    with_prior = window_uncertainty(v, 0.3, AveragingRule(min_window_s=0.2, white_noise_mm=WHITE_MM,
                                                          correlated_var_mm2=1e-5))
    assert with_prior.u_mm > plain.u_mm
    assert with_prior.u_mm >= math.sqrt(1e-5 * 0.7)
