"""Where the gap lies: residual statistics by time window, operating regime and frequency band,
plus residual whiteness and cross-correlation with the input (as MATLAB's ``resid`` reports:
the share of lags whose normalised correlation falls outside the 99 % band +-2.58/sqrt(N)).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from api_schema.diagnosis import RegimeGap, SignalGap

Z99 = 2.58
MAX_LAG = 25
BAND_EDGES_HZ = (0.0, 1.0, 5.0, 20.0, 50.0, np.inf)


def regime_masks(speed: np.ndarray, u: np.ndarray, accel: np.ndarray, dt_s: float,
                 reversal_s: float = 0.03) -> dict[str, np.ndarray]:
    """Operating regimes over all samples: exclusive speed bands (relative to the 99th percentile
    of |speed|) plus overlapping flags for reversals, high input and high acceleration."""
    a = np.abs(speed)
    ref = max(float(np.percentile(a, 99)), 1e-15)
    masks = {
        "standstill": a < 0.01 * ref,
        "low_speed": (a >= 0.01 * ref) & (a < 0.1 * ref),
        "mid_speed": (a >= 0.1 * ref) & (a < 0.5 * ref),
        "high_speed": a >= 0.5 * ref,
    }
    moving = a >= 0.01 * ref
    sgn = np.sign(speed) * moving
    nz = np.flatnonzero(sgn)
    rev = np.zeros(len(speed), dtype=bool)
    if nz.size > 1:
        flips = nz[1:][sgn[nz[1:]] != sgn[nz[:-1]]]
        w = max(1, int(round(reversal_s / dt_s)))
        for k in flips:
            rev[max(0, k - w):k + w] = True
    masks["reversal"] = rev
    ua = np.abs(u)
    masks["high_input"] = ua >= 0.8 * max(float(np.max(ua)), 1e-15)
    aa = np.abs(accel)
    masks["high_acceleration"] = aa >= np.percentile(aa, 90)
    return masks


def position_masks(pos: np.ndarray) -> dict[str, np.ndarray]:
    """Four position bands (quartiles of the position): a gap that depends on position (a load
    that varies with the angle, cogging) shows as bands of unequal error."""
    edges = np.percentile(pos, [25, 50, 75])
    band = np.digitize(pos, edges)
    return {f"position_q{k + 1}": band == k for k in range(4)}


def _corr_outside(x: np.ndarray, y: np.ndarray | None, max_lag: int) -> float:
    x = x - x.mean()
    n = len(x)
    if n < 4 * max_lag or not np.any(x):
        return 0.0
    if y is None:
        lags = range(1, max_lag + 1)
        den = np.sum(x * x)
        r = np.array([np.sum(x[k:] * x[:-k]) / den for k in lags])
    else:
        y = y - y.mean()
        den = np.sqrt(np.sum(x * x) * np.sum(y * y))
        if den == 0:
            return 0.0
        r = np.array([np.sum(x[max(k, 0):n + min(k, 0)] * y[max(-k, 0):n - max(k, 0)]) / den
                      for k in range(-max_lag, max_lag + 1)])
    return float(np.mean(np.abs(r) > Z99 / np.sqrt(n)))


def band_power(res: np.ndarray, dt_s: float) -> dict[str, float]:
    fs = 1.0 / dt_s
    f, p = welch(res - res.mean(), fs=fs, nperseg=min(256, len(res)))
    total = max(float(np.sum(p)), 1e-300)
    out = {}
    for lo, hi in zip(BAND_EDGES_HZ[:-1], BAND_EDGES_HZ[1:], strict=True):
        if lo >= fs / 2:
            break
        sel = (f >= lo) & (f < hi)
        hi_txt = f"{hi:g}" if np.isfinite(hi) else f"{fs / 2:g}"
        out[f"{lo:g}-{hi_txt}_hz"] = float(np.sum(p[sel]) / total)
    return out


def signal_gap(res: np.ndarray, idx: np.ndarray, n_total: int, dt_s: float, masks: dict[str, np.ndarray],
               u: np.ndarray, white_res: np.ndarray | None = None, white_u: np.ndarray | None = None,
               n_windows: int = 10, short_error: float | None = None,
               replay_error: float | None = None) -> SignalGap:
    """``res``: residual at sample indices ``idx`` (normalised so its RMS is the error metric).
    ``white_res``/``white_u``: the one-step residual and input used for the whiteness tests."""
    overall = float(np.sqrt(np.mean(res**2))) if res.size else 0.0
    edges = np.linspace(0, n_total, n_windows + 1)
    win = np.digitize(idx, edges[1:-1])
    windows = [float(np.sqrt(np.mean(res[win == w] ** 2))) if np.any(win == w) else 0.0
               for w in range(n_windows)]
    regimes = {}
    for name, m in masks.items():
        sel = m[idx]
        if np.count_nonzero(sel) >= 5:
            e = float(np.sqrt(np.mean(res[sel] ** 2)))
            regimes[name] = RegimeGap(n_samples=int(np.count_nonzero(sel)), error=e,
                                      ratio_to_overall=e / overall if overall > 0 else 0.0)
    wr = res if white_res is None else white_res
    wu = u[idx] if white_u is None else white_u
    w_out = _corr_outside(wr, None, MAX_LAG)
    x_out = _corr_outside(wr, wu, MAX_LAG)
    return SignalGap(error_short_horizon=short_error, error_replay=replay_error, windows=windows,
                     window_s=n_total * dt_s / n_windows, regimes=regimes, band_power_fraction=band_power(res, dt_s),
                     whiteness_fraction_outside=w_out, input_xcorr_fraction_outside=x_out,
                     white=w_out <= 0.05, independent_of_input=x_out <= 0.05)


def regime_errors(res: np.ndarray, idx: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, float]:
    out = {}
    for name, m in masks.items():
        sel = m[idx]
        if np.count_nonzero(sel) >= 5:
            out[name] = float(np.sqrt(np.mean(res[sel] ** 2)))
    return out


def worst_regimes(signals: dict[str, SignalGap], threshold: float = 1.3) -> list[str]:
    worst: dict[str, float] = {}
    for sg in signals.values():
        for name, rg in sg.regimes.items():
            worst[name] = max(worst.get(name, 0.0), rg.ratio_to_overall)
    return [k for k, v in sorted(worst.items(), key=lambda kv: -kv[1]) if v >= threshold]
