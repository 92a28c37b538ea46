"""Statistics of a measuring window: the uncertainty of a mean of autocorrelated readings, when to
stop averaging, when the laser has warmed up, when a drift revisit is due. Pure functions.

Beam wander (sim/floor.py, docs/measurement.md) is correlated over ~0.3 s; at 100 Hz the readings
of a window are far from independent, and s / sqrt(n) would understate the uncertainty of their
mean several times. The effective sample count (Zhang, "Calculation of the uncertainty of the mean
of autocorrelated measurements", Metrologia 43 (2006) S276, eq. 6 and 11):

    n_eff = n / (1 + 2 sum_{k=1}^{K} (1 - k/n) rho_k),      u(mean)^2 = s^2 / (n_eff - 1),

rho_k the sample autocorrelation, summed up to the first lag K where it is no longer positive
(the initial positive sequence), or, if smaller, Sokal's automatic window (sum up to the first
lag M >= 5 tau(M)) or the AR(1) count n (1 - r1) / (1 + r1) (short windows and white noise on slow
wander, see ``effective_sample_count``), and s^2 / (n_eff - 1) corrects the downward bias of s^2 for
correlated data (E[s^2] = sigma^2 (1 - 1/n_eff)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike


def autocorrelation(x: ArrayLike, max_lag: int) -> np.ndarray:
    """Sample autocorrelation rho_0..rho_max_lag (biased estimator, via FFT)."""
    v = np.asarray(x, float)
    v = v - v.mean()
    n = v.size
    denom = float(np.dot(v, v))
    if n < 2 or denom == 0.0:
        return np.concatenate([[1.0], np.zeros(max(max_lag, 0))])
    m = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(v, m)
    acov = np.fft.irfft(f * np.conj(f), m)[: max_lag + 1]
    return acov / denom


def effective_sample_count(x: ArrayLike) -> float:
    """n_eff of a series (module docstring), in [1, n]."""
    v = np.asarray(x, float)
    n = v.size
    if n < 3:
        return float(n)
    rho = autocorrelation(v, n // 2)
    k = np.arange(1, rho.size)
    nonpos = np.flatnonzero(rho[1:] <= 0.0)
    stop = int(nonpos[0]) if nonpos.size else rho.size - 1
    tau = 1.0 + 2.0 * float(np.sum((1.0 - k[:stop] / n) * rho[1 : stop + 1]))
    # short windows of a slowly correlated series: the sample autocorrelation is biased low and the
    # sum stops too early; the AR(1) count with the bias-corrected lag-1 coefficient
    # (rho + (1 + 3 rho) / n, Kendall 1954) is the safer of the two there
    r1 = min(float(rho[1]) + (1.0 + 3.0 * float(rho[1])) / n, 0.999) if rho.size > 1 else 0.0
    n_ar = n * (1.0 - r1) / (1.0 + r1) if r1 > 0 else float(n)
    # white PSD noise on top of slow wander: small but long-lived rho_k that a first-negative cut
    # drops; Sokal's window (sum up to the first M >= 5 tau(M)) keeps them
    cum = 1.0 + 2.0 * np.cumsum((1.0 - k / n) * rho[1:])
    ok = np.flatnonzero(k >= 5.0 * cum)
    tau_sokal = float(cum[ok[0]]) if ok.size else float(cum[-1])
    return float(min(max(min(n / max(tau, 1e-12), n / max(tau_sokal, 1e-12), n_ar), 1.0), n))


@dataclass(frozen=True)
class MeanEstimate:
    mean_mm: float
    spread_mm: float  # s of the readings
    n: int
    n_eff: float
    u_mm: float  # standard uncertainty of the mean
    # set by ``reported_uncertainty``: the data sheet's white part sigma_w^2 / n, the OU factor f of
    # the window and whether its spread is consistent with white noise alone, so that the result
    # can redo u^2 = white_var_mm2 + E[C] L^3 ou_factor with the job's final wander evidence
    white_var_mm2: float | None = None
    ou_factor: float | None = None
    white_only: bool | None = None


def mean_with_uncertainty(x: ArrayLike) -> MeanEstimate:
    """Mean, s, n_eff and u(mean) = s / sqrt(n_eff - 1) (n_eff < 2: s, the single-reading value)."""
    v = np.asarray(x, float)
    if v.size < 2:
        raise ValueError(f"need at least 2 readings for an uncertainty, got {v.size}")
    s = float(np.std(v, ddof=1))
    n_eff = effective_sample_count(v)
    u = s / math.sqrt(n_eff - 1.0) if n_eff >= 2.0 else s
    return MeanEstimate(float(v.mean()), s, int(v.size), n_eff, u)


@dataclass(frozen=True)
class AveragingRule:
    """Average at least ``min_window_s``, then until u(mean) <= ``target_u_mm`` or ``max_window_s``."""

    target_u_mm: float = 0.004
    min_window_s: float = 0.5
    max_window_s: float = 12.0
    chunk_s: float = 0.5
    min_n_eff: float = 10.0  # the target may close the window only once n_eff is trustworthy
    white_noise_mm: float = 0.01  # the PSD's own (white) noise, data sheet
    assumed_correlation_s: float = 0.3  # correlation time assumed for what exceeds it (beam wander)
    # the wander variance the job's earlier long windows allow here (analysis/wander.py); None: no evidence
    correlated_var_mm2: float | None = None
    # the evidence's expected value of that variance (mm^2): the reported u (``reported_uncertainty``);
    # the bound above only decides when the window may close
    correlated_estimate_mm2: float | None = None

    def __post_init__(self) -> None:
        if not (self.target_u_mm > 0 and 0 < self.min_window_s <= self.max_window_s and self.chunk_s > 0):
            raise ValueError(f"invalid averaging rule: need target_u_mm > 0, 0 < min <= max window, chunk > 0; "
                             f"got {self}")


def ou_mean_variance_factor(window_s: float, tau_s: float) -> float:
    """Var(mean over T) / sigma^2 of an Ornstein-Uhlenbeck process (correlation time tau):
    2 (tau/T) (1 - (tau/T)(1 - exp(-T/tau)))."""
    r = tau_s / max(window_s, 1e-12)
    return float(min(2.0 * r * (1.0 - r * (1.0 - math.exp(-1.0 / r))), 1.0))


def chi2_ppf(q: float, df: float) -> float:
    """The chi-square quantile (scipy.stats imported here, not at start: ~0.5 s of every service start)."""
    from scipy.stats import chi2

    return float(chi2.ppf(q, df))


def _white_only(est: MeanEstimate, rule: AveragingRule) -> bool:
    """The window's spread is consistent with the data sheet's white noise alone (chi-square, 99 %)."""
    return est.spread_mm**2 <= rule.white_noise_mm**2 * chi2_ppf(0.99, est.n - 1) / (est.n - 1)


def window_uncertainty(v_mm: ArrayLike, window_s: float, rule: AveragingRule) -> MeanEstimate:
    """The mean's estimate with u = max(Zhang's s / sqrt(n_eff - 1), a correlated-part bound).

    A window of a few correlation times cannot show a slow wander in its autocorrelation (the
    wander barely moves while the PSD's white noise dominates s). The bound takes everything in
    s^2 beyond the data sheet's white noise as correlated with ``assumed_correlation_s``:
    sigma_c^2 = max(s^2 - sigma_w^2, 0) / (1 - f), f the OU mean-variance factor (s^2 of a short
    window misses the part f), u^2 = sigma_w^2 / n + sigma_c^2 f. With ``rule.correlated_var_mm2``
    (what the job's earlier long windows allow, analysis/wander.py) sigma_c^2 is that value while the
    window's spread is consistent with white noise, else the larger of the two."""
    est = mean_with_uncertainty(v_mm)
    f = ou_mean_variance_factor(window_s, rule.assumed_correlation_s)
    sigma_c2 = max(est.spread_mm**2 - rule.white_noise_mm**2, 0.0) / max(1.0 - f, 1e-3)
    if rule.correlated_var_mm2 is not None:
        # the job's evidence replaces the short window's own (noisy, x 1/(1 - f)) excess while the
        # window's spread is consistent with white noise (chi-square, 99 %); else the larger counts
        white_only = _white_only(est, rule)
        sigma_c2 = rule.correlated_var_mm2 if white_only else max(sigma_c2, rule.correlated_var_mm2)
    bound = math.sqrt(rule.white_noise_mm**2 / est.n + sigma_c2 * f)
    if bound <= est.u_mm:
        return est
    n_eff = max(min(est.spread_mm**2 / bound**2 + 1.0, est.n_eff), 1.0)
    return MeanEstimate(est.mean_mm, est.spread_mm, est.n, n_eff, bound)


def _result_parts(est: MeanEstimate, f: float, rule: AveragingRule) -> dict:
    """What the job's result redoes u from (``MeanEstimate.white_var_mm2`` and the rest)."""
    return {"white_var_mm2": rule.white_noise_mm**2 / est.n, "ou_factor": f, "white_only": _white_only(est, rule)}


def reported_uncertainty(v_mm: ArrayLike, window_s: float, rule: AveragingRule) -> MeanEstimate:
    """The window's standard uncertainty as reported (the budget's repeatability input).

    Without the job's evidence (``rule.correlated_estimate_mm2`` None) this is
    ``window_uncertainty``. With it, the window was chosen and closed with the evidence's 97.5 %
    upper bound, but a standard uncertainty is a best estimate (GUM 4.2, type A):
    u^2 = sigma_w^2 / n + sigma_c^2 f with sigma_c^2 the evidence's expected wander variance
    (``WanderEvidence.c_expected``: its own uncertainty integrated), or the window's own excess if
    its spread is beyond the white noise at 99 % and that is larger. n_eff = n, not Zhang's
    smaller count: the white part is the data sheet's and the wander's uncertainty is already in
    the expectation, so the budget's ``t_inflation`` is only that of n - 1 degrees of freedom
    (x1.13 at n = 10, 0.1 s windows; x1.05 at 30).

    Every estimate returned carries ``white_var_mm2`` (sigma_w^2 / n), ``ou_factor`` (f) and
    ``white_only`` (the chi-square test), with which the job's result redoes u from the job's
    final wander evidence (backend/jobs/results.py ``point_inputs``).
    """
    f = ou_mean_variance_factor(window_s, rule.assumed_correlation_s)
    if rule.correlated_estimate_mm2 is None:  # its spread and n are the readings' (one n_eff computed)
        closed = window_uncertainty(v_mm, window_s, rule)
        return replace(closed, **_result_parts(closed, f, rule))
    est = mean_with_uncertainty(v_mm)
    parts = _result_parts(est, f, rule)
    own = max(est.spread_mm**2 - rule.white_noise_mm**2, 0.0) / max(1.0 - f, 1e-3)
    if not parts["white_only"] and own > rule.correlated_estimate_mm2:  # the floor changed: the window's own data
        u2 = rule.white_noise_mm**2 / est.n + own * f
        n_eff = max(min(est.spread_mm**2 / u2 + 1.0, est.n_eff), 1.0)
        return MeanEstimate(est.mean_mm, est.spread_mm, est.n, n_eff, math.sqrt(u2), **parts)
    u2 = rule.white_noise_mm**2 / est.n + rule.correlated_estimate_mm2 * f
    return MeanEstimate(est.mean_mm, est.spread_mm, est.n, float(est.n), math.sqrt(u2), **parts)


def averaging_done(v_mm: ArrayLike, elapsed_s: float, rule: AveragingRule) -> bool:
    """True when the window may close: the target is reached (after the minimum) or time is up."""
    if elapsed_s >= rule.max_window_s:
        return True
    if elapsed_s < rule.min_window_s or np.asarray(v_mm).size < 3:
        return False
    est = window_uncertainty(v_mm, elapsed_s, rule)
    return est.u_mm <= rule.target_u_mm and est.n_eff >= rule.min_n_eff


@dataclass(frozen=True)
class WarmupRule:
    """The laser is ready when the height of a fixed point changes less than ``max_rate_mm_per_s``
    over the last ``windows`` checks (least-squares slope, and its 2-sigma bound below the limit)."""

    max_rate_mm_per_s: float = 4e-3 / 60.0  # 4 um/min: twice the factory floor's steady creep
    interval_s: float = 30.0
    windows: int = 3
    max_wait_s: float = 1800.0


def warmup_rate_mm_per_s(t_s: ArrayLike, height_mm: ArrayLike, u_mm: ArrayLike) -> tuple[float, float]:
    """Weighted least-squares slope of height over time and its standard uncertainty."""
    t, h, u = (np.asarray(a, float) for a in (t_s, height_mm, u_mm))
    w = 1.0 / np.maximum(u, 1e-9) ** 2
    tm = np.sum(w * t) / np.sum(w)
    sxx = float(np.sum(w * (t - tm) ** 2))
    if sxx <= 0:
        return math.nan, math.inf
    slope = float(np.sum(w * (t - tm) * h) / sxx)
    return slope, 1.0 / math.sqrt(sxx)


def warmed_up(t_s: ArrayLike, height_mm: ArrayLike, u_mm: ArrayLike, rule: WarmupRule) -> bool:
    t = np.asarray(t_s, float)
    if t.size < rule.windows:
        return False
    sl = slice(-rule.windows, None)
    slope, u_slope = warmup_rate_mm_per_s(t[sl], np.asarray(height_mm, float)[sl], np.asarray(u_mm, float)[sl])
    return bool(abs(slope) + u_slope <= rule.max_rate_mm_per_s)


def revisit_due(points_since: int, elapsed_since_s: float, every_points: int | None,
                every_s: float | None) -> bool:
    """A drift revisit is due after ``every_points`` points or ``every_s`` seconds since the last."""
    by_count = bool(every_points) and points_since >= every_points
    by_time = every_s is not None and points_since > 0 and elapsed_since_s >= every_s
    return by_count or by_time
