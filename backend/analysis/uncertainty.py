"""Uncertainty budget of measured heights and of the flatness figure (GUM, JCGM 100:2008, and its
Supplement 1, JCGM 101:2008: propagation of distributions by Monte Carlo).

Per point i the height h_i = -mean(v) has these independent contributions (standard uncertainties):

* ``repeatability``: s / sqrt(n_eff - 1) of the averaged readings, n_eff from their autocorrelation
  (backend/analysis/averaging.py), widened by sqrt(nu / (nu - 2)), nu = n_eff - 1 (GUM-S1 6.4.9:
  a mean of few effective readings is t-distributed); beam wander and vibration end up here.
* ``drift``: the laser-plane drift between the point's measuring time and the first point's, from
  the revisits: if corrected, the uncertainty of the fitted line at t_i, se(slope) (t_i - t_0),
  which is one error for the whole job (``PointBudget.correlated``: the Monte Carlo draws it once
  per draw, so a drift-rate error that the reference plane absorbs does not count), plus the
  scatter of the revisits about the line (independent per point); if not corrected, the fitted
  drift itself as a rectangular bound, |D(t_i)| / sqrt(3).
* ``placement``: the operator puts the detector within a disc of radius R around the planned point
  (uniform: R/2 per axis), so the height there differs by grad h . dx: u = |grad h| R / 2, with
  |grad h|^2 = the local slope seen by the neighbouring points, 2 mean_j ((h_j - h_i) / r_ij)^2
  over the points j around i (``neighbour_slopes``: the mean square of a directional derivative
  over directions is |grad h|^2 / 2), plus the floor class's rms slope between the grid points
  (``local_slope_rms_mm_per_m``): waviness shorter than the grid spacing is invisible to the
  grid's heights (docs/measurement.md shows the neighbour slope is uncorrelated with the true one
  on a 3 x 3 grid), so that part is an input, the floor class or a pilot survey on a dense grid.
* ``psd_linearity``: the data sheet's non-linearity, bound NL (|v| / half height)^3 at the reading
  v, rectangular: / sqrt(3); the Monte Carlo draws it uniform.
* ``detector_tilt``: the mast of length M tilted by beta (N(0, sigma) per axis, the levelling vial's
  tolerance) lowers the PSD by M (1 - cos beta) ~ M beta^2 / 2: an exponential-like error of mean
  and standard deviation M sigma^2; the mean is common to all points (no effect on flatness), the
  spread counts. The Monte Carlo draws it as that one-sided exponential, not a normal of the same
  variance (GUM-S1 5.3: its tail is longer; on the factory preset it is the second term).
* ``psd_scale``: one relative scale error for the whole job, N(0, u_s): fully correlated, it
  scales the deviations, h_i - mean(h) -> (1 + e)(h_i - mean(h)).

The horizontal centring residual |mean h| is not a height error and is not counted.

Flatness: the heights are resampled from these distributions (the scale error once per draw)
and the very evaluation (minimum zone LP, least squares, three point) is repeated. The draws
w_k scatter about the measured w = F(h) with the same bias a max - min has under noise (upward),
so the coverage interval for the true flatness is the reflected ("basic") interval
[2 w - q_97.5, 2 w - q_2.5] (clipped at 0); the bias estimate is mean(w_k) - w, the standard
uncertainty std(w_k), and the expanded uncertainty U (k = 2 nominal) is the half-width that covers
the interval symmetrically about w: U = max(w - lo, hi - w). The budget of the flatness lists each
term's contribution as |g| . u_term with g the sensitivities (LP duals / max-min rows).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

TERMS = ("repeatability", "drift", "placement", "psd_linearity", "detector_tilt", "psd_scale")
COVERAGE_PROBABILITY = 0.95


@dataclass(frozen=True)
class InstrumentSpec:
    """What the budget may assume: the data sheet and the procedure, not the simulator's truth."""

    psd_scale_u: float = 0.003  # relative standard uncertainty of the PSD's scale
    psd_nonlinearity_at_edge_mm: float = 0.01  # bound at |v| = half the PSD height
    psd_half_height_mm: float = 10.0
    mast_mm: float = 1000.0
    tilt_sigma_rad: float = 0.002  # levelling tolerance per axis
    placement_radius_mm: float = 20.0  # the operator's placement tolerance (disc)
    # rms slope of the floor between the grid points, which no grid can see (waviness shorter than
    # the spacing, bumps): the floor class's figure (DIN 18202-like limits are 1-4 mm per m for
    # ordinary floors) or a pilot survey on a dense grid; the slope the neighbouring points show is
    # added from the job's own heights (``neighbour_slopes``)
    local_slope_rms_mm_per_m: float = 1.5
    # how that slope varies from floor to floor of the class: per-floor rms slopes relative to their
    # rms (a pilot survey's list); empty = the same for every floor. The Monte Carlo draws one
    # factor per draw for all points (a steep floor is steep everywhere): a scale mixture whose
    # heavier tails the coverage interval then carries
    local_slope_factors: tuple[float, ...] = ()


