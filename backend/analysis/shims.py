"""Shims that put a machine's feet in one plane (docs/levelling.md).

A machine stands on n >= 3 feet at (x_i, y_i) whose measured heights are h_i (mm, the laser's
reading on each foot). A shim s_i >= 0 under foot i raises it to h_i + s_i; shims only raise. The
feet are in one plane P(x, y) = a x + b y + c when h_i + s_i = P(x_i, y_i) for every i, so the
plane fixes the shims: s_i = P(x_i, y_i) - h_i, and P must lie on or above every foot.

References (the plane's tilt and height):

* ``minimum-shim``: the least total shim. Minimise sum_i s_i = sum_i (a x_i + b y_i + c - h_i)
  over (a, b, c) subject to a x_i + b y_i + c >= h_i, a linear program (scipy ``linprog``, HiGHS).
  In coordinates centred on the feet's centroid (x_bar, y_bar) the sum of the x and y terms is
  zero, so the objective is n (P(x_bar, y_bar) - mean h): the LP looks for the lowest plane over
  the centroid that lies on or above every foot. Its optimum is a vertex of three active
  constraints: a plane through three feet (a facet of the upper convex hull of the points
  (x_i, y_i, h_i) whose projection covers the centroid), with every other foot below it. When the
  centroid lies on an edge of that hull (four feet on a rectangle, the centroid on a diagonal)
  several planes give the same least total; of those we take the least tilted one (a second LP:
  minimise |a| W + |b| W, W the machine's larger extent, subject to every shim >= 0 and the total
  <= the optimum), so a level machine with one low foot gets one shim under that foot, not two
  half shims that tilt it.
* ``least-squares``: the tilt of the least-squares plane through the feet, raised until no foot
  needs a negative shim (the highest foot about it gets none).
* ``three-point``: the plane through three chosen feet (say the ones of a fixed frame), raised the
  same way if another foot stands above it (then the chosen feet get shims too).

Shim sets: a fitter has shims of a few thicknesses (for example 0.05, 0.1, 0.2, 0.5, 1.0 mm),
any number of each. Each foot gets the combination of at most ``max_pieces`` shims whose total is
nearest to its ideal shim (ties: fewer pieces, then the thinner stack); no shim is the empty
combination (0 mm). The residual of foot i is achieved_i - ideal_i: how far the foot stands above
(+) or below (-) the plane after shimming. Nearest rather than "not exceeding" halves the worst
residual (at most half the thinnest shim while the ideal is within reach of max_pieces shims).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.analysis.flatness import (
    Plane,
    _check_layout,
    _points,
    fit_least_squares_plane,
    fit_three_point_plane,
)

SHIM_REFERENCES: tuple[str, ...] = ("minimum-shim", "least-squares", "three-point")
DEFAULT_MAX_PIECES = 4
LP_TOL_MM = 1e-12  # slack on the least total in the tie-break LP


def _linprog(**kwargs):
    from scipy.optimize import linprog  # lazy: scipy.optimize costs ~1 s of every service start

    return linprog(**kwargs)


@dataclass(frozen=True)
class ShimPlan:
    reference: str
    plane: Plane  # the plane the shimmed feet lie in
    ideal_shims_mm: NDArray[np.float64]  # P(x_i, y_i) - h_i, all >= 0
    shims_mm: NDArray[np.float64]  # what goes under each foot (the ideal, or the shim-set stack)
    residual_mm: NDArray[np.float64]  # shims_mm - ideal_shims_mm
    pieces_mm: tuple[tuple[float, ...], ...] | None = None  # the stack under each foot
    shim_set_mm: tuple[float, ...] | None = None
    max_pieces: int | None = None
    ref_points: tuple[int, int, int] | None = None

    @property
    def total_mm(self) -> float:
        return float(self.shims_mm.sum())


def minimum_shim_plane(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike) -> Plane:
    """The plane of least total shim (see the module docstring), by linear programming."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    _check_layout(x, y)
    mx, my = float(x.mean()), float(y.mean())
    scale = max(float(np.ptp(x)), float(np.ptp(y)))  # slopes in mm per `scale` keep HiGHS well scaled
    A = np.column_stack([(x - mx) / scale, (y - my) / scale, np.ones_like(x)])
    # stage 1: minimise the height over the centroid, every foot on or below the plane
    res = _linprog(c=[0.0, 0.0, 1.0], A_ub=-A, b_ub=-h, bounds=[(None, None)] * 3, method="highs")
    if res.status != 0:  # pragma: no cover - bounded and feasible for any non-collinear layout
        raise ValueError(f"minimum-shim LP failed: {res.message}")
    c_star = float(res.x[2])
    # stage 2 (ties): the least tilt among the planes of least total, minimise |a| + |b| (scaled)
    # with p >= |a|, q >= |b|; variables (a, b, c, p, q)
    A2 = np.vstack([
        np.column_stack([-A, np.zeros((x.size, 2))]),  # plane_i >= h_i
        [[1.0, 0.0, 0.0, -1.0, 0.0], [-1.0, 0.0, 0.0, -1.0, 0.0],
         [0.0, 1.0, 0.0, 0.0, -1.0], [0.0, -1.0, 0.0, 0.0, -1.0],
         [0.0, 0.0, 1.0, 0.0, 0.0]],  # c <= c* (+ round-off slack)
    ])
    b2 = np.concatenate([-h, [0.0, 0.0, 0.0, 0.0, c_star + LP_TOL_MM]])
    res2 = _linprog(c=[0.0, 0.0, 0.0, 1.0, 1.0], A_ub=A2, b_ub=b2, bounds=[(None, None)] * 5, method="highs")
    coef = res2.x[:3] if res2.status == 0 else res.x
    a, b = float(coef[0]) / scale, float(coef[1]) / scale
    return Plane(a=a, b=b, c_mm=float(coef[2]) - a * mx - b * my)


