"""Averaging statistics, the uncertainty budget and the Monte Carlo flatness uncertainty."""

import math

import numpy as np
import pytest

from backend.analysis.averaging import (
    AveragingRule,
    WarmupRule,
    averaging_done,
    effective_sample_count,
    mean_with_uncertainty,
    revisit_due,
    warmed_up,
)
from backend.analysis.flatness import evaluate_flatness, fit_minimum_zone
from backend.analysis.uncertainty import (
    InstrumentSpec,
    PointBudget,
    drift_terms_mm,
    drift_uncertainty_mm,
    monte_carlo_flatness,
    neighbour_slopes,
    point_budget,
)
from sim.floor import Floor, FloorSim, Turbulence
from sim.optics import Detector, DetectorSim


def _ar1(rng, n, rho):
    x = np.empty(n)
    x[0] = rng.standard_normal()
    e = rng.standard_normal(n) * math.sqrt(1 - rho**2)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    return x


def test_effective_sample_count_white_and_correlated():
    rng = np.random.default_rng(0)
    assert effective_sample_count(rng.standard_normal(2000)) == pytest.approx(2000, rel=0.3)
    rho = 0.9
    n_eff = np.median([effective_sample_count(_ar1(rng, 2000, rho)) for _ in range(20)])
    assert n_eff == pytest.approx(2000 * (1 - rho) / (1 + rho), rel=0.3)


def test_uncertainty_of_a_correlated_mean_covers_at_95_percent():
    rng = np.random.default_rng(1)
    hits = [abs(e.mean_mm) <= 2 * e.u_mm for e in (mean_with_uncertainty(_ar1(rng, 600, 0.95)) for _ in range(300))]
    naive = [abs(x.mean()) <= 2 * x.std(ddof=1) / math.sqrt(x.size) for x in (_ar1(rng, 600, 0.95) for _ in range(300))]
    assert 0.88 <= np.mean(hits) <= 0.995
    assert np.mean(naive) < 0.6  # s / sqrt(n) would claim far too much


def test_averaging_stops_at_the_target_or_the_time_limit():
    rule = AveragingRule(target_u_mm=0.004, min_window_s=0.5, max_window_s=10.0)
    rng = np.random.default_rng(2)
    quiet = 0.01 * rng.standard_normal(100)
    assert not averaging_done(quiet, 0.3, rule)  # below the minimum window
    assert averaging_done(quiet, 1.0, rule)  # 0.001 mm <= target
    noisy = 0.05 * _ar1(rng, 100, 0.97)
    assert not averaging_done(noisy, 1.0, rule)
    assert averaging_done(noisy, 10.0, rule)
    with pytest.raises(ValueError, match="invalid averaging rule"):
        AveragingRule(target_u_mm=0.0)


def test_warm_up_is_detected_when_the_creep_has_died_down():
    rule = WarmupRule(max_rate_mm_per_s=4e-3 / 60, interval_s=30.0, windows=4)
    t = np.arange(0, 1800, 30.0)
    creep = 0.15 * (1 - np.exp(-t / 150.0))
    u = np.full(t.size, 0.002)
    ready_at = next(tk for k, tk in enumerate(t) if k >= 3 and warmed_up(t[: k + 1], creep[: k + 1], u[: k + 1], rule))
    rate_there = 0.15 / 150 * math.exp(-ready_at / 150) * 60e3  # um/min
    assert 300 < ready_at < 1200
    assert rate_there < 4.0
    assert not warmed_up(t[:4], creep[:4], u[:4], rule)


def test_revisit_due_by_count_or_time():
    assert revisit_due(4, 10.0, 4, None)
    assert not revisit_due(3, 10.0, 4, None)
    assert revisit_due(1, 130.0, None, 120.0)
    assert not revisit_due(0, 500.0, None, 120.0)