@dataclass(frozen=True)
class PointBudget:
    """Standard uncertainties (mm) by term, one array entry per point; psd_scale is relative."""

    terms: dict[str, NDArray[np.float64]]
    psd_scale_u: float = 0.0
    # errors common to the job: term -> per-point standard uncertainty of one shared N(0, 1) draw
    # (the drift line's rate error); the Monte Carlo draws each once per draw
    correlated: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    # the placement term's parts: (what the neighbours show, the floor class's sub-grid part at rms,
    # relative per-floor factors): the Monte Carlo redraws the sub-grid part's factor per draw
    placement_mix: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None
    # the distribution each independent term is drawn from in the Monte Carlo (GUM-S1 5.3:
    # propagate the distributions, not only the variances); a term not named is normal.
    # "rectangular": a bound / sqrt(3) (uniform, GUM 4.3.7); "exponential_low": a one-sided error
    # of mean and standard deviation u that lowers the height (the mast's cosine error)
    shapes: dict[str, str] = field(default_factory=dict)
    # the repeatability's wander part: (per point the variance per unit of the job's wander variance
    # C, g = L^3 f(T) (0 where the window saw its own wander), C's confidence distribution as equally
    # likely values): the Monte Carlo draws one C per draw for all points (one floor, one C), so the
    # repeatability term, sqrt(white + mean(C) g), is the average of a scale mixture (GUM-S1 6.4.9's
    # reasoning for a variance known from few data), not one normal
    wander_mix: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    @property
    def u_mm(self) -> NDArray[np.float64]:
        """Per-point combined standard uncertainty of the independent terms."""
        return np.sqrt(sum(v**2 for v in self.terms.values()))

    def term_u_mm(self, term: str) -> NDArray[np.float64]:
        """A term's per-point standard uncertainty, independent and correlated parts together."""
        v = self.terms.get(term, 0.0)
        c = self.correlated.get(term, 0.0)
        return np.sqrt(np.asarray(v, float) ** 2 + np.asarray(c, float) ** 2)

    def rows(self, heights_mm: ArrayLike) -> list[dict[str, float]]:
        h = np.asarray(heights_mm, float)
        dev = np.abs(h - h.mean()) * self.psd_scale_u
        names = list(self.terms) + [k for k in self.correlated if k not in self.terms]
        full = {k: self.term_u_mm(k) * np.ones(h.size) for k in names}
        return [{**{k: float(v[i]) for k, v in full.items()}, "psd_scale": float(dev[i])} for i in range(h.size)]


