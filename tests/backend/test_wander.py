"""The wander evidence of a grid job (backend/analysis/wander.py): how short a window may be."""

import math

import numpy as np
import pytest

from backend.analysis.averaging import AveragingRule, ou_mean_variance_factor, reported_uncertainty, window_uncertainty
from backend.analysis.wander import (
    CANDIDATE_WINDOWS_S,
    EXPECTATION_LEVELS,
    MARGIN,
    WanderEvidence,
    block_statistics,
    correlation_time_s,
)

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


def _short_rule(ev, distance_m, target_u_mm=0.004):
    """The rule a grid job gives a short window (backend/plans/jobs.py, _Job.rule_for)."""
    t = ev.window_s(distance_m, target_u_mm, 3.0)
    return t, AveragingRule(target_u_mm, t, 12.0, white_noise_mm=WHITE_MM, min_n_eff=2.0,
                            correlated_var_mm2=ev.correlated_var_mm2(distance_m),
                            correlated_estimate_mm2=ev.correlated_estimate_mm2(distance_m))


def test_the_window_is_chosen_on_the_bound_and_its_u_reported_from_the_estimate():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    ev.add_window(readings(1, 6.0), 10.0)
    c_up, c_exp = ev.c_upper(), ev.c_expected()
    assert 0.0 <= ev.c_at(0.5) <= c_exp < 0.5 * c_up
    t, rule = _short_rule(ev, 10.0)
    goal = (MARGIN * 0.004) ** 2

    def u2(c, w):
        return WHITE_MM ** 2 / (RATE_HZ * w) + c * 1000.0 * ou_mean_variance_factor(w, ev.tau_s)
    # the shortest candidate whose bound-based u meets the goal, though the estimate allows shorter
    assert t == min(w for w in CANDIDATE_WINDOWS_S if u2(c_up, w) <= goal)
    assert u2(c_exp, CANDIDATE_WINDOWS_S[0]) <= goal < u2(c_up, CANDIDATE_WINDOWS_S[0])
    v = readings(50, t)
    f = ou_mean_variance_factor(t, ev.tau_s)
    closed_on = window_uncertainty(v, t, rule)  # what averaging_done compares with the target
    reported = reported_uncertainty(v, t, rule)
    bound2 = WHITE_MM ** 2 / v.size + c_up * 1000.0 * f
    assert closed_on.u_mm ** 2 >= bound2 * (1 - 1e-9)  # the bound (or Zhang's u if larger) closes it
    assert reported.u_mm ** 2 == pytest.approx(WHITE_MM ** 2 / v.size + c_exp * 1000.0 * f, rel=1e-9)
    assert reported.u_mm ** 2 < 0.75 * bound2
    assert reported.n_eff == v.size  # no t widening of the data sheet's white part
    # without the estimate (an older rule) the report is the closing figure
    plain = AveragingRule(0.004, t, 12.0, white_noise_mm=WHITE_MM, correlated_var_mm2=rule.correlated_var_mm2)
    again = reported_uncertainty(v, t, plain)
    assert again.u_mm == window_uncertainty(v, t, plain).u_mm
    # with the parts the result redoes u from (backend/jobs/results.py point_inputs)
    assert again.white_var_mm2 == pytest.approx(WHITE_MM ** 2 / v.size) and again.ou_factor == pytest.approx(f)
    assert again.white_only is True


def test_a_short_window_with_excess_spread_reports_its_own_wander():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    ev.add_window(readings(1, 6.0), 10.0)
    t, rule = _short_rule(ev, 10.0)
    v = readings(51, max(t, 0.3)) + np.random.default_rng(52).normal(0.0, 0.03, int(max(t, 0.3) * RATE_HZ))
    assert reported_uncertainty(v, max(t, 0.3), rule).u_mm > 2.0 * reported_uncertainty(readings(51, t), t, rule).u_mm


def test_the_reported_wander_variance_matches_the_truth_on_average_where_the_bound_doubles_it():
    sigma_c, distance_m, t = 0.002, 10.0, 0.3  # a small wander at 10 m, seen by one 6 s window per job
    f = ou_mean_variance_factor(t, 0.3)
    true_var, reported, bound, median = [], [], [], []
    for seed in range(40):
        ev = WanderEvidence(WHITE_MM, RATE_HZ)
        ev.add_window(readings(300 + seed, 6.0, sigma_c), distance_m)
        white = WHITE_MM ** 2 / (RATE_HZ * t)
        true_var.append(white + sigma_c ** 2 * f)
        reported.append(white + ev.correlated_estimate_mm2(distance_m) * f)
        bound.append(white + ev.correlated_var_mm2(distance_m) * f)
        median.append(ev.c_at(0.5) * distance_m ** 3)
    assert 0.8 <= np.mean(true_var) / np.mean(reported) <= 1.25
    assert np.mean(true_var) / np.mean(bound) < 0.7
    assert 0.3 <= np.mean(np.array(median) >= sigma_c ** 2) <= 0.7  # c_at(0.5) is median-unbiased


def test_the_confidence_values_survive_a_change_and_average_to_the_estimate():
    ev = WanderEvidence(WHITE_MM, RATE_HZ)
    ev.add_window(readings(3, 6.0, 0.004), 10.0)
    levels = ev.c_levels()
    assert len(levels) == EXPECTATION_LEVELS
    assert all(a >= b for a, b in zip(levels, levels[1:], strict=False))  # quantiles of C, high to low
    assert levels[0] > levels[-1] >= 0.0
    assert np.mean(levels) == pytest.approx(ev.c_expected(), rel=1e-12)
    doc = ev.document()
    assert doc["windows"] == 1 and doc["c_levels_mm2_per_m3"] == levels and doc["tau_s"] == ev.tau_s
    ev.add_window(readings(4, 0.2) + np.random.default_rng(5).normal(0.0, 0.05, 20), 10.0)  # the floor changed
    assert ev.changed and ev.c_expected() is None
    assert ev.document()["c_levels_mm2_per_m3"] == levels  # what the long window showed stays known
    assert WanderEvidence(WHITE_MM, RATE_HZ).document() is None
