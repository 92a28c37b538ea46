"""Flatness evaluation: analytic cases, the exact minimum zone against brute force, uncertainty, drift."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from backend.analysis.flatness import (
    REFERENCES,
    DriftEstimate,
    correct_drift,
    estimate_drift,
    evaluate_flatness,
    fit_least_squares_plane,
    fit_minimum_zone,
    fit_three_point_plane,
    flatness_uncertainty_mm,
    minimum_zone_width_fn,
    point_standard_uncertainty_mm,
)

CORNERS_3X3 = (0, 2, 6)  # non-collinear corners of the 3x3 grid, used as three-point reference


def grid(n: int, pitch_mm: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    g = np.arange(n) * pitch_mm
    X, Y = np.meshgrid(g, g)
    return X.ravel(), Y.ravel()


def width_about(x, y, h, a, b) -> float:
    """Zone width of the direction (a, b): the best c only shifts, so w = ptp(h - a x - b y)."""
    return float(np.ptp(h - a * x - b * y))


def three_point_widths(x, y, h, candidates=None) -> list[float]:
    """Widths of all non-vertical planes through three of the candidate points."""
    idx = range(x.size) if candidates is None else candidates
    out = []
    for i, j, k in itertools.combinations(idx, 3):
        M = np.array([[x[i], y[i], 1.0], [x[j], y[j], 1.0], [x[k], y[k], 1.0]])
        if abs(np.linalg.det(M)) < 1e-9:
            continue
        a, b, _ = np.linalg.solve(M, h[[i, j, k]])
        out.append(width_about(x, y, h, a, b))
    return out


def two_two_widths(x, y, h) -> list[float]:
    """Widths of the planes parallel to two lines, each through two points (the 2-2 LP vertices)."""
    P = np.column_stack([x, y, h])
    out = []
    pairs = list(itertools.combinations(range(x.size), 2))
    for (i, j), (k, m) in itertools.combinations(pairs, 2):
        normal = np.cross(P[j] - P[i], P[m] - P[k])
        if abs(normal[2]) < 1e-12 * max(1.0, np.abs(normal).max()):
            continue
        out.append(width_about(x, y, h, -normal[0] / normal[2], -normal[1] / normal[2]))
    return out


def random_points(seed: int, n: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 400, n), rng.uniform(0, 300, n), rng.normal(0, 0.01, n)


# ---------------------------------------------------------------- analytic cases


@pytest.mark.parametrize("reference", REFERENCES)
def test_perfect_tilted_plane_has_zero_flatness(reference):
    x, y = grid(3)
    h = 5.0 + 0.003 * x - 0.0015 * y
    r = evaluate_flatness(x, y, h, reference, ref_points=CORNERS_3X3)
    assert r.flatness_mm == pytest.approx(0.0, abs=1e-12)
    assert (r.plane.a, r.plane.b, r.plane.c_mm) == pytest.approx((0.003, -0.0015, 5.0), abs=1e-12)


@pytest.mark.parametrize("reference", REFERENCES)
def test_single_bump_flatness_is_the_bump_height(reference):
    x, y = grid(3)
    h = 0.002 * x + 0.001 * y
    h[4] += 0.05
    assert evaluate_flatness(x, y, h, reference, ref_points=CORNERS_3X3).flatness_mm == pytest.approx(0.05)


@pytest.mark.parametrize("reference", REFERENCES)
def test_single_bump_is_the_upper_contact_and_the_flat_points_the_lower(reference):
    x, y = grid(3)
    h = 0.002 * x
    h[4] += 0.05
    r = evaluate_flatness(x, y, h, reference, ref_points=CORNERS_3X3)
    assert r.upper_contact_points == (4,)
    assert r.lower_contact_points == (0, 1, 2, 3, 5, 6, 7, 8)
    assert r.contact_points == tuple(range(9))


def test_least_squares_contact_points_are_the_highest_and_lowest_points():
    x, y = grid(3)
    h = np.array([0.0, 0.01, 0.0, 0.0, 0.0, -0.02, 0.0, 0.0, 0.0])
    r = evaluate_flatness(x, y, h, "least-squares")
    assert r.upper_contact_points == (int(np.argmax(r.deviations_mm)),)
    assert r.lower_contact_points == (5,)


def test_least_squares_deviations_have_zero_mean_and_no_slope():
    x, y, h = random_points(3, n=12)
    d = evaluate_flatness(x, y, h, "least-squares").deviations_mm
    assert np.abs([d.sum(), d @ x, d @ y]).max() < 1e-9


def test_three_point_plane_passes_through_its_three_points():
    x, y, h = random_points(4, n=10)
    refs = (1, 5, 8)
    plane = fit_three_point_plane(x, y, h, refs)
    assert plane.height_mm(x[list(refs)], y[list(refs)]) == pytest.approx(h[list(refs)], abs=1e-12)
    r = evaluate_flatness(x, y, h, "three-point", ref_points=refs)
    assert r.deviations_mm[list(refs)] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


def test_slopes_are_reported_in_mm_per_m():
    x, y = grid(3)
    plane = fit_least_squares_plane(x, y, 0.004 * x - 0.002 * y)
    assert (plane.slope_x_mm_per_m, plane.slope_y_mm_per_m) == pytest.approx((4.0, -2.0))


def test_minimum_zone_deviations_are_about_the_mid_plane():
    x, y, h = random_points(5, n=9)
    r = evaluate_flatness(x, y, h, "minimum-zone")
    assert r.deviations_mm.max() == pytest.approx(r.flatness_mm / 2)
    assert r.deviations_mm.min() == pytest.approx(-r.flatness_mm / 2)
    assert r.deviations_mm == pytest.approx(h - r.plane.height_mm(x, y), abs=1e-12)


@pytest.mark.parametrize("reference", REFERENCES)
def test_flatness_ignores_an_added_plane(reference):
    x, y, h = random_points(6, n=9)
    f0 = evaluate_flatness(x, y, h, reference, ref_points=(0, 1, 2)).flatness_mm
    tilted = h + 0.01 * x - 0.02 * y + 3.0
    assert evaluate_flatness(x, y, tilted, reference, ref_points=(0, 1, 2)).flatness_mm == pytest.approx(f0)


# ---------------------------------------------------------------- the twisted square


@pytest.mark.parametrize("seed", range(5))
def test_twisted_rectangle_zone_is_half_the_twist_and_beats_every_three_point_plane(seed):
    rng = np.random.default_rng(seed)
    x = np.array([0.0, 300.0, 300.0, 0.0])
    y = np.array([0.0, 0.0, 200.0, 200.0])
    h = rng.normal(0, 0.01, 4) + 0.001 * x
    twist = abs(h[0] - h[1] + h[2] - h[3])  # analytic: the MZ planes contain the two diagonals
    mz = fit_minimum_zone(x, y, h)
    assert mz.width_mm == pytest.approx(twist / 2, rel=1e-9)
    assert mz.width_mm < min(three_point_widths(x, y, h)) - 0.4 * twist
    assert sorted([mz.upper_contact_points, mz.lower_contact_points]) == [(0, 2), (1, 3)]


def test_twisted_saddle_grid_equals_the_analytic_zone_below_every_hull_facet_plane():
    g = np.array([-1.5, -0.5, 0.5, 1.5])
    X, Y = np.meshgrid(g, g)
    x, y = 100.0 * X.ravel(), 100.0 * Y.ravel()
    h = 0.01 * X.ravel() * Y.ravel()  # saddle; by its symmetries the MZ plane is z = 0
    analytic = 2 * 0.01 * 1.5 * 1.5
    mz = fit_minimum_zone(x, y, h)
    assert mz.width_mm == pytest.approx(analytic, rel=1e-9)
    hull = ConvexHull(np.column_stack([x, y, h]))
    assert mz.width_mm < min(three_point_widths(x, y, h, candidates=hull.vertices)) - analytic / 2
    assert mz.upper_contact_points == (0, 15)  # corners with x*y > 0
    assert mz.lower_contact_points == (3, 12)


@pytest.mark.parametrize("seed", range(20))
def test_minimum_zone_never_exceeds_the_best_three_point_plane(seed):
    x, y, h = random_points(seed)
    mz = fit_minimum_zone(x, y, h)
    best_triple = min(three_point_widths(x, y, h))
    assert mz.width_mm <= best_triple + 1e-12
    if max(len(mz.upper_contact_points), len(mz.lower_contact_points)) >= 3:  # a 3-1 optimum
        assert mz.width_mm == pytest.approx(best_triple, rel=1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_minimum_zone_equals_brute_force_over_all_lp_vertices(seed):
    x, y, h = random_points(100 + seed, n=6)
    exhaustive = min(three_point_widths(x, y, h) + two_two_widths(x, y, h))
    assert fit_minimum_zone(x, y, h).width_mm == pytest.approx(exhaustive, rel=1e-9)


def test_minimum_zone_contacts_lie_on_the_zone_planes():
    x, y, h = random_points(7, n=15)
    mz = fit_minimum_zone(x, y, h)
    d = mz.deviations_mm
    assert d[list(mz.upper_contact_points)] == pytest.approx(mz.width_mm / 2, abs=1e-12)
    assert d[list(mz.lower_contact_points)] == pytest.approx(-mz.width_mm / 2, abs=1e-12)
    assert len(mz.upper_contact_points) + len(mz.lower_contact_points) >= 4


def test_minimum_zone_sensitivity_matches_finite_differences():
    x, y, h = random_points(8, n=10)
    mz = fit_minimum_zone(x, y, h)
    step = 1e-7
    fd = [(fit_minimum_zone(x, y, h + step * e).width_mm - mz.width_mm) / step for e in np.eye(x.size)]
    assert mz.height_sensitivity == pytest.approx(fd, abs=1e-5)


# ---------------------------------------------------------------- input errors


@pytest.mark.parametrize(
    ("refs", "message"),
    [((0, 1, 2), "collinear"), ((0, 1, 9), "out of range"), ((0, 0, 4), "distinct"), ((0, 4), "exactly 3")],
)
def test_three_point_reference_rejects_bad_points(refs, message):
    x, y = grid(3)
    with pytest.raises(ValueError, match=message):
        fit_three_point_plane(x, y, np.zeros(9), refs)


@pytest.mark.parametrize(
    ("x", "y", "h", "message"),
    [
        ([0, 1], [0, 1], [0, 0], "at least 3 points"),
        ([0, 1, 0], [0, 0, 1], [0, np.nan, 0], "height_mm is not finite"),
        ([0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1], "duplicate points: 1 and 3"),
        ([0, 1, 2], [0, 1, 2], [0, 0, 1], "collinear"),
    ],
)
@pytest.mark.parametrize("reference", ["least-squares", "minimum-zone"])
def test_bad_point_sets_are_rejected(x, y, h, message, reference):
    with pytest.raises(ValueError, match=message):
        evaluate_flatness(x, y, h, reference)


def test_three_point_reference_without_points_is_rejected():
    x, y = grid(3)
    with pytest.raises(ValueError, match="needs ref_points"):
        evaluate_flatness(x, y, np.zeros(9), "three-point")


def test_unknown_reference_is_rejected():
    x, y = grid(3)
    with pytest.raises(ValueError, match="unknown reference"):
        evaluate_flatness(x, y, np.zeros(9), "best-guess")


# ---------------------------------------------------------------- pass/fail and uncertainty


def bump_case(height_mm: float = 0.05):
    x, y = grid(3)
    h = 0.001 * x
    h[4] += height_mm
    return x, y, h


def test_flatness_passes_below_and_fails_above_the_tolerance():
    x, y, h = bump_case()
    assert evaluate_flatness(x, y, h, tolerance_mm=0.051).passed is True
    assert evaluate_flatness(x, y, h, tolerance_mm=0.049).passed is False


def test_point_tolerance_flags_the_points_beyond_the_limit():
    x, y, h = bump_case()
    r = evaluate_flatness(x, y, h, "minimum-zone", point_tolerance_mm=0.02)  # mid-plane: +-0.025
    assert r.points_passed == (False,) * 9
    r = evaluate_flatness(x, y, h, "three-point", ref_points=CORNERS_3X3, point_tolerance_mm=0.02)
    assert [i for i, ok in enumerate(r.points_passed) if not ok] == [4]
    assert r.passed is False


@pytest.mark.parametrize("method", ["monte-carlo", "linear"])
@pytest.mark.parametrize("reference", REFERENCES)
def test_flatness_uncertainty_grows_with_point_uncertainty(reference, method):
    x, y, h = random_points(9, n=8)
    u1, u2 = (
        flatness_uncertainty_mm(x, y, h, u, reference, (0, 1, 2), method=method, n_samples=150)
        for u in (1e-4, 4e-4)
    )
    assert 0 < u1 < u2


def test_zero_point_uncertainty_gives_zero_flatness_uncertainty():
    x, y, h = bump_case()
    assert flatness_uncertainty_mm(x, y, h, 0.0, "minimum-zone") == 0.0


@pytest.mark.parametrize("reference", REFERENCES)
def test_monte_carlo_agrees_with_linearisation_when_contacts_are_clear(reference):
    x, y, h = random_points(10, n=8)
    lin = flatness_uncertainty_mm(x, y, h, 1e-6, reference, (0, 1, 2), method="linear")
    mc = flatness_uncertainty_mm(x, y, h, 1e-6, reference, (0, 1, 2), n_samples=800, seed=1)
    assert mc == pytest.approx(lin, rel=0.1)


def test_monte_carlo_is_reproducible_with_a_seed():
    x, y, h = random_points(11, n=8)
    a, b = (flatness_uncertainty_mm(x, y, h, 1e-3, "least-squares", n_samples=200, seed=5) for _ in range(2))
    assert a == b


def test_near_limit_is_flagged_within_two_uncertainties_of_the_tolerance():
    x, y, h = bump_case()
    u_point = np.full(9, 1e-3)
    r = evaluate_flatness(x, y, h, "minimum-zone", u_mm=u_point, n_samples=100)
    assert r.u_flatness_mm > 0 and r.near_limit is None  # no tolerance, nothing to be near
    near = evaluate_flatness(x, y, h, "minimum-zone", tolerance_mm=r.flatness_mm + r.u_flatness_mm,
                             u_mm=u_point, n_samples=100)
    far = evaluate_flatness(x, y, h, "minimum-zone", tolerance_mm=r.flatness_mm + 3 * r.u_flatness_mm,
                            u_mm=u_point, n_samples=100)
    assert (near.passed, near.near_limit) == (True, True)
    assert (far.passed, far.near_limit) == (True, False)


def test_point_uncertainty_combines_spread_and_centring_in_quadrature():
    assert point_standard_uncertainty_mm(0.003, 0.004) == pytest.approx(0.005)
    assert point_standard_uncertainty_mm(0.006, 0.0, n_readings=4) == pytest.approx(0.003)


# ---------------------------------------------------------------- drift


def test_drift_from_a_final_revisit_is_the_height_change():
    d = estimate_drift(1.000, [(20, 1.004)])
    assert (d.rate_mm_per_index, d.drift_mm) == pytest.approx((0.0002, 0.004))


@pytest.mark.parametrize("model", ["linear", "piecewise"])
def test_drift_correction_removes_a_synthetic_linear_drift(model):
    x, y = grid(4)
    true_h = 0.01 * np.sin(x / 100.0) * np.cos(y / 150.0)
    rate = 3e-4  # mm per measurement
    k = 5  # point 0 is re-read after every 5 points and at the end
    seq, heights, revisits, s = [], [], [], 0
    for i in range(x.size):
        seq.append(s)
        heights.append(true_h[i] + rate * s)
        s += 1
        if (i + 1) % k == 0 or i == x.size - 1:
            revisits.append((s, true_h[0] + rate * s))
            s += 1
    drift = estimate_drift(heights[0], revisits)
    assert drift.drift_mm == pytest.approx(rate * revisits[-1][0])
    corrected = correct_drift(heights, drift, seq, model=model)
    assert corrected == pytest.approx(true_h, abs=1e-12)


def test_drift_needs_a_revisit():
    with pytest.raises(ValueError, match="at least one revisit"):
        estimate_drift(1.0, [])


def test_drift_revisits_must_come_after_the_first_reading():
    with pytest.raises(ValueError, match="after the first reading"):
        estimate_drift(1.0, [(0, 1.1)])


def test_drift_is_zero_at_the_first_reading():
    d = DriftEstimate((3.0, 10.0), (1.0, 1.7), 0.1, 0.7)
    assert d.drift_at_mm([3.0, 10.0]) == pytest.approx([0.0, 0.7])


def test_the_monte_carlo_s_basis_evaluator_is_the_lp_exactly():
    """minimum_zone_width_fn re-solves the LP's optimal basis per draw and checks it: the same
    width as the LP for draws that keep the contacts and for draws far enough to change them
    (those go to the LP), and the LP itself for a degenerate start (a perfect plane)."""
    rng = np.random.default_rng(11)
    changed = 0
    for n in (9, 16, 40):
        x, y = rng.uniform(0, 10000, n), rng.uniform(0, 10000, n)
        h = 0.3 * np.sin(x / 2000) * np.cos(y / 3000) + rng.normal(0, 0.05, n)
        width = minimum_zone_width_fn(x, y, h)
        base = fit_minimum_zone(x, y, h)
        for sigma in (0.003, 0.05):
            for _ in range(20):
                hk = h + rng.normal(0, sigma, n)
                lp = fit_minimum_zone(x, y, hk)
                changed += set(lp.upper_contact_points) != set(base.upper_contact_points)
                assert width(hk) == pytest.approx(lp.width_mm, abs=1e-12)
    assert changed > 0  # some draws did change the contacts
    x, y = np.array([0.0, 1000, 0, 1000, 500]), np.array([0.0, 0, 1000, 1000, 500])
    flat = minimum_zone_width_fn(x, y, 0.001 * x)
    assert flat(0.001 * x) == pytest.approx(0.0, abs=1e-12)
    bumped = 0.001 * x + np.array([0, 0, 0, 0, 0.01])
    assert flat(bumped) == pytest.approx(fit_minimum_zone(x, y, bumped).width_mm, abs=1e-12)


def test_the_basis_evaluator_takes_draws_that_keep_the_contacts_without_the_lp(monkeypatch):
    """A 3 x 3 grid whose zone touches only three points (a 2-1 contact: the plane may turn about
    the lower line): draws small beside the heights' spread keep the contacts and need no LP."""
    import backend.analysis.flatness as flatness

    rng = np.random.default_rng(5)
    x, y = np.tile([0.0, 2000.0, 4000.0], 3), np.repeat([0.0, 2000.0, 4000.0], 3)
    h = rng.normal(0, 0.05, 9)
    assert np.count_nonzero(np.abs(fit_minimum_zone(x, y, h).height_sensitivity) > 1e-9) == 3
    width = minimum_zone_width_fn(x, y, h)
    calls = []
    real = flatness.fit_minimum_zone
    monkeypatch.setattr(flatness, "fit_minimum_zone", lambda *a, **k: calls.append(1) or real(*a, **k))
    draws = [h + rng.normal(0, 0.001, 9) for _ in range(200)]
    got = [width(hk) for hk in draws]
    assert len(calls) < 10
    assert got == pytest.approx([real(x, y, hk).width_mm for hk in draws], abs=1e-12)