def test_drift_from_revisits_by_time():
    rate = 3e-5
    t_rev = [0.0, 100.0, 200.0, 300.0]
    h_rev = [1.0 + rate * t for t in t_rev]
    d, u = drift_uncertainty_mm([50.0, 250.0], t_rev, h_rev, [0.001] * 4, corrected=True)
    assert d == pytest.approx([rate * 50, rate * 250], abs=1e-9)
    assert u == pytest.approx(0.001 / math.sqrt(50_000) * np.array([50.0, 250.0]), rel=1e-6)  # se(slope) * t
    _, u_raw = drift_uncertainty_mm([250.0], t_rev, h_rev, [0.001] * 4, corrected=False)
    assert u_raw[0] >= rate * 250 / math.sqrt(3)


def test_point_budget_terms_and_no_centring_residual():
    x, y = np.meshgrid([0.0, 5000.0, 10000.0], [0.0, 5000.0, 10000.0])
    x, y = x.ravel(), y.ravel()
    h = x / 1000.0  # 1 mm/m slope
    b = point_budget(x, y, h, u_repeat_mm=0.002, spec=InstrumentSpec(placement_radius_mm=20.0,
                                                                     local_slope_rms_mm_per_m=0.0))
    assert set(b.terms) == {"repeatability", "drift", "placement", "psd_linearity", "detector_tilt"}
    assert b.terms["placement"] == pytest.approx(np.full(9, 0.001 * 10.0), rel=1e-6)  # slope * R / 2
    assert b.terms["detector_tilt"][0] == pytest.approx(1000.0 * 0.002**2)
    assert "centring" not in " ".join(b.terms)


def _grid(n=3, spacing=5000.0):
    gx, gy = np.meshgrid(np.arange(n) * spacing, np.arange(n) * spacing)
    return gx.ravel(), gy.ravel()


def test_neighbour_slope_of_a_tilted_floor_is_its_slope_at_every_point():
    x, y = _grid(4, 2000.0)
    h = 0.8e-3 * x - 0.6e-3 * y  # |grad| = 1 mm/m, edges and corners included
    assert neighbour_slopes(x, y, h) == pytest.approx(np.full(16, 1e-3), rel=1e-9)


def test_neighbour_slope_sees_curvature_and_waviness_the_grid_resolves():
    x, y = _grid(5, 1000.0)
    bow = 1e-7 * ((x - 2000) ** 2 + (y - 2000) ** 2)  # zero gradient at the centre, curved around it
    s = neighbour_slopes(x, y, bow)
    assert s[12] > 1e-4  # the centre's neighbours lie 0.1 mm higher: slope-like variation counted
    wavy = 0.05 * np.sin(2 * np.pi * x / 4000.0 + 0.5)  # wavelength 4 spacings: resolved
    assert np.all(neighbour_slopes(x, y, wavy) > 10 * neighbour_slopes(x, y, 1e-6 * x))
    # the limit: a wave of 2 spacings sampled at its zeros is invisible to any grid estimate
    # (its true slope is 0.16 mm/m) - that part of the slope is the floor class's input
    hidden = 0.05 * np.sin(2 * np.pi * x / 2000.0)
    assert np.max(neighbour_slopes(x, y, hidden)) < 1e-9


