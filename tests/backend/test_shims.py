"""backend/analysis/shims.py: the minimum-shim LP against brute force and known cases, the other
references, and shim-set stacks with their residuals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.analysis.shims import compute_shims, minimum_shim_plane, nearest_stack, shim_stacks

SHIM_SET = (0.05, 0.1, 0.2, 0.5, 1.0)


def brute_force_total_mm(x, y, h) -> float:
    """Least total shim over every plane through three feet that lies on or above all feet (the
    LP's optimum is such a vertex), computed without the LP."""
    best = np.inf
    for i, j, k in itertools.combinations(range(len(x)), 3):
        M = np.array([[x[i], y[i], 1.0], [x[j], y[j], 1.0], [x[k], y[k], 1.0]])
        if abs(np.linalg.det(M)) < 1e-9:
            continue
        a, b, c = np.linalg.solve(M, [h[i], h[j], h[k]])
        s = a * np.asarray(x) + b * np.asarray(y) + c - np.asarray(h)
        if s.min() >= -1e-9:
            best = min(best, float(s.sum()))
    return best


@pytest.mark.parametrize("seed", range(12))
def test_minimum_shim_total_equals_brute_force_on_random_machines(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 9))
    x, y = rng.uniform(0, 2000, n), rng.uniform(0, 1200, n)
    h = rng.normal(0, 0.3, n) + 1e-4 * x
    plan = compute_shims(x, y, h)
    assert plan.shims_mm.min() >= 0.0
    assert plan.total_mm == pytest.approx(brute_force_total_mm(x, y, h), abs=1e-8)  # 10 pm
    # the shimmed feet lie in the reported plane
    np.testing.assert_allclose(h + plan.shims_mm, plan.plane.height_mm(x, y), atol=1e-9)


def test_three_feet_need_no_shim():
    plan = compute_shims([0, 1000, 0], [0, 0, 800], [0.3, -0.2, 0.1])
    np.testing.assert_allclose(plan.shims_mm, 0.0, atol=1e-9)


def test_one_low_corner_of_a_square_gets_exactly_its_depth():
    # a flat table with one foot 0.4 mm low: shim that foot, nothing else
    plan = compute_shims([0, 1000, 1000, 0], [0, 0, 1000, 1000], [0.0, 0.0, -0.4, 0.0])
    np.testing.assert_allclose(plan.shims_mm, [0, 0, 0.4, 0], atol=1e-9)
    assert plan.plane.a == pytest.approx(0.0, abs=1e-12) and plan.plane.b == pytest.approx(0.0, abs=1e-12)


def test_tie_on_a_rectangle_takes_the_least_tilted_plane():
    # centroid on the B-D diagonal: every plane through B and D with A, C below has the same total
    # (0.45 mm); the least tilted of them (|a| + |b| smallest) puts A on it and all of it under C
    x, y, h = [0, 1000, 1000, 0], [0, 0, 600, 600], [0.1, 0.3, -0.05, 0.2]
    plan = compute_shims(x, y, h)
    assert plan.total_mm == pytest.approx(0.45, abs=1e-9)
    # tilt family through B, D: a = (0.3 - c)/1000, b = (0.2 - c)/600 with c = P(0, 0) in [0.1, 0.5];
    # |a| + |b| (x 1000) = |0.3 - c| + 1.667 |0.2 - c| is least at c = 0.2
    np.testing.assert_allclose(plan.shims_mm, [0.1, 0, 0.35, 0], atol=1e-9)


def test_minimum_shim_never_needs_more_than_least_squares_or_three_point():
    rng = np.random.default_rng(42)
    x, y = rng.uniform(0, 1500, 6), rng.uniform(0, 900, 6)
    h = rng.normal(0, 0.2, 6)
    best = compute_shims(x, y, h).total_mm
    ls = compute_shims(x, y, h, reference="least-squares")
    tp = compute_shims(x, y, h, reference="three-point", ref_points=(0, 1, 2))
    assert best <= ls.total_mm + 1e-9 and best <= tp.total_mm + 1e-9  # LP round-off
    assert ls.shims_mm.min() == pytest.approx(0.0, abs=1e-12)  # raised until the highest foot gets none
    assert tp.shims_mm.min() >= 0.0


