"""A ``dc_motor_gear`` log prepared for prediction (motor.Predictor): its arrays and runs, and what
is read off them causally per sample (the speed from past readings only, the last motion, the
flank of a play in contact), and the placement of the prediction segments in held-out blocks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs

from .quant import on_grid_share, reading_changes

SPEED_WINDOW = 15  # longest causal-derivative window (first start of a segment)


def resolution_rad(theta: np.ndarray) -> float:
    """Smallest step between consecutive readings that is clearly above rounding (the encoder
    quantum of a quantized log; tiny for a continuous one)."""
    d = reading_changes(theta)
    if not d.size:
        return 0.0
    q = float(np.min(d))
    return q if on_grid_share(d, q) > 0.95 else float(np.percentile(d, 1))


def speed_window(theta: np.ndarray) -> int:
    """Past samples used by the causal derivative: short for a fine sensor, long for a coarse one
    (the quadratic's noise gain falls as window^-1.5)."""
    step = np.sqrt(np.mean(np.diff(theta) ** 2))
    r = resolution_rad(theta) / max(step, 1e-15)
    return 5 if r < 0.02 else (9 if r < 0.1 else 15)


def per_run(fn, x: np.ndarray, runs: list[tuple[int, int]] | None) -> np.ndarray:
    """``fn`` applied to each run of ``x`` separately (no filter crosses a run boundary)."""
    if not runs or len(runs) == 1:
        return fn(x)
    out = np.empty_like(x)
    for a, b in runs:
        out[a:b] = fn(x[a:b])
    return out


def causal_speed(theta: np.ndarray, dt_s: float, window: int | None = None,
                 runs: list[tuple[int, int]] | None = None) -> np.ndarray:
    """d theta/dt at sample k from a quadratic fit through samples k-window+1 .. k (past only,
    same run only: zero over the first window - 1 samples of each run). Three equal readings in
    a row mean standstill (a stop by dry friction is abrupt and a polynomial through the past
    would still see the motion before it)."""
    window = speed_window(theta) if window is None else window
    c = savgol_coeffs(window, 2, deriv=1, delta=dt_s, pos=window - 1, use="dot")

    def one(th):
        w = np.zeros_like(th)
        if len(th) >= window:
            w[window - 1:] = np.convolve(th, c[::-1], mode="valid")
        still = np.zeros(th.shape, dtype=bool)
        still[2:] = (th[2:] == th[1:-1]) & (th[1:-1] == th[:-2])
        w[still] = 0.0
        return w

    return per_run(one, theta, runs)


def smooth_speed(theta: np.ndarray, dt_s: float, runs: list[tuple[int, int]] | None = None) -> np.ndarray:
    """Zero-phase derivative for classifying operating regimes (not used in any prediction)."""
    from scipy.signal import savgol_filter

    return per_run(lambda th: savgol_filter(th, 15, 2, deriv=1, delta=dt_s, mode="interp"), theta, runs)


@dataclass
class MotorData:
    """A transmitter log prepared for prediction."""

    t_s: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray
    theta_rad: np.ndarray
    dt_s: float
    runs: list[tuple[int, int]] | None = None

    has_current: bool = True

    @classmethod
    def from_log(cls, log) -> MotorData:
        cur = log.columns.get("current_a")
        ok = cur is not None and bool(np.all(np.isfinite(cur)))
        return cls(t_s=log["t_s"], voltage_v=np.ascontiguousarray(log["voltage_v"]),
                   current_a=cur if ok else np.zeros(len(log)), theta_rad=log["theta_rad"], dt_s=log.dt_s,
                   runs=log.run_ranges, has_current=ok)

    @property
    def run_ranges(self) -> list[tuple[int, int]]:
        return self.runs or [(0, len(self))]

    def run_start(self, k: np.ndarray) -> np.ndarray:
        """First sample of the run holding each sample k."""
        lo = np.array([a for a, _ in self.run_ranges], dtype=np.int64)
        return lo[np.searchsorted(lo, k, side="right") - 1]

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def theta_causal_fit_rad(self) -> np.ndarray:
        """Quadratic fit through the past SPEED_WINDOW readings, evaluated at the last one: a
        sub-quantum angle estimate for a quantized encoder (still past samples only)."""
        if not hasattr(self, "_th"):
            c = savgol_coeffs(SPEED_WINDOW, 2, deriv=0, pos=SPEED_WINDOW - 1, use="dot")

            def one(x):
                th = x.copy()
                if len(x) >= SPEED_WINDOW:
                    th[SPEED_WINDOW - 1:] = np.convolve(x, c[::-1], mode="valid")
                return th

            self._th = per_run(one, self.theta_rad, self.runs)
        return self._th

    @property
    def last_motion(self) -> np.ndarray:
        """Index of the last sample with a clearly non-zero causal speed (beyond 1 % of its 99th
        percentile) at or before each sample (-1 before any motion in its run)."""
        if not hasattr(self, "_last"):
            w = self.speed_causal_rad_s
            thr = 0.01 * max(float(np.percentile(np.abs(w), 99)), 1e-12)
            out = np.full(len(w), -1, dtype=np.int64)
            for a, b in self.run_ranges:
                moving = np.abs(w[a:b]) > thr
                idx = np.where(moving, np.arange(a, b), -1)
                out[a:b] = np.maximum.accumulate(idx)
            self._last = out
        return self._last

    @property
    def zero_command_since(self) -> np.ndarray:
        """First sample of the stretch of zero command that each sample is in (the sample itself
        + 1 where the command is not zero)."""
        if not hasattr(self, "_zero"):
            n = len(self.voltage_v)
            nz = np.abs(self.voltage_v) > 1e-12
            idx = np.where(nz, np.arange(n), -1)
            self._zero = np.maximum.accumulate(idx) + 1
        return self._zero

    @property
    def last_direction(self) -> np.ndarray:
        """Sign of the causal speed at ``last_motion`` (0 before any motion in its run): the flank
        of a gear play in contact after a stop."""
        if not hasattr(self, "_dir"):
            last = self.last_motion
            self._dir = np.where(last >= 0, np.sign(self.speed_causal_rad_s[np.maximum(last, 0)]), 0.0)
        return self._dir

    @property
    def speed_causal_rad_s(self) -> np.ndarray:
        if not hasattr(self, "_w"):
            self._w = causal_speed(self.theta_rad, self.dt_s, runs=self.runs)
        return self._w


def segment_starts(ranges: list[tuple[int, int]], horizon: int, warmup: int = 25) -> np.ndarray:
    """Starts k0 of the prediction segments inside each [a, b): the warm-up and the speed
    window lie inside the block too (k0 - warmup - SPEED_WINDOW >= a), k0 + horizon < b."""
    starts = []
    for a, b in ranges:
        k0 = a + warmup + SPEED_WINDOW
        while k0 + horizon < b:
            starts.append(k0)
            k0 += horizon
    return np.array(starts, dtype=np.int64)


def scored_indices(starts: np.ndarray, horizon: int) -> np.ndarray:
    return (starts[:, None] + np.arange(1, horizon + 1)[None, :]).ravel()
