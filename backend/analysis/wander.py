"""What the job's own measuring windows say about the beam wander, and how short the next window
may be (issue 13 item 2, within issue 11's rules). Pure functions and a small accumulator.

Issue 11's rule: a window must be long enough to *see* the wander (correlation time tau ~ 0.3 s),
hence the 3 s minimum (backend/analysis/averaging.py). A short window cannot see it in its own
data, but the job has seen the floor before: every long window is evidence about the wander's
variance. The wander variance grows as L^3 (sigma^2 ~ 2.42 C_n^2 L^3 W0^(-1/3), sim/floor.py,
Andrews & Phillips), so the evidence is pooled as C = sigma_c^2 / L^3 over the windows.

Per long window (n readings at the detector's rate, T seconds) the readings are cut into blocks of
``BLOCK_S`` (= the assumed tau); with W the pooled within-block variance and B the variance of the
block means (m blocks), E[B] = W / n_b for white readings and E[B] >= W / n_b + sigma_c^2 (f(b) - f(T))
with a correlated part (f the OU mean-variance factor, ``averaging.ou_mean_variance_factor``). The
windows are pooled in a weighted chi-square statistic (``WanderEvidence.c_upper``) and C's
one-sided 97.5 % upper bound taken from it, so a job that has seen little gets a loose bound and
long windows, and a clean floor seen for some seconds a tight one.

The next point at distance L then gets the shortest window T (of ``CANDIDATE_WINDOWS_S``) with

    u(T)^2 = sigma_w^2 / (rate T) + C_up L^3 f(T, tau) <= (MARGIN target_u)^2,

never longer than the quality gate's ``window_s`` (a floor that needs more keeps issue 11's rule:
averaging until the target or ``max_window_s``), and the window's u counts C_up L^3 as the
correlated variance (``AveragingRule.correlated_var_mm2``), so the point's uncertainty stays
honest. A short window whose spread exceeds the white noise (chi-square, 99 %) shows the floor has
changed: the next window is long again and adds evidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from backend.analysis.averaging import chi2_ppf, ou_mean_variance_factor

BLOCK_S = 0.3
MIN_BLOCKS = 4  # a window adds evidence only with at least this many blocks
CANDIDATE_WINDOWS_S = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
MARGIN = 0.9  # the window's predicted u must stay this far below the target
UPPER_LEVEL = 0.975
CHANGE_LEVEL = 0.99
EXPECTATION_LEVELS = 40


def block_statistics(v_mm, rate_hz: float, block_s: float = BLOCK_S) -> tuple[float, float, int, int] | None:
    """(B, W, m, n_b): variance of the block means, pooled within-block variance, blocks, readings
    per block. None if fewer than ``MIN_BLOCKS`` blocks."""
    v = np.asarray(v_mm, float)
    n_b = max(int(round(block_s * rate_hz)), 2)
    m = v.size // n_b
    if m < MIN_BLOCKS:
        return None
    blocks = v[: m * n_b].reshape(m, n_b)
    return float(np.var(blocks.mean(axis=1), ddof=1)), float(np.mean(np.var(blocks, axis=1, ddof=1))), m, n_b


def correlation_time_s(v_mm, rate_hz: float, white_mm: float) -> float | None:
    """tau from the autocorrelation of a long window, rho_2k / rho_k = exp(-k dt / tau) at k dt = 0.1 s
    (lags where the white noise does not enter); None when the correlated part is too small to tell."""
    v = np.asarray(v_mm, float) - float(np.mean(v_mm))
    s2 = float(np.var(v))
    k = max(int(round(0.1 * rate_hz)), 1)
    if v.size < 20 * k or s2 <= 2.0 * white_mm ** 2:
        return None
    r1, r2 = (float(np.dot(v[:-j], v[j:]) / (v.size * s2)) for j in (k, 2 * k))
    if r1 <= 0.05 or r2 <= 0.0 or r2 >= r1:
        return None
    return float(min(max(-(k / rate_hz) / math.log(r2 / r1), 0.05), 3.0))


@dataclass
class WanderEvidence:
    """Pooled evidence of the job's long windows (module docstring)."""

    white_noise_mm: float
    rate_hz: float
    assumed_tau_s: float = 0.3
    windows: list = field(default_factory=list)  # (m - 1, B n_b / W, L^3 n_b / W, T) per long window
    changed: bool = False
    taus_s: list = field(default_factory=list)
    _expected: tuple | None = field(default=None, repr=False, compare=False)

    def add_window(self, v_mm, distance_m: float) -> None:
        """A measuring window's readings at ``distance_m``: long ones add evidence, short ones are
        checked against the white noise."""
        v = np.asarray(v_mm, float)
        if v.size < 3:
            return
        stats = block_statistics(v, self.rate_hz)
        if stats is None:
            s2 = float(np.var(v, ddof=1))
            if s2 > self.white_noise_mm ** 2 * chi2_ppf(CHANGE_LEVEL, v.size - 1) / (v.size - 1):
                self.changed = True
            return
        b, w, m, n_b = stats
        w = max(w, 1e-12)
        self.windows.append((m - 1, b * n_b / w, max(distance_m, 0.1) ** 3 * n_b / w, v.size / self.rate_hz))
        self.changed = False
        tau = correlation_time_s(v, self.rate_hz, self.white_noise_mm)
        if tau is not None:
            self.taus_s.append(tau)

    @property
    def tau_s(self) -> float:
        """The correlation time used: the assumed one, or the median of the long windows' estimates
        (``correlation_time_s``) if that is longer."""
        return max(self.assumed_tau_s, float(np.median(self.taus_s))) if self.taus_s else self.assumed_tau_s

    def _statistic(self):
        """(weights wt, sensitivities g, dof, observed S) of the pooled statistic (``c_at``)."""
        arr = np.array(self.windows, float)
        dof, r = arr[:, 0], arr[:, 1]
        tau = self.tau_s
        vis = np.array([max(ou_mean_variance_factor(BLOCK_S, tau) - ou_mean_variance_factor(t, tau), 1e-3)
                        for t in arr[:, 3]])
        g = arr[:, 2] * vis
        wt = dof * g
        return wt, g, dof, float(np.sum(wt * r))

    def c_at(self, level: float) -> float | None:
        """The C whose ``level`` quantile of S equals the observed S (0 if even C = 0 puts it above);
        None without evidence (or after a change). Each window's ratio r = B n_b / W is
        (1 + C g) chi2_(m-1) / (m - 1) with g = L^3 (f(b) - f(T)) n_b / W; the statistic
        S = sum (m - 1) g r (far, long windows weigh most) is taken as a scaled chi-square
        (Satterthwaite). ``level`` = 1 - UPPER_LEVEL gives the one-sided upper bound (``c_upper``),
        0.5 the median-unbiased estimate."""
        if not self.windows or self.changed:
            return None
        wt, g, dof, s_obs = self._statistic()

        def quantile(c: float) -> float:
            mean = 1.0 + c * g
            e, var = float(np.sum(wt * mean)), float(np.sum(wt ** 2 * 2.0 * mean ** 2 / dof))
            return var / (2.0 * e) * chi2_ppf(level, 2.0 * e * e / var)

        if quantile(0.0) >= s_obs:
            return 0.0
        lo, hi = 0.0, max(s_obs / float(np.sum(wt * g)), 1e-12)
        while quantile(hi) < s_obs:
            lo, hi = hi, 2.0 * hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if quantile(mid) < s_obs else (lo, mid)
        return hi

    def c_upper(self) -> float | None:
        """One-sided ``UPPER_LEVEL`` bound of C = sigma_c^2 / L^3 (mm^2 / m^3), for choosing the
        window (``c_at``)."""
        return self.c_at(1.0 - UPPER_LEVEL)

    def c_levels(self) -> list[float] | None:
        """C's confidence distribution as ``EXPECTATION_LEVELS`` equally likely values (its
        q-quantiles ``c_at(1 - q)`` at the midpoints q = (k + 0.5) / levels), also after a change
        (the floor's evidence so far stays what it was); None without evidence. Cached per state of
        the evidence. The job result stores them (``document``) so that the flatness Monte Carlo can
        draw the job's wander variance from them (backend/analysis/uncertainty.py)."""
        if not self.windows:
            return None
        key = (len(self.windows), self.tau_s)
        if self._expected is None or self._expected[0] != key:
            changed, self.changed = self.changed, False
            try:
                levels = (np.arange(EXPECTATION_LEVELS) + 0.5) / EXPECTATION_LEVELS
                self._expected = (key, [float(self.c_at(float(q))) for q in levels])
            finally:
                self.changed = changed
        return self._expected[1]

    def c_expected(self) -> float | None:
        """C's expected value given the evidence, for the reported u (a standard uncertainty is a
        best estimate, GUM 4.2, not a bound): the mean of C's confidence distribution
        (``c_levels``, the midpoint rule). Unlike the median (``c_at(0.5)``) it carries the
        estimate's own uncertainty, so the window's u^2 = sigma_w^2 / n + E[C] L^3 f is the variance
        of its error averaged over what the evidence allows. None without evidence or after a change."""
        if not self.windows or self.changed:
            return None
        return float(np.mean(self.c_levels()))

    def document(self) -> dict | None:
        """What the job result keeps of the evidence (``wander_evidence``): C's confidence
        distribution at the end of the windows seen so far, the correlation time, the window count."""
        levels = self.c_levels()
        if levels is None:
            return None
        return {"c_levels_mm2_per_m3": levels, "tau_s": self.tau_s, "windows": len(self.windows)}

    def correlated_estimate_mm2(self, distance_m: float) -> float | None:
        """The expected wander variance at ``distance_m`` (mm^2, ``c_expected``)."""
        c = self.c_expected()
        return None if c is None else c * distance_m ** 3

    def correlated_var_mm2(self, distance_m: float) -> float | None:
        c = self.c_upper()
        return None if c is None else c * distance_m ** 3

    def window_s(self, distance_m: float, target_u_mm: float, longest_s: float) -> float:
        """The shortest window the evidence allows at ``distance_m`` (module docstring), at most
        ``longest_s`` (the gate's window_s); ``longest_s`` without evidence."""
        var_c = self.correlated_var_mm2(distance_m)
        if var_c is None:
            return longest_s
        goal = (MARGIN * target_u_mm) ** 2
        for t in CANDIDATE_WINDOWS_S:
            if t >= longest_s:
                break
            u2 = self.white_noise_mm ** 2 / (self.rate_hz * t) + var_c * ou_mean_variance_factor(t, self.tau_s)
            if u2 <= goal:
                return t
        return longest_s