def neighbour_slopes(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike,
                     ring: float = 1.5) -> NDArray[np.float64]:
    """|grad h| (mm/mm) at each point from its neighbours' heights. The neighbours of i are the
    points within ``ring`` times the distance to i's nearest other point (on a grid: the side and
    diagonal neighbours). A plane through i fitted to the height differences h_j - h_i gives the
    gradient g (a tilted floor exactly); what that plane leaves, e_j, is curvature or waviness the
    neighbours resolve and counts as slope too: |grad h|^2 = |g|^2 + 2 mean_j (e_j / r_ij)^2 (the
    mean square of a directional derivative over directions is half the squared gradient). With
    neighbours on one line only the directional form 2 mean_j ((h_j - h_i) / r_ij)^2 is used.
    Raises ValueError with fewer than 3 points or two points on top of each other."""
    x, y, h = (np.asarray(a, float) for a in (x_mm, y_mm, height_mm))
    if x.size < 3:
        raise ValueError(f"neighbour slopes need at least 3 points, got {x.size}")
    r = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
    np.fill_diagonal(r, np.inf)
    nearest = r.min(axis=1)
    if np.any(nearest <= 0.0):
        raise ValueError("neighbour slopes: two points lie on top of each other")
    out = np.empty(x.size)
    for i in range(x.size):
        j = np.flatnonzero(r[i] <= ring * nearest[i])
        d = np.column_stack([x[j] - x[i], y[j] - y[i]])
        dh = h[j] - h[i]
        if j.size >= 2 and np.linalg.matrix_rank(d) == 2:
            g, *_ = np.linalg.lstsq(d, dh, rcond=None)
            e = dh - d @ g
            out[i] = math.sqrt(float(g @ g) + 2.0 * float(np.mean((e / r[i, j]) ** 2)))
        else:
            out[i] = math.sqrt(2.0 * float(np.mean((dh / r[i, j]) ** 2)))
    return out


def drift_uncertainty_mm(t_points_s: ArrayLike, drift_t_s: Sequence[float], drift_h_mm: Sequence[float],
                         drift_u_mm: Sequence[float], corrected: bool) -> tuple[NDArray, NDArray]:
    """(drift at the points relative to the first reading, its standard uncertainty), from the
    first point's readings at ``drift_t_s`` (first reading, then revisits)."""
    drift, u_indep, u_rate = drift_terms_mm(t_points_s, drift_t_s, drift_h_mm, drift_u_mm, corrected)
    return drift, np.sqrt(u_indep**2 + u_rate**2)


def drift_terms_mm(t_points_s: ArrayLike, drift_t_s: Sequence[float], drift_h_mm: Sequence[float],
                   drift_u_mm: Sequence[float], corrected: bool) -> tuple[NDArray, NDArray, NDArray]:
    """(drift at the points, its independent standard uncertainty, the part shared by all points:
    se(rate) (t_i - t_0), one error of the fitted rate) - see ``drift_uncertainty_mm``."""
    t = np.asarray(t_points_s, float)
    ts, hs, us = (np.asarray(a, float) for a in (drift_t_s, drift_h_mm, drift_u_mm))
    if ts.size < 2:
        return np.zeros(t.size), np.zeros(t.size), np.zeros(t.size)
    dt = ts - ts[0]
    w = 1.0 / np.maximum(us, 1e-6) ** 2
    A = np.column_stack([np.ones_like(dt), dt])
    cov = np.linalg.inv(A.T @ (w[:, None] * A))
    coef = cov @ (A.T @ (w * hs))
    resid = hs - A @ coef
    dof = ts.size - 2
    scatter = math.sqrt(max(float(np.sum(resid**2)) / dof - float(np.mean(us**2)), 0.0)) if dof > 0 else 0.0
    if dof > 0:  # the revisits scatter more than their repeatability says: inflate the line's covariance
        cov = cov * max(1.0, float(np.sum(w * resid**2)) / dof)
    tp = t - ts[0]
    drift = coef[1] * tp
    # line at tp minus line at 0 (the first reading is the reference): coef[1] * tp, one rate error
    u_rate = math.sqrt(cov[1, 1]) * np.abs(tp)
    if corrected:
        return drift, np.full(t.size, scatter), u_rate
    return drift, np.abs(drift) / math.sqrt(3.0), u_rate