def test_neighbour_slope_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="at least 3 points"):
        neighbour_slopes([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="on top of each other"):
        neighbour_slopes([0.0, 0.0, 1000.0], [0.0, 0.0, 0.0], [0.0, 0.1, 0.2])
    line = neighbour_slopes([0.0, 1000.0, 2000.0], [0.0, 0.0, 0.0], [0.0, 1.0, 2.0])  # neighbours on one line
    assert line == pytest.approx(np.full(3, math.sqrt(2.0) * 1e-3))


def test_placement_term_follows_the_job_s_own_slope_plus_the_floor_class():
    x, y = _grid()
    steep, gentle = 2e-3 * x, 0.2e-3 * x
    spec = InstrumentSpec(placement_radius_mm=10.0, local_slope_rms_mm_per_m=0.5)
    u_steep = point_budget(x, y, steep, 0.001, spec=spec).terms["placement"]
    u_gentle = point_budget(x, y, gentle, 0.001, spec=spec).terms["placement"]
    assert u_steep == pytest.approx(np.full(9, math.hypot(2e-3, 0.5e-3) * 5.0))
    assert u_gentle == pytest.approx(np.full(9, math.hypot(0.2e-3, 0.5e-3) * 5.0))


def test_drift_rate_error_is_one_error_for_the_job():
    t_rev, h_rev = [0.0, 100.0, 200.0, 300.0], [0.0, 0.001, -0.001, 0.0]
    d, u_ind, u_rate = drift_terms_mm([0.0, 150.0, 300.0], t_rev, h_rev, [0.001] * 4, corrected=True)
    _, u_all = drift_uncertainty_mm([0.0, 150.0, 300.0], t_rev, h_rev, [0.001] * 4, corrected=True)
    assert u_rate[0] == 0.0 and u_rate[2] == pytest.approx(2 * u_rate[1])  # grows with time since the first point
    assert np.all(u_ind == u_ind[0])  # the revisits' scatter: the same for every point
    assert u_all == pytest.approx(np.hypot(u_ind, u_rate))


def test_a_drift_rate_error_along_a_raster_is_a_plane_that_the_minimum_zone_absorbs():
    x, y = _grid()
    t_s = (y / 5000.0) * 3 + x / 5000.0  # raster order: time is a plane over the floor
    h = 0.1 * np.array([0.0, 1.0, 0.2, 0.7, -0.3, 0.5, 0.1, 0.9, -0.2])
    rate = 0.002 * t_s  # 2 um per unit of time

    def mz(hk):
        return fit_minimum_zone(x, y, hk).width_mm

    tiny = np.full(9, 1e-6)
    shared = monte_carlo_flatness(mz, h, PointBudget({"repeatability": tiny}, 0.0, {"drift": rate}), n_samples=200)
    apart = monte_carlo_flatness(mz, h, PointBudget({"repeatability": np.hypot(tiny, rate)}, 0.0), n_samples=200)
    assert shared.u_mm < 1e-5 < 0.2 * apart.u_mm


def test_marginal_only_when_the_tolerance_is_inside_the_coverage_interval():
    rng = np.random.default_rng(4)
    x, y = rng.uniform(0, 5000, 12), rng.uniform(0, 5000, 12)
    h = 0.05 * rng.standard_normal(12)
    budget = PointBudget({"repeatability": np.full(12, 0.003)}, 0.0)
    rep = evaluate_flatness(x, y, h, "minimum-zone", budget=budget, n_samples=300, tolerance_mm=1.0)
    lo, hi = rep.coverage_interval_mm
    assert lo < rep.flatness_mm < hi and rep.near_limit is False
    inside = evaluate_flatness(x, y, h, "minimum-zone", budget=budget, n_samples=300, tolerance_mm=(lo + hi) / 2)
    assert inside.near_limit is True
    assert rep.budget_mm["repeatability"] > 0 and rep.expanded_uncertainty_mm >= 1.5 * rep.u_flatness_mm


def test_mast_tilt_is_drawn_one_sided_and_its_longer_tail_widens_the_interval():
    """GUM-S1 propagates distributions: the mast's cosine error -M s^2 Exp(1) is drawn as such, not
    as a normal of the same variance. Two points: the flatness error is a difference of two such
    errors (a Laplace law), whose 95 % quantile is 2.12 sigma against the normal's 1.96 sigma."""
    x, y, h = np.array([0.0, 2500.0, 5000.0]), np.zeros(3), np.array([0.0, 0.25, 0.5])  # max - min: points 0, 2
    spec = InstrumentSpec(tilt_sigma_rad=0.004, psd_scale_u=0.0, placement_radius_mm=0.0, local_slope_rms_mm_per_m=0.0,
                          psd_nonlinearity_at_edge_mm=0.0)
    budget = point_budget(x, y, h, np.zeros(3), spec=spec)
    assert budget.shapes["detector_tilt"] == "exponential_low"
    normal = PointBudget(budget.terms, 0.0)

    def width(hk):
        return float(np.ptp(hk))

    shaped = monte_carlo_flatness(width, h, budget, n_samples=20000, seed=3)
    plain = monte_carlo_flatness(width, h, normal, n_samples=20000, seed=3)
    sigma = math.sqrt(2.0) * 1000.0 * 0.004**2
    assert shaped.u_mm == pytest.approx(sigma, rel=0.03) and plain.u_mm == pytest.approx(sigma, rel=0.03)
    assert shaped.expanded_mm / sigma == pytest.approx(2.12, abs=0.06)
    assert plain.expanded_mm / sigma == pytest.approx(1.96, abs=0.06)


def _measure_grid(heights, seed, window_s=10.0):
    """One measurement of every point in sim: the detector's readings under a turbulent floor,
    averaged over the window; returns heights and their u(mean)."""
    fs = FloorSim(Floor(turbulence=Turbulence(1e-14)), seed)
    out, u, n_eff = [], [], []
    t = np.arange(0.0, window_s + 1.0, 0.01)
    for i, h_true in enumerate(heights):
        det = Detector(distance_m=10.0, bearing_rad=0.0, centre_height_mm=h_true, latency_jitter_s=0.0)
        sim = DetectorSim(det, seed=seed * 1000 + i, disturbance=fs.placement(10.0, i))
        v = np.array([r.v_mm for r in sim.step(t, np.zeros(t.size)).readings if r.on])
        est = mean_with_uncertainty(v)
        out.append(-est.mean_mm)
        u.append(est.u_mm)
        n_eff.append(est.n_eff)
    return np.array(out), np.array(u), np.array(n_eff)


def test_monte_carlo_flatness_agrees_with_repeated_measurement_in_sim():
    rng = np.random.default_rng(5)
    gx, gy = np.meshgrid([0.0, 4000.0, 8000.0], [0.0, 4000.0, 8000.0])
    x, y = gx.ravel(), gy.ravel()
    truth_h = 0.01 * rng.standard_normal(9)
    true_mz = fit_minimum_zone(x, y, truth_h).width_mm
    repeated = np.array([fit_minimum_zone(x, y, _measure_grid(truth_h, s)[0]).width_mm for s in range(40)])
    h0, u0, n_eff = _measure_grid(truth_h, 1000)
    budget = point_budget(x, y, h0, u0, spec=InstrumentSpec(0.0, 0.0, tilt_sigma_rad=0.0, placement_radius_mm=0.0),
                          n_eff=n_eff)
    rep = evaluate_flatness(x, y, h0, "minimum-zone", budget=budget, n_samples=600)
    assert rep.u_flatness_mm == pytest.approx(np.std(repeated, ddof=1), rel=0.35)
    brute_bias = float(np.mean(repeated) - true_mz)
    assert brute_bias > 0 and rep.bias_mm > 0  # max - min is biased upward under noise
    assert rep.bias_mm == pytest.approx(brute_bias, rel=0.6)


def test_a_floor_class_whose_slope_varies_widens_the_interval_to_cover_its_floors():
    """Placement on floors of a class whose sub-grid slope differs from floor to floor (factors
    0.3 and 2.2, rms 1): the Monte Carlo that redraws the factor per draw covers 95 % of such
    floors; one Gaussian with the same rms covers fewer (the scale mixture has heavier tails)."""
    x, y = _grid()
    h = 0.1 * np.array([0.0, 1.0, 0.2, 0.7, -0.3, 0.5, 0.1, 0.9, -0.2])
    factors = np.array([0.3] * 8 + [2.2] * 2)
    factors = factors / np.sqrt(np.mean(factors**2))
    spec = InstrumentSpec(0.0, 0.0, tilt_sigma_rad=0.0, placement_radius_mm=10.0, local_slope_rms_mm_per_m=1.0,
                          local_slope_factors=tuple(factors))
    mixed = point_budget(x, y, h, 1e-6, spec=spec)
    plain = point_budget(x, y, h, 1e-6, spec=InstrumentSpec(0.0, 0.0, tilt_sigma_rad=0.0, placement_radius_mm=10.0,
                                                            local_slope_rms_mm_per_m=1.0))

    design = np.column_stack([np.ones(9), x, y])

    def mz(hk):  # least-squares flatness: quick, and the tails matter for any evaluation
        return float(np.ptp(hk - design @ np.linalg.lstsq(design, hk, rcond=None)[0]))

    w = mz(h)
    rng = np.random.default_rng(7)
    seen = mixed.placement_mix[0]
    errors = []
    for _ in range(1500):  # floors of the class, each with its own factor
        c = factors[rng.integers(factors.size)]
        u = np.sqrt(seen**2 + (c * mixed.placement_mix[1]) ** 2)
        errors.append(mz(h + u * rng.standard_normal(9)) - w)
    errors = np.abs(np.array(errors))
    u_mix = monte_carlo_flatness(mz, h, mixed, n_samples=1500, seed=1).expanded_mm
    u_plain = monte_carlo_flatness(mz, h, plain, n_samples=1500, seed=1).expanded_mm
    assert np.mean(errors <= u_mix) >= 0.945
    assert np.mean(errors <= u_plain) < 0.945 and u_plain < u_mix


def test_the_jobs_wander_variance_drawn_once_per_draw_covers_jobs_whose_evidence_was_thin():
    """Thin wander evidence: C is known only as a wide confidence distribution. Jobs on floors
    whose C is drawn from it (one C for all points of a job) scatter with the scale mixture's
    heavier tails; the Monte Carlo that draws C once per draw covers them, the normal with the same
    mean variance covers fewer."""
    x, y = _grid()
    h = 0.1 * np.array([0.0, 1.0, 0.2, 0.7, -0.3, 0.5, 0.1, 0.9, -0.2])
    white = np.full(9, 1e-6)  # mm^2
    g = np.array([0.0, 0.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0])  # L^3 f per point (m^3); 0: its own window
    levels = np.array([0.0] * 30 + [4e-5] * 10)  # mm^2 / m^3: probably no wander, maybe a lot
    u_repeat = np.sqrt(white + levels.mean() * g)
    spec = InstrumentSpec(0.0, 0.0, tilt_sigma_rad=0.0, placement_radius_mm=0.0, local_slope_rms_mm_per_m=0.0)
    mixed = point_budget(x, y, h, u_repeat, spec=spec, wander=(g, levels))
    plain = point_budget(x, y, h, u_repeat, spec=spec)
    assert plain.wander_mix is None and np.array_equal(mixed.wander_mix[0], g)
    np.testing.assert_allclose(mixed.terms["repeatability"], plain.terms["repeatability"])  # same mean variance

    def ls(hk):  # a linear evaluation (far row against near row): the tails without a max - min's skew
        return float(np.mean(hk[6:]) - np.mean(hk[:3]))

    w = ls(h)
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(4000):  # jobs, each on a floor with its own C
        c = levels[rng.integers(levels.size)]
        errors.append(ls(h + np.sqrt(white + c * g) * rng.standard_normal(9)) - w)
    errors = np.abs(np.array(errors))
    u_mix = monte_carlo_flatness(ls, h, mixed, n_samples=4000, seed=2).expanded_mm
    u_plain = monte_carlo_flatness(ls, h, plain, n_samples=4000, seed=2).expanded_mm
    assert np.mean(errors <= u_mix) >= 0.93
    assert np.mean(errors <= u_plain) < 0.92 and u_plain < u_mix