def test_three_point_plane_goes_through_the_chosen_feet_when_the_others_are_below():
    x, y = [0, 1000, 0, 1000], [0, 0, 1000, 1000]
    h = [0.0, 0.1, 0.2, -0.5]  # foot 3 is below the plane through 0, 1, 2 (which has it at 0.3)
    plan = compute_shims(x, y, h, reference="three-point", ref_points=(0, 1, 2))
    np.testing.assert_allclose(plan.shims_mm, [0, 0, 0, 0.8], atol=1e-12)


def test_three_point_plane_is_raised_when_another_foot_is_above_it():
    x, y = [0, 1000, 0, 1000], [0, 0, 1000, 1000]
    h = [0.0, 0.1, 0.2, 0.5]  # 0.2 above the plane through 0, 1, 2
    plan = compute_shims(x, y, h, reference="three-point", ref_points=(0, 1, 2))
    np.testing.assert_allclose(plan.shims_mm, [0.2, 0.2, 0.2, 0.0], atol=1e-12)


def test_minimum_shim_plane_is_invariant_to_a_common_height_offset():
    x, y, h = [0, 900, 900, 0, 450], [0, 0, 500, 500, 250], np.array([0.1, 0.0, 0.3, -0.2, 0.05])
    p0, p1 = minimum_shim_plane(x, y, h), minimum_shim_plane(x, y, h + 12.5)
    assert p1.c_mm - p0.c_mm == pytest.approx(12.5, abs=1e-9)
    assert p1.a == pytest.approx(p0.a, abs=1e-12)


def test_collinear_feet_are_refused():
    with pytest.raises(ValueError, match="collinear"):
        compute_shims([0, 1, 2, 3], [0, 0, 0, 0], [0, 1, 0, 1])


def test_unknown_reference_is_refused():
    with pytest.raises(ValueError, match="unknown reference 'minimum-zone'"):
        compute_shims([0, 1, 0], [0, 0, 1], [0, 0, 0], reference="minimum-zone")


# ---------------------------------------------------------------- shim sets


def test_stacks_reach_every_multiple_of_the_thinnest_shim_up_to_their_range():
    totals = {round(t, 9) for t, _ in shim_stacks(SHIM_SET, 4)}
    assert all(round(0.05 * k, 9) in totals for k in range(0, 25))  # 0 .. 1.2 mm in 0.05 steps


def test_nearest_stack_prefers_fewer_pieces_on_a_tie():
    stacks = shim_stacks(SHIM_SET, 4)
    assert nearest_stack(0.3, stacks) == (pytest.approx(0.3), (0.2, 0.1))
    assert nearest_stack(0.225, stacks)[1] == (0.2,)  # 0.2 and 0.25 are equally near: one piece wins
    assert nearest_stack(0.02, stacks) == (0.0, ())  # nearer to no shim than to 0.05


@pytest.mark.parametrize("seed", range(5))
def test_shim_set_residual_is_at_most_half_the_thinnest_shim(seed):
    rng = np.random.default_rng(100 + seed)
    x, y = rng.uniform(0, 1000, 6), rng.uniform(0, 1000, 6)
    h = rng.normal(0, 0.3, 6)
    plan = compute_shims(x, y, h, shim_set_mm=SHIM_SET)
    assert plan.ideal_shims_mm.max() < 4.0  # within reach of 4 pieces (4 mm)
    np.testing.assert_allclose(plan.residual_mm, plan.shims_mm - plan.ideal_shims_mm, atol=1e-12)
    assert np.abs(plan.residual_mm).max() <= 0.025 + 1e-9
    np.testing.assert_allclose([sum(p) for p in plan.pieces_mm], plan.shims_mm, atol=1e-12)
    assert all(len(p) <= 4 for p in plan.pieces_mm)
    assert set(itertools.chain(*plan.pieces_mm)) <= set(SHIM_SET)


def test_a_shim_beyond_reach_of_the_stack_reports_the_shortfall():
    plan = compute_shims([0, 1000, 0, 1000], [0, 0, 1000, 1000], [0, 0, 0, -5.0], shim_set_mm=(0.5, 1.0),
                         max_pieces=3)
    assert plan.shims_mm[3] == pytest.approx(3.0)
    assert plan.residual_mm[3] == pytest.approx(-2.0)


@pytest.mark.parametrize("bad, match", [((0.1, -0.2), "positive"), ((0.1, 0.1), "repeats"), ((), "empty")])
def test_bad_shim_sets_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        compute_shims([0, 1, 0], [0, 0, 1], [0, 0, -0.1], shim_set_mm=bad)