def t_inflation(dof: ArrayLike) -> NDArray[np.float64]:
    """sqrt(nu / (nu - 2)): standard deviation of the scaled t distribution a Type A mean with nu
    degrees of freedom is given in GUM-S1 (6.4.9); nu <= 3 is taken as 3."""
    nu = np.maximum(np.asarray(dof, float), 3.0)
    return np.sqrt(nu / (nu - 2.0))


def point_budget(x_mm: ArrayLike, y_mm: ArrayLike, height_mm: ArrayLike, u_repeat_mm: ArrayLike,
                 v_mm: ArrayLike | None = None, u_drift_mm: ArrayLike | None = None,
                 spec: InstrumentSpec | None = None, n_eff: ArrayLike | None = None,
                 u_drift_rate_mm: ArrayLike | None = None,
                 wander: tuple[ArrayLike, ArrayLike] | None = None) -> PointBudget:
    """The per-point terms (module docstring); with ``n_eff`` the repeatability is widened to the
    t distribution's standard deviation with n_eff - 1 degrees of freedom; ``u_drift_rate_mm`` is
    the drift's part common to the job (``drift_terms_mm``); ``wander`` = (g per point, C's
    confidence values) of the repeatability's wander part (``PointBudget.wander_mix``), whose mean
    ``u_repeat_mm`` already counts."""
    spec = spec or InstrumentSpec()
    widen = np.ones(np.size(height_mm))
    if n_eff is not None:
        widen = t_inflation(np.asarray(n_eff, float) - 1.0) * widen
        u_repeat_mm = np.asarray(u_repeat_mm, float) * widen
    h = np.asarray(height_mm, float)
    v = -h if v_mm is None else np.asarray(v_mm, float)
    slope = neighbour_slopes(x_mm, y_mm, h)
    half_r = spec.placement_radius_mm / 2.0
    sub = np.full(h.size, spec.local_slope_rms_mm_per_m / 1000.0)
    nl = spec.psd_nonlinearity_at_edge_mm * (np.abs(v) / spec.psd_half_height_mm) ** 3 / math.sqrt(3.0)
    terms = {
        "repeatability": np.asarray(u_repeat_mm, float) * np.ones(h.size),
        "drift": np.zeros(h.size) if u_drift_mm is None else np.asarray(u_drift_mm, float),
        "placement": np.sqrt(slope**2 + sub**2) * half_r,
        "psd_linearity": nl,
        "detector_tilt": np.full(h.size, spec.mast_mm * spec.tilt_sigma_rad**2),
    }
    shapes = {"psd_linearity": "rectangular", "detector_tilt": "exponential_low"}
    correlated = {} if u_drift_rate_mm is None else {"drift": np.asarray(u_drift_rate_mm, float) * np.ones(h.size)}
    factors = np.asarray(spec.local_slope_factors, float)
    mix = (slope * half_r, sub * half_r, factors) if factors.size and spec.local_slope_rms_mm_per_m > 0 else None
    wmix = None
    if wander is not None and np.any(np.asarray(wander[0], float) > 0):
        wmix = (np.asarray(wander[0], float) * widen**2, np.asarray(wander[1], float))
    return PointBudget(terms, spec.psd_scale_u, correlated, mix, shapes, wmix)


@dataclass(frozen=True)
class FlatnessMC:
    flatness_mm: float
    u_mm: float
    expanded_mm: float
    coverage_interval_mm: tuple[float, float]
    bias_mm: float
    n_samples: int
    budget_mm: dict[str, float] = field(default_factory=dict)