def test_the_bases_of_earlier_draws_serve_later_ones_near_a_tie(monkeypatch):
    """Two contact sets almost tied (a 3 x 3 grid whose centre and a corner nearly share the low
    plane): draws alternate between them; after the first LP solve of each set its basis serves,
    exactly (the widths of the LP), and the LP is called for a few draws only."""
    import backend.analysis.flatness as flatness

    x, y = grid(3, 5000.0)
    h = np.array([0.0, 0.31, 0.52, 0.28, -0.001, 0.33, 0.49, 0.30, 0.02])
    rng = np.random.default_rng(5)
    draws = [h + rng.normal(0.0, 0.003, 9) for _ in range(300)]
    expected = [fit_minimum_zone(x, y, d).width_mm for d in draws]
    sets = {(fit_minimum_zone(x, y, d).upper_contact_points, fit_minimum_zone(x, y, d).lower_contact_points)
            for d in draws}
    assert len(sets) >= 2  # the draws do change the contacts
    calls = []
    real = flatness.fit_minimum_zone
    monkeypatch.setattr(flatness, "fit_minimum_zone", lambda *a, **k: calls.append(1) or real(*a, **k))
    width = flatness.minimum_zone_width_fn(x, y, h)
    got = [width(d) for d in draws]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert len(calls) <= 1 + 3 * len(sets)  # the start, then about one solve per contact set
