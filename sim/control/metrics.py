"""Step-response metrics as in the thesis's tables (Table 4.6, Table 6.2) and ITAE (eq 4.1-4.2).

All times are measured from the instant of the step (the first sample of the trace unless
``t_step_s`` is given). Angles in rad; the steady-state error is reported in mm/m
(1 mrad = 1 mm per m of distance), as the thesis does.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import simpson

BAND_50URAD_RAD = 50e-6  # +-2 mm at 40 m
SSE_WINDOW_S = 0.5


def itae_simpson(t_s: np.ndarray, error_rad: np.ndarray) -> float:
    """Eq 4.1, ITAE = int t |e(t)| dt, by Simpson's 1/3 rule (eq 4.2, scipy.integrate.simpson;
    for an even number of intervals it is exactly the composite rule of §4.2.1)."""
    t = np.asarray(t_s, dtype=float)
    return float(simpson(t * np.abs(np.asarray(error_rad, dtype=float)), x=t))


def _settling_time(t: np.ndarray, outside: np.ndarray) -> float:
    """Time after which the response stays inside the band; nan if it is outside at the end."""
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last >= len(t) - 1:
        return math.nan
    return float(t[last + 1])


def step_metrics(t_s, theta_rad, theta_ref_final_rad: float, theta0_rad: float, voltage_v=None,
                 t_step_s: float | None = None, band_frac: float = 0.02,
                 band_abs_rad: float = BAND_50URAD_RAD, sse_window_s: float = SSE_WINDOW_S) -> dict:
    """Overshoot %, rise time 10-90 %, settling into the 2 % band and into +-50 urad, steady-state
    error (mean |e| over the last 0.5 s, mm/m), ITAE (eq 4.1 by Simpson, eq 4.2, rad s^2) and
    peak |voltage|. ``theta_rad`` must be unwrapped (continuous through 2 pi)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(theta_rad, dtype=float)
    t0 = float(t[0]) if t_step_s is None else t_step_s
    keep = t >= t0 - 1e-12
    t, y = t[keep] - t0, y[keep]
    step = theta_ref_final_rad - theta0_rad
    if step == 0.0:
        raise ValueError("the step size must be non-zero")
    yn = (y - theta0_rad) / step
    err = theta_ref_final_rad - y
    overshoot = max(0.0, float(yn.max()) - 1.0) * 100.0
    i10 = np.flatnonzero(yn >= 0.1)
    i90 = np.flatnonzero(yn >= 0.9)
    rise = float(t[i90[0]] - t[i10[0]]) if len(i10) and len(i90) else math.nan
    settle = _settling_time(t, np.abs(yn - 1.0) > band_frac)
    settle_abs = _settling_time(t, np.abs(err) > band_abs_rad)
    tail = t >= t[-1] - sse_window_s
    sse = float(np.mean(np.abs(err[tail]))) * 1000.0
    peak_v = float(np.max(np.abs(voltage_v))) if voltage_v is not None else math.nan
    return {
        "overshoot_pct": overshoot,
        "rise_s": rise,
        "settling_s": settle,
        "settling_50urad_s": settle_abs,
        "sse_mm_per_m": sse,
        "itae": itae_simpson(t, err),
        "peak_voltage_v": peak_v,
    }