def _raised(plane: Plane, x: NDArray, y: NDArray, h: NDArray) -> Plane:
    lift = float(np.max(h - plane.height_mm(x, y)))
    return Plane(plane.a, plane.b, plane.c_mm + lift)


def parse_shim_set(values: Sequence[float]) -> tuple[float, ...]:
    """Check a shim set: finite, positive, distinct thicknesses (sorted)."""
    out = []
    for v in values:
        v = float(v)
        if not np.isfinite(v) or v <= 0.0:
            raise ValueError(f"shim thicknesses must be positive finite numbers, got {v:g}")
        out.append(v)
    if not out:
        raise ValueError("the shim set is empty")
    if len(set(out)) != len(out):
        raise ValueError(f"the shim set repeats a thickness: {out}")
    return tuple(sorted(out))


def shim_stacks(shim_set_mm: Sequence[float], max_pieces: int) -> list[tuple[float, tuple[float, ...]]]:
    """Every stack of at most ``max_pieces`` shims from the set (any number of each thickness),
    as (total, pieces), ordered by total, then number of pieces."""
    if max_pieces < 1:
        raise ValueError(f"max_pieces must be >= 1, got {max_pieces}")
    stacks = [(0.0, ())]
    for k in range(1, max_pieces + 1):
        for combo in itertools.combinations_with_replacement(sorted(shim_set_mm, reverse=True), k):
            stacks.append((float(sum(combo)), combo))
    stacks.sort(key=lambda s: (round(s[0], 9), len(s[1])))
    return stacks


def nearest_stack(ideal_mm: float, stacks: list[tuple[float, tuple[float, ...]]]) -> tuple[float, tuple[float, ...]]:
    """The stack nearest to ``ideal_mm``; ties go to fewer pieces, then the thinner stack."""
    return min(stacks, key=lambda s: (round(abs(s[0] - ideal_mm), 9), len(s[1]), s[0]))


def compute_shims(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike, reference: str = "minimum-shim",
                  ref_points: Sequence[int] | None = None, shim_set_mm: Sequence[float] | None = None,
                  max_pieces: int = DEFAULT_MAX_PIECES) -> ShimPlan:
    """Shims under each foot for the chosen reference (module docstring), optionally as stacks of
    a shim set."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    _check_layout(x, y)
    refs = None
    if reference == "minimum-shim":
        plane = minimum_shim_plane(x, y, h)
    elif reference == "least-squares":
        plane = _raised(fit_least_squares_plane(x, y, h), x, y, h)
    elif reference == "three-point":
        if ref_points is None:
            raise ValueError("the three-point reference needs three feet (ref_points)")
        refs = tuple(int(i) for i in ref_points)
        plane = _raised(fit_three_point_plane(x, y, h, refs), x, y, h)
    else:
        raise ValueError(f"unknown reference {reference!r}: use one of {', '.join(SHIM_REFERENCES)}")
    if ref_points is not None and reference != "three-point":
        raise ValueError("ref_points are only used with the three-point reference")
    ideal = np.maximum(plane.height_mm(x, y) - h, 0.0)  # LP round-off can leave -1e-12
    if shim_set_mm is None:
        return ShimPlan(reference, plane, ideal, ideal.copy(), np.zeros_like(ideal), ref_points=refs)
    shim_set = parse_shim_set(shim_set_mm)
    stacks = shim_stacks(shim_set, max_pieces)
    chosen = [nearest_stack(float(s), stacks) for s in ideal]
    shims = np.array([c[0] for c in chosen])
    return ShimPlan(reference, plane, ideal, shims, shims - ideal, tuple(c[1] for c in chosen),
                    shim_set, max_pieces, refs)