def _standardised(shape: str, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """n draws of zero mean and unit variance from ``shape`` (``PointBudget.shapes``)."""
    if shape == "rectangular":
        return rng.uniform(-math.sqrt(3.0), math.sqrt(3.0), n)
    if shape == "exponential_low":  # -M (1 - cos beta), beta ~ N(0, s) per axis: -M s^2 Exp(1); centred
        return 1.0 - rng.exponential(1.0, n)
    raise ValueError(f"unknown distribution {shape!r}")


def monte_carlo_flatness(evaluate: Callable[[NDArray], float], height_mm: ArrayLike, budget: PointBudget,
                         sensitivity: NDArray | None = None, n_samples: int = 1000, seed: int = 0) -> FlatnessMC:
    """GUM-S1 propagation through ``evaluate`` (heights -> flatness; the same evaluation that made
    the result). See the module docstring for the interval and U."""
    if n_samples < 20:
        raise ValueError("n_samples must be >= 20 for a 95 % coverage interval")
    h = np.asarray(height_mm, float)
    w0 = float(evaluate(h))
    normal = {k: np.asarray(v, float) * np.ones(h.size) for k, v in budget.terms.items()
              if budget.shapes.get(k, "normal") == "normal"}
    shaped = {k: np.asarray(v, float) * np.ones(h.size) for k, v in budget.terms.items() if k not in normal}
    u = np.sqrt(sum(v ** 2 for v in normal.values()))
    rng = np.random.default_rng(seed)
    centred = h - h.mean()
    draws = np.empty(n_samples)
    mix, wmix = budget.placement_mix, budget.wander_mix
    var = sum(v ** 2 for k, v in normal.items() if mix is None or k != "placement")  # what no mixture draws
    c_mean = float(np.mean(wmix[1])) if wmix is not None else 0.0  # the mean C the repeatability already counts
    for k in range(n_samples):
        if mix is not None or wmix is not None:
            var_k = var
            if mix is not None:  # this draw's floor: its sub-grid slope scaled by one factor of the class
                c = mix[2][rng.integers(mix[2].size)]
                var_k = var_k + mix[0] ** 2 + (c * mix[1]) ** 2
            if wmix is not None:  # this draw's wander variance, one for the job (``PointBudget.wander_mix``)
                dc = wmix[1][rng.integers(wmix[1].size)] - c_mean
                var_k = np.maximum(var_k + dc * wmix[0], 0.0)
            u = np.sqrt(var_k)
        hk = h + u * rng.standard_normal(h.size) + budget.psd_scale_u * rng.standard_normal() * centred
        for name, v in shaped.items():
            hk = hk + v * _standardised(budget.shapes[name], rng, h.size)
        for c in budget.correlated.values():
            hk = hk + c * rng.standard_normal()
        draws[k] = evaluate(hk)
    q_lo, q_hi = np.quantile(draws, [(1 - COVERAGE_PROBABILITY) / 2, (1 + COVERAGE_PROBABILITY) / 2])
    lo, hi = max(2 * w0 - q_hi, 0.0), 2 * w0 - q_lo
    contrib = {}
    if sensitivity is not None:
        g = np.asarray(sensitivity, float)
        contrib = {k: float(np.sqrt(np.sum((g * v) ** 2))) for k, v in budget.terms.items()}
        for k, c in budget.correlated.items():  # one shared draw: the sensitivities add before squaring
            contrib[k] = float(math.hypot(contrib.get(k, 0.0), float(np.dot(g, c))))
        contrib["psd_scale"] = abs(float(np.dot(g, centred))) * budget.psd_scale_u
    return FlatnessMC(w0, float(np.std(draws, ddof=1)), float(max(w0 - lo, hi - w0)), (float(lo), float(hi)),
                      float(draws.mean() - w0), n_samples, contrib)


def ranked(budget_mm: dict[str, float]) -> list[dict[str, float | str]]:
    """Budget rows, largest contribution first."""
    return [{"term": k, "u_mm": v} for k, v in sorted(budget_mm.items(), key=lambda kv: -kv[1])]
