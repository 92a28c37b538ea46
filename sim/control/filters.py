"""Signal conditioning run sample by sample: the current filter (§4.2.7), the EMA velocity
estimate (eq 4.33) and the nonlinear error-shaping functions (§4.3.4, after [25]).

Filters are designed with scipy and then executed one sample at a time with their own state
(second-order sections in direct form II transposed, as ``scipy.signal.sosfilt`` does), which
is how the firmware runs them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from sim.params import CONTROL_RATE_HZ

# §4.2.7 gives the filter type only (Chebyshev type II), not its order or corner. Our design:
# 3rd order (the "three-pole" Chebyshev II of §4.2.2's prefilter), stop band from 60 Hz with
# 30 dB attenuation: passes the < 10 Hz content of a step (Fig 4.1, 4.16), removes white noise
# and the commutation ripple (14 per motor turn = 640 Hz per head rad/s, aliased at 500 Hz).
CURRENT_FILTER_ORDER = 3
CURRENT_FILTER_STOP_DB = 30.0
CURRENT_FILTER_STOP_HZ = 60.0


def cheby2_sos(order: int = CURRENT_FILTER_ORDER, stop_db: float = CURRENT_FILTER_STOP_DB,
               stop_hz: float = CURRENT_FILTER_STOP_HZ, fs_hz: float = CONTROL_RATE_HZ) -> np.ndarray:
    """Digital low-pass Chebyshev type II design (scipy.signal.cheby2), as second-order sections."""
    return signal.cheby2(order, stop_db, stop_hz, btype="low", fs=fs_hz, output="sos")


class SosFilter:
    """A designed IIR filter run one sample at a time; its state persists between calls."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.asarray(sos, dtype=float)
        self._rows = [tuple(float(v) for v in row) for row in self.sos]
        self._z = [[0.0, 0.0] for _ in self._rows]

    def reset(self, value: float = 0.0) -> None:
        """Set the state to the steady state for a constant input ``value`` (no start transient)."""
        zi = signal.sosfilt_zi(self.sos) * value
        self._z = [[float(a), float(b)] for a, b in zi]

    def __call__(self, x: float) -> float:
        for (b0, b1, b2, _a0, a1, a2), z in zip(self._rows, self._z, strict=True):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


def current_filter() -> SosFilter:
    return SosFilter(cheby2_sos())


class EmaVelocity:
    """Eq 4.33: w_k = alpha w_{k-1} + (1 - alpha) (theta_k - theta_{k-1}) / T_s.

    Alpha weights the *previous estimate*: larger alpha is slower (docs/thesis-errata.md #17).
    The thesis's final value is alpha = 0.5; Fig 4.26b uses 0.1 for the speed controller.
    """

    def __init__(self, alpha: float = 0.5, dt_s: float = 1.0 / CONTROL_RATE_HZ):
        if not 0.0 <= alpha < 1.0:
            raise ValueError("alpha must be in [0, 1)")
        self.alpha = alpha
        self.dt_s = dt_s
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self._prev = theta_rad
        self.omega_rad_s = 0.0

    def __call__(self, theta_rad: float, dtheta_rad: float | None = None) -> float:
        """Update with a new angle; ``dtheta_rad`` overrides the raw difference (shortest path)."""
        d = theta_rad - self._prev if dtheta_rad is None else dtheta_rad
        self._prev = theta_rad
        self.omega_rad_s = self.alpha * self.omega_rad_s + (1.0 - self.alpha) * d / self.dt_s
        return self.omega_rad_s


def ema_frequency_response(alpha: float, freqs_hz: np.ndarray, fs_hz: float = CONTROL_RATE_HZ) -> np.ndarray:
    """H(z) = (1 - alpha) / (1 - alpha z^-1) of the smoothing part of eq 4.33."""
    _, h = signal.freqz([1.0 - alpha], [1.0, -alpha], worN=freqs_hz, fs=fs_hz)
    return h


# --- §4.3.4 nonlinear error shaping ----------------------------------------------------------
# [25] scales the error so that small errors get a relatively larger control effort. The
# thesis does not print the function it chose (Fig 4.27 shows the family). We provide the
# "fal" function of active-disturbance-rejection control, the usual member of that family:
#     fal(e) = e / delta^(1-a)     for |e| <= delta   (linear, finite gain near zero)
#              |e|^a sgn(e)        otherwise          (0 < a < 1: boosts small errors)
# normalized here so that it equals e at |e| = e_ref (no change of the large-error gain).

def fal_shape(e: float, a: float = 0.5, delta: float = 2.0e-4, e_ref: float = 0.05) -> float:
    """Error shaping of §4.3.4: returns the shaped error (same units as e, rad)."""
    scale = e_ref ** (1.0 - a)  # fal(e_ref) * scale = e_ref
    ae = abs(e)
    if ae <= delta:
        return e * scale / delta ** (1.0 - a)
    if ae >= e_ref:
        return e
    return math.copysign(ae**a, e) * scale
