"""Flatness of measured points (x_mm, y_mm, height_mm) about a reference plane.

Every reference plane is written z = a*x + b*y + c with a, b dimensionless (mm/mm) and c in mm;
the deviation of point i is d_i = height_i - (a*x_i + b*y_i + c) and the flatness is the
peak-to-valley max(d) - min(d), whatever the reference:

* ``least-squares``: the plane minimising sum(d_i**2); deviations have zero mean.
* ``three-point``: the plane through three chosen points (their deviations are 0).
* ``minimum-zone``: the exact minimum zone (ISO 12781 MZ plane) by the linear program
      minimise w over (a, b, c, w)  subject to  0 <= h_i - (a x_i + b y_i + c) <= w  for all i,
  solved with scipy's HiGHS. Its optimum is a vertex with four active constraints: either 3
  points on one zone plane and 1 on the other, or 2 and 2 (a twisted surface); solvers that
  only try planes through three points (or hull facets) miss the 2-2 case and overestimate.
  The reported plane is the zone's MID-plane, so minimum-zone deviations lie in [-w/2, +w/2].

Contact points are the points that set the flatness: for the minimum zone the points on the
upper and lower zone planes (active LP constraints, within ``contact_tol_mm``); for the other
references the highest and lowest points about the plane (all of them if tied within the tolerance).

Uncertainty: each point has a standard uncertainty u_i (mm) of its height, e.g. from
``point_standard_uncertainty_mm``. u(flatness) is propagated either by Monte Carlo (GUM
Supplement 1: heights resampled as h + u*N(0, 1), seeded, the whole evaluation repeated) or by
linearisation: the flatness is locally linear in the contact heights, w = sum g_i h_i with
g = d(max d - min d)/dh for least-squares/three-point and g = the LP dual values for the
minimum zone, so u(w)^2 = sum (g_i u_i)^2.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Reference = Literal["least-squares", "three-point", "minimum-zone"]
REFERENCES: tuple[str, ...] = ("least-squares", "three-point", "minimum-zone")
UncertaintyMethod = Literal["monte-carlo", "linear"]
COVERAGE_FACTOR = 2.0
DEFAULT_CONTACT_TOL_MM = 1e-9
PASS_SLACK_MM = 1e-12  # pass/fail comparisons forgive float rounding (a femtometre), nothing more


@dataclass(frozen=True)
class Plane:
    """z = a*x + b*y + c_mm; a, b in mm/mm."""

    a: float
    b: float
    c_mm: float

    @property
    def slope_x_mm_per_m(self) -> float:
        return 1000.0 * self.a

    @property
    def slope_y_mm_per_m(self) -> float:
        return 1000.0 * self.b

    def height_mm(self, x_mm: ArrayLike, y_mm: ArrayLike) -> NDArray[np.float64]:
        return self.a * np.asarray(x_mm, float) + self.b * np.asarray(y_mm, float) + self.c_mm


@dataclass(frozen=True)
class MinimumZone:
    plane: Plane  # the zone's mid-plane
    width_mm: float
    deviations_mm: NDArray[np.float64]  # about the mid-plane, in [-w/2, w/2]
    upper_contact_points: tuple[int, ...]
    lower_contact_points: tuple[int, ...]
    height_sensitivity: NDArray[np.float64]  # d(width)/d(height_i) from the LP duals


@dataclass(frozen=True)
class FlatnessReport:
    reference: str
    flatness_mm: float
    plane: Plane
    deviations_mm: NDArray[np.float64]
    upper_contact_points: tuple[int, ...]
    lower_contact_points: tuple[int, ...]
    ref_points: tuple[int, int, int] | None = None
    tolerance_mm: float | None = None
    point_tolerance_mm: float | None = None
    flatness_passed: bool | None = None  # flatness_mm <= tolerance_mm
    points_passed: tuple[bool, ...] | None = None  # |deviation_i| <= point_tolerance_mm
    passed: bool | None = None  # all the checks that were asked for
    u_flatness_mm: float | None = None
    uncertainty_method: str | None = None
    near_limit: bool | None = None  # tolerance inside the coverage interval (else |flatness - tol| < k*u)
    expanded_mm: float | None = None  # Monte Carlo with a budget: half-width covering the 95 % interval
    coverage_interval_mm: tuple[float, float] | None = None
    bias_mm: float | None = None  # mean of the Monte Carlo draws minus the flatness (max - min bias)
    budget_mm: dict | None = None  # contribution of each term to u(flatness)

    @property
    def contact_points(self) -> tuple[int, ...]:
        return tuple(sorted(set(self.upper_contact_points) | set(self.lower_contact_points)))

    @property
    def expanded_uncertainty_mm(self) -> float | None:
        if self.expanded_mm is not None:
            return self.expanded_mm
        return None if self.u_flatness_mm is None else COVERAGE_FACTOR * self.u_flatness_mm


@dataclass(frozen=True)
class DriftEstimate:
    """Laser drift seen on repeated readings of one point: drift(s) = height(s) - height(first)."""

    sequence_index: tuple[float, ...]  # first reading, then the revisits (index or time)
    height_mm: tuple[float, ...]
    rate_mm_per_index: float  # least-squares slope of height over sequence index
    drift_mm: float  # rate * (last - first): the drift over the checked span

    def drift_at_mm(self, sequence_index: ArrayLike, model: str = "linear") -> NDArray[np.float64]:
        """Drift at the given sequence indices, zero at the first reading. ``linear`` uses the fitted
        rate; ``piecewise`` interpolates between the revisits (held constant outside them)."""
        s = np.asarray(sequence_index, float)
        s0 = self.sequence_index[0]
        if model == "linear":
            return self.rate_mm_per_index * (s - s0)
        if model == "piecewise":
            order = np.argsort(self.sequence_index)
            si = np.asarray(self.sequence_index)[order]
            di = np.asarray(self.height_mm)[order] - self.height_mm[0]
            return np.interp(s, si, di)
        raise ValueError(f"unknown drift model {model!r}: use 'linear' or 'piecewise'")


# ---------------------------------------------------------------- input checks


def _points(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    x, y, h = (np.asarray(v, dtype=float).ravel() for v in (x_mm, y_mm, height_mm))
    if not (x.size == y.size == h.size):
        raise ValueError(f"x_mm, y_mm and height_mm differ in length ({x.size}, {y.size}, {h.size})")
    if x.size < 3:
        raise ValueError(f"need at least 3 points, got {x.size}")
    for name, v in (("x_mm", x), ("y_mm", y), ("height_mm", h)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ValueError(f"{name} is not finite (NaN or inf) at point {int(bad[0])}")
    return x, y, h


def duplicate_points(x_mm: ArrayLike, y_mm: ArrayLike) -> list[tuple[int, int]]:
    """Pairs (first, later) of point indices with the same (x, y)."""
    seen: dict[tuple[float, float], int] = {}
    pairs = []
    xs, ys = np.asarray(x_mm, float).tolist(), np.asarray(y_mm, float).tolist()
    for i, key in enumerate(zip(xs, ys, strict=True)):
        if key in seen:
            pairs.append((seen[key], i))
        else:
            seen[key] = i
    return pairs


def _check_layout(x: NDArray, y: NDArray) -> None:
    dup = duplicate_points(x, y)
    if dup:
        i, j = dup[0]
        raise ValueError(f"duplicate points: {i} and {j} have the same x_mm, y_mm")
    xy = np.column_stack([x - x.mean(), y - y.mean()])
    sv = np.linalg.svd(xy, compute_uv=False)
    if sv[1] <= 1e-12 * sv[0]:
        raise ValueError("the points are collinear in x, y: no plane is defined")


def _centred_design(x: NDArray, y: NDArray) -> tuple[NDArray, float, float]:
    mx, my = float(x.mean()), float(y.mean())
    return np.column_stack([x - mx, y - my, np.ones_like(x)]), mx, my


def _plane_from_centred(coef: NDArray, mx: float, my: float) -> Plane:
    a, b, c = (float(v) for v in coef)
    return Plane(a=a, b=b, c_mm=c - a * mx - b * my)


def _contacts(d: NDArray, tol_mm: float) -> tuple[tuple[int, ...], tuple[int, ...]]:
    upper = tuple(int(i) for i in np.flatnonzero(d >= d.max() - tol_mm))
    lower = tuple(int(i) for i in np.flatnonzero(d <= d.min() + tol_mm))
    return upper, lower


# ---------------------------------------------------------------- reference planes


def fit_least_squares_plane(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike) -> Plane:
    x, y, h = _points(x_mm, y_mm, height_mm)
    _check_layout(x, y)
    A, mx, my = _centred_design(x, y)
    coef, *_ = np.linalg.lstsq(A, h, rcond=None)
    return _plane_from_centred(coef, mx, my)


def _three_point_matrix(x: NDArray, y: NDArray, ref_points: Sequence[int]) -> NDArray:
    """Rows P with (a, b, c)_centred = P @ h[ref_points]; checks the choice of points."""
    refs = tuple(int(i) for i in ref_points)
    if len(refs) != 3:
        raise ValueError(f"three-point reference needs exactly 3 point indices, got {len(refs)}")
    for i in refs:
        if not 0 <= i < x.size:
            raise ValueError(f"reference point {i} out of range (0..{x.size - 1})")
    if len(set(refs)) != 3:
        raise ValueError(f"reference points must be distinct, got {list(refs)}")
    A, _, _ = _centred_design(x, y)
    M = A[list(refs)]
    ex = np.array([np.ptp(x), np.ptp(y)]).max()
    area2 = abs(np.linalg.det(np.column_stack([M[:, :2], np.ones(3)])))
    if area2 <= 1e-12 * ex**2:
        raise ValueError(f"reference points {list(refs)} are collinear in x, y: no plane through them")
    return np.linalg.inv(M)


def fit_three_point_plane(
    x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike, ref_points: Sequence[int]
) -> Plane:
    x, y, h = _points(x_mm, y_mm, height_mm)
    P = _three_point_matrix(x, y, ref_points)
    _, mx, my = _centred_design(x, y)
    return _plane_from_centred(P @ h[[int(i) for i in ref_points]], mx, my)


def fit_minimum_zone(
    x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike, contact_tol_mm: float = DEFAULT_CONTACT_TOL_MM
) -> MinimumZone:
    """Exact minimum zone by linear programming (see the module docstring).

    For conditioning the LP is solved on the least-squares residuals r (a plane added to the
    heights changes nothing) in scaled units: x, y centred and divided by half their span,
    r divided by max|r|; the solution is mapped back to mm."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    _check_layout(x, y)
    n = x.size
    A, mx, my = _centred_design(x, y)
    coef0, *_ = np.linalg.lstsq(A, h, rcond=None)
    r = h - A @ coef0
    sz = float(np.max(np.abs(r)))
    if sz <= 1e-13 * max(1.0, float(np.max(np.abs(h)))):  # already a perfect plane
        everyone = tuple(range(n))
        return MinimumZone(_plane_from_centred(coef0, mx, my), 0.0, r, everyone, everyone, np.zeros(n))
    s = max(float(np.ptp(x)), float(np.ptp(y))) / 2.0
    xs, ys, rn = A[:, 0] / s, A[:, 1] / s, r / sz
    lower_rows = np.column_stack([xs, ys, np.ones(n), np.zeros(n)])  # plane_i <= r_i
    upper_rows = np.column_stack([-xs, -ys, -np.ones(n), -np.ones(n)])  # r_i - plane_i <= w
    from scipy.optimize import linprog  # lazy: scipy.optimize costs ~1 s of every service start

    res = linprog(
        c=[0.0, 0.0, 0.0, 1.0],
        A_ub=np.vstack([lower_rows, upper_rows]),
        b_ub=np.concatenate([rn, -rn]),
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if res.status != 0:  # pragma: no cover - the LP is always feasible and bounded
        raise RuntimeError(f"minimum-zone LP failed: {res.message}")
    al, be, ga, w = (float(v) for v in res.x)
    below = sz * (rn - (al * xs + be * ys + ga))  # height above the lower zone plane, in [0, w]
    width = sz * w
    deviations = below - width / 2.0
    slack = sz * np.asarray(res.ineqlin.residual)
    lower = tuple(int(i) for i in np.flatnonzero(slack[:n] <= contact_tol_mm))
    upper = tuple(int(i) for i in np.flatnonzero(slack[n:] <= contact_tol_mm))
    # dw/db_ub are the marginals; b = (r, -r), and (I - H) adds nothing since the duals balance planes.
    marg = np.asarray(res.ineqlin.marginals)
    sensitivity = marg[:n] - marg[n:]
    coef = coef0 + sz * np.array([al / s, be / s, ga + w / 2.0])
    return MinimumZone(_plane_from_centred(coef, mx, my), width, deviations, upper, lower, sensitivity)


MAX_BASES = 8  # optimal LP bases a Monte Carlo keeps for its later draws (``minimum_zone_width_fn``)


def _zone_basis(rows: NDArray, x: NDArray, y: NDArray, h: NDArray, mz: MinimumZone):
    """The optimal basis of the minimum zone ``mz`` of heights h: (contact rows, zone at h, the
    pseudo-inverse step of the contact equations, the contact heights), or None without 1-4 contacts."""
    active = np.flatnonzero(np.abs(mz.height_sensitivity) > 1e-9)
    if active.size == 0 or active.size > 4:
        return None
    lower_plane = mz.plane.height_mm(x, y) - mz.width_mm / 2.0
    v0 = np.append(np.linalg.lstsq(rows, lower_plane, rcond=None)[0], mz.width_mm)
    upper = (mz.height_sensitivity[active] > 0).astype(float)  # upper contacts: h_i - plane_i = w
    return active, v0, np.linalg.pinv(np.column_stack([rows[active], upper])), h[active]


def minimum_zone_width_fn(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike,
                          mz: MinimumZone | None = None) -> Callable[[NDArray], float]:
    """hk -> minimum-zone width of heights hk at the same points, for the Monte Carlo's thousand
    draws near height_mm. Exact, not an approximation: the heights enter the LP only in its
    right-hand side, so the dual solution of an optimal basis (the LP duals, non-zero on the contact
    constraints) stays dual feasible for any heights (LP sensitivity analysis, e.g. Bertsimas &
    Tsitsiklis, Introduction to Linear Optimization, 5.1). For a draw hk the zone is moved the
    least that keeps a basis's contacts exact (its zone plus the pseudo-inverse step of the
    contact equations); if that zone holds every point, complementary slackness with the same duals
    proves it optimal. The bases tried are the one at height_mm and those of the draws that went to
    the LP (up to ``MAX_BASES``, the last one that served first): near a tie of two contact sets
    (a clean floor's 3 x 3 grid) half of the draws change the contacts, but among a few sets.
    ``mz``: the zone of height_mm if the caller has it (its contact tolerance does not matter here)."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    A, _, _ = _centred_design(x, y)
    s = max(float(np.ptp(x)), float(np.ptp(y))) / 2.0
    rows = np.column_stack([A[:, 0] / s, A[:, 1] / s, np.ones(x.size)])
    first = _zone_basis(rows, x, y, h, mz if mz is not None else fit_minimum_zone(x, y, h))
    bases = [] if first is None else [first]

    def width(hk: NDArray) -> float:
        hk = np.asarray(hk, float)
        tol = 1e-9 * max(1.0, float(np.max(np.abs(hk))))
        for k, (active, v0, step, h_active) in enumerate(bases):
            v = v0 + step @ (hk[active] - h_active)
            e = hk - rows @ v[:3]
            if v[3] >= -tol and float(np.min(e)) >= -tol and float(np.max(e)) <= v[3] + tol:
                if k:
                    bases.insert(0, bases.pop(k))
                return float(max(v[3], 0.0))
        mz = fit_minimum_zone(x, y, hk)
        basis = _zone_basis(rows, x, y, hk, mz)
        if basis is not None:
            bases.insert(0, basis)
            del bases[MAX_BASES:]
        return mz.width_mm

    return width


# ---------------------------------------------------------------- evaluation


def _reference_fit(
    x: NDArray, y: NDArray, h: NDArray, reference: str, ref_points: Sequence[int] | None, tol_mm: float,
    mz: MinimumZone | None = None,
) -> tuple[Plane, NDArray, tuple[int, ...], tuple[int, ...]]:
    """(plane, deviations, upper and lower contacts); ``mz``: the minimum zone of h fitted with tol_mm."""
    if reference == "minimum-zone":
        mz = mz if mz is not None else fit_minimum_zone(x, y, h, contact_tol_mm=tol_mm)
        return mz.plane, mz.deviations_mm, mz.upper_contact_points, mz.lower_contact_points
    if reference == "least-squares":
        plane = fit_least_squares_plane(x, y, h)
    elif reference == "three-point":
        if ref_points is None:
            raise ValueError("three-point reference needs ref_points (three point indices)")
        plane = fit_three_point_plane(x, y, h, ref_points)
    else:
        raise ValueError(f"unknown reference {reference!r}: use one of {', '.join(REFERENCES)}")
    d = h - plane.height_mm(x, y)
    return (plane, d, *_contacts(d, tol_mm))


def _projector(x: NDArray, y: NDArray, reference: str, ref_points: Sequence[int] | None) -> NDArray:
    """Matrix R with deviations d = R @ h for the linear references."""
    A, _, _ = _centred_design(x, y)
    n = x.size
    if reference == "least-squares":
        return np.eye(n) - A @ np.linalg.pinv(A)
    S = np.zeros((3, n))
    S[range(3), [int(i) for i in ref_points]] = 1.0
    return np.eye(n) - A @ _three_point_matrix(x, y, ref_points) @ S


def flatness_sensitivity(x: NDArray, y: NDArray, h: NDArray, reference: str,
                         ref_points: Sequence[int] | None, mz: MinimumZone | None = None) -> NDArray:
    """g = d(flatness)/d(height_i): LP duals for the minimum zone (``mz`` if the caller has it),
    max-min rows otherwise."""
    if reference == "minimum-zone":
        return (mz if mz is not None else fit_minimum_zone(x, y, h)).height_sensitivity
    R = _projector(x, y, reference, ref_points)
    d = R @ h
    return R[int(np.argmax(d))] - R[int(np.argmin(d))]


def flatness_uncertainty_mm(
    x_mm: ArrayLike,
    y_mm: ArrayLike,
    height_mm: ArrayLike,
    u_mm: ArrayLike,
    reference: str = "least-squares",
    ref_points: Sequence[int] | None = None,
    method: str = "monte-carlo",
    n_samples: int = 1000,
    seed: int = 0,
) -> float:
    """Standard uncertainty of the flatness from per-point height standard uncertainties u_mm."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    u = np.broadcast_to(np.asarray(u_mm, float), h.shape)
    if not np.all(np.isfinite(u)) or np.any(u < 0):
        raise ValueError("u_mm must be finite and >= 0")
    if not np.any(u > 0):
        return 0.0
    if method == "linear":
        g = flatness_sensitivity(x, y, h, reference, ref_points)
        return float(np.sqrt(np.sum((g * u) ** 2)))
    if method != "monte-carlo":
        raise ValueError(f"unknown uncertainty method {method!r}: use 'monte-carlo' or 'linear'")
    if n_samples < 2:
        raise ValueError("n_samples must be >= 2")
    rng = np.random.default_rng(seed)
    samples = np.empty(n_samples)
    for k in range(n_samples):
        hk = h + u * rng.standard_normal(h.size)
        samples[k] = float(np.ptp(_reference_fit(x, y, hk, reference, ref_points, 0.0)[1]))
    return float(np.std(samples, ddof=1))


def point_standard_uncertainty_mm(
    spread_mm: ArrayLike, centring_residual_mm: ArrayLike = 0.0, n_readings: ArrayLike = 1
) -> NDArray[np.float64]:
    """Per-point standard uncertainty of a height: the spread (standard deviation of the n readings
    averaged into the height, so spread/sqrt(n) for the mean) and the centring residual (the
    standard deviation of the beam-centring error left by the alignment loop) in quadrature."""
    spread = np.asarray(spread_mm, float)
    centring = np.asarray(centring_residual_mm, float)
    n = np.asarray(n_readings, float)
    if np.any(spread < 0) or np.any(centring < 0) or np.any(n < 1):
        raise ValueError("spread_mm and centring_residual_mm must be >= 0 and n_readings >= 1")
    return np.sqrt(spread**2 / n + centring**2)


def evaluate_flatness(
    x_mm: ArrayLike,
    y_mm: ArrayLike,
    height_mm: ArrayLike,
    reference: str = "least-squares",
    ref_points: Sequence[int] | None = None,
    tolerance_mm: float | None = None,
    point_tolerance_mm: float | None = None,
    u_mm: ArrayLike | None = None,
    uncertainty_method: str = "monte-carlo",
    n_samples: int = 1000,
    seed: int = 0,
    contact_tol_mm: float = DEFAULT_CONTACT_TOL_MM,
    budget=None,
) -> FlatnessReport:
    """Flatness about the chosen reference plane, with pass/fail and, given u_mm, its uncertainty.
    Given a ``budget`` (backend.analysis.uncertainty.PointBudget) instead, the uncertainty is the
    Monte Carlo of that module: coverage interval, bias and each term's contribution."""
    x, y, h = _points(x_mm, y_mm, height_mm)
    _check_layout(x, y)
    for name, t in (("tolerance_mm", tolerance_mm), ("point_tolerance_mm", point_tolerance_mm)):
        if t is not None and not (np.isfinite(t) and t >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {t}")
    # the minimum zone's LP solved once: the reference, the Monte Carlo's first basis, the sensitivity
    mz = fit_minimum_zone(x, y, h, contact_tol_mm=contact_tol_mm) if reference == "minimum-zone" else None
    plane, d, upper, lower = _reference_fit(x, y, h, reference, ref_points, contact_tol_mm, mz)
    flatness = float(np.ptp(d))
    refs = None if reference != "three-point" else tuple(int(i) for i in ref_points)  # type: ignore[union-attr]
    flat_ok = None if tolerance_mm is None else bool(flatness <= tolerance_mm + PASS_SLACK_MM)
    pts_ok = None
    if point_tolerance_mm is not None:
        pts_ok = tuple(bool(v) for v in np.abs(d) <= point_tolerance_mm + PASS_SLACK_MM)
    checks = [c for c in (flat_ok, None if pts_ok is None else all(pts_ok)) if c is not None]
    u_flat = near = None
    extra: dict = {}
    if budget is not None:
        from backend.analysis.uncertainty import monte_carlo_flatness

        def flatness_of(hk):
            return float(np.ptp(_reference_fit(x, y, hk, reference, refs, 0.0)[1]))

        if reference == "minimum-zone":  # the same LP, solved from its optimal basis where that holds
            flatness_of = minimum_zone_width_fn(x, y, h, mz)

        mc = monte_carlo_flatness(flatness_of, h, budget, flatness_sensitivity(x, y, h, reference, refs, mz),
                                  n_samples=n_samples, seed=seed)
        u_flat, uncertainty_method = mc.u_mm, "monte-carlo"
        extra = {"expanded_mm": mc.expanded_mm, "coverage_interval_mm": mc.coverage_interval_mm,
                 "bias_mm": mc.bias_mm, "budget_mm": mc.budget_mm}
        if tolerance_mm is not None:
            lo, hi = mc.coverage_interval_mm
            near = bool(lo <= tolerance_mm <= hi)
    elif u_mm is not None:
        u_flat = flatness_uncertainty_mm(
            x, y, h, u_mm, reference, refs, uncertainty_method, n_samples=n_samples, seed=seed
        )
        if tolerance_mm is not None:
            near = bool(abs(flatness - tolerance_mm) < COVERAGE_FACTOR * u_flat)
    return FlatnessReport(
        reference=reference,
        flatness_mm=flatness,
        plane=plane,
        deviations_mm=d,
        upper_contact_points=upper,
        lower_contact_points=lower,
        ref_points=refs,  # type: ignore[arg-type]
        tolerance_mm=tolerance_mm,
        point_tolerance_mm=point_tolerance_mm,
        flatness_passed=flat_ok,
        points_passed=pts_ok,
        passed=all(checks) if checks else None,
        u_flatness_mm=u_flat,
        uncertainty_method=None if u_mm is None and budget is None else uncertainty_method,
        near_limit=near,
        **extra,
    )


# ---------------------------------------------------------------- drift


def estimate_drift(
    first_height_mm: float, revisits: Sequence[tuple[float, float]], first_index: float = 0.0
) -> DriftEstimate:
    """Laser drift from re-readings of the first point: ``revisits`` are (sequence_index, height_mm)
    pairs (the index may equally be a time). The drift is modelled linear in the index, fitted by
    least squares through the first reading and all revisits (exact for a single revisit)."""
    if len(revisits) < 1:
        raise ValueError("drift needs at least one revisit of the first point")
    s = np.array([float(first_index)] + [float(r[0]) for r in revisits])
    z = np.array([float(first_height_mm)] + [float(r[1]) for r in revisits])
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(z))):
        raise ValueError("drift revisits must be finite numbers")
    if np.any(s[1:] <= s[0]) or np.unique(s).size != s.size:
        raise ValueError("revisit sequence indices must be distinct and after the first reading")
    rate = float(np.polyfit(s - s[0], z, 1)[0])
    return DriftEstimate(tuple(s.tolist()), tuple(z.tolist()), rate, rate * float(s.max() - s[0]))


def correct_drift(
    height_mm: ArrayLike, drift: DriftEstimate, sequence_index: ArrayLike | None = None, model: str = "linear"
) -> NDArray[np.float64]:
    """Heights with the interpolated drift subtracted; sequence_index defaults to 0, 1, 2, ..."""
    h = np.asarray(height_mm, float)
    s = np.arange(h.size, dtype=float) if sequence_index is None else np.asarray(sequence_index, float)
    if s.shape != h.shape:
        raise ValueError("sequence_index and height_mm differ in length")
    return h - drift.drift_at_mm(s, model)
