"""Short-horizon prediction and replay of a ``dc_motor_gear`` log through the simulator.

The head angle integrates every model error, so an open-loop replay of the measured voltage
drifts away and its error says little about *where* the model is wrong. The short-horizon
predictor re-initialises the simulated state from the log every ``horizon`` samples and scores
the next ``horizon`` samples only:

* angle from ``theta_rad`` (shifted to the centre of the encoder cell when the candidate rig
  quantizes: the reading is a floor, sim/kernel.py ``measure_theta``);
* speed from a causal (past samples only) quadratic least-squares derivative of ``theta_rad``,
  so no scored sample leaks into the initial state;
* current from ``current_a`` (minus a candidate sensor offset); the electrical pole (L/R ~ 13 us)
  forgets it within a substep anyway;
* the command history (for ``input_delay``) from the logged voltages, shaped by the candidate
  saturation / dead zone as the kernel does.

The error metric: ``short_horizon_nrmse`` = sqrt((nrmse_theta^2 + nrmse_current^2) / 2), with
theta normalised by the RMS motion within a horizon (not below ``THETA_SCALE_STEPS`` steps of
the reading) and current by the RMS current of the whole log (both fixed per log, so errors
before and after an effect compare).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.signal import savgol_coeffs

from api_schema.diagnosis import DcMotorGearModel
from sim import kernel as K
from sim.effects import Rig
from sim.params import NOMINAL, DriveParams
from sim.plant import Plant, substep_matrices

from .quant import on_grid_share, reading_changes

# The angle error is normalised by the RMS motion within a horizon, but not by less than this many
# steps of the reading: a coarse encoder's reading error is at least q / sqrt(12) per sample
# whatever the model (a floor no effect can remove), and normalised by a motion of one or two
# counts it swamps the current's error, where an effect beside the encoder shows (seventh
# session: gear 750/12, a 64-count head encoder beside a Coulomb friction; the Coulomb fit cut
# the current's error 4x, the combined error 6 %). At 6 steps the floor adds at most
# 1 / (6 sqrt(12)) = 0.05 to the angle's normalised error; a fine or continuous reading moves far
# more than 6 steps within a horizon and keeps its scale. 3, 6 and 12 steps were tried on 62
# benchmark cases with a grid (seeds 620-652, 720-752): 3, 7 and 7 pairs gained, none lost.
THETA_SCALE_STEPS = 6.0
SPEED_WINDOW = 15  # longest causal-derivative window (first start of a segment)
HIST_BACK = 64  # command-history samples restored at each re-initialisation (delays < 128 ms)


def drive_from_model(model: DcMotorGearModel) -> DriveParams:
    frac = model.head_inertia_fraction if model.head_inertia_fraction is not None \
        else NOMINAL.head_inertia_fraction
    return DriveParams(
        resistance_ohm=model.resistance_ohm, inductance_h=model.inductance_h,
        torque_constant_nm_per_a=model.torque_constant_nm_per_a,
        back_emf_constant_v_s_per_rad=model.back_emf_constant_v_s_per_rad,
        inertia_kg_m2=model.inertia_kg_m2, viscous_damping_nm_s_per_rad=model.viscous_damping_nm_s_per_rad,
        gear_ratio=model.gear_ratio, supply_voltage_v=model.supply_voltage_v, head_inertia_fraction=frac)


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


@njit(cache=True)
def _shape_all(u, cfg):
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        out[k] = K.shape_command(u[k], cfg)
    return out


@njit(cache=True)
def _predict_segments(cfg, mats, u, shaped, starts, lo, horizon, warmup, x0s, angle0, angle_at_head, meas,
                      play_offsets, out):
    """For each start k0: state x0s[s] at k0 - warmup, command history from ``shaped`` (back to
    the start lo[s] of its run at most, zero before it); run the
    warm-up (the stable speed dynamics forget the crude initial speed), move the angle to
    angle0[s] (motor-shaft units) keeping speed, current and gear play; then simulate
    horizon + 1 samples: out[s, j] = sensors at sample k0 + j.

    With a gear play the position of the motor side inside it is not read by the sensor: each
    of ``play_offsets`` (motor minus head, in half-widths: -1 and 1 are in contact) is tried as
    the state at k0 - warmup, and the one whose warm-up reproduces the measured angle changes
    ``meas`` over the warm-up (past samples only) is kept."""
    hist = np.zeros(K.HIST_LEN)
    x = np.zeros(K.N_STATE)
    xb = np.zeros(K.N_STATE)
    noise = np.zeros(horizon + 1 + warmup)
    buf = np.zeros((horizon + 1, K.N_OUT))
    wbuf = np.zeros((max(warmup, 1), K.N_OUT))
    half = 0.5 * cfg[K.C_BACKLASH]
    n_off = play_offsets.shape[0] if (half > 0.0 and warmup > 1) else 1
    for s in range(starts.shape[0]):
        k0 = starts[s]
        kw = k0 - warmup
        nb = min(kw - lo[s], HIST_BACK)
        for b in range(HIST_BACK + 1):
            hist[(kw - b) % K.HIST_LEN] = 0.0
        for b in range(1, nb + 1):
            hist[(kw - b) % K.HIST_LEN] = shaped[kw - b]
        best = 1e300
        for c in range(n_off):
            for j in range(K.N_STATE):
                x[j] = x0s[s, j]
            x[K.X_K] = kw
            if n_off > 1:
                rel = play_offsets[c] * half
                if angle_at_head:
                    x[K.X_TM] = x[K.X_TL] + rel
                else:
                    x[K.X_TL] = x[K.X_TM] - rel
                x[K.X_SIDE] = 1.0 if play_offsets[c] >= 1.0 else (-1.0 if play_offsets[c] <= -1.0 else 0.0)
            if warmup > 0:
                K.advance(x, hist, cfg, mats, u[kw:k0], noise[:warmup], wbuf)
            if n_off > 1:
                sse = 0.0
                for j in range(1, warmup):
                    e = (wbuf[j, K.O_THETA_MEAS] - wbuf[0, K.O_THETA_MEAS]) - (meas[kw + j] - meas[kw])
                    sse += e * e
                if sse < best:
                    best = sse
                    for j in range(K.N_STATE):
                        xb[j] = x[j]
            else:
                for j in range(K.N_STATE):
                    xb[j] = x[j]
        for j in range(K.N_STATE):
            x[j] = xb[j]
        shift = angle0[s] - (x[K.X_TL] if angle_at_head else x[K.X_TM])
        x[K.X_TM] += shift
        x[K.X_TL] += shift
        K.advance(x, hist, cfg, mats, u[k0:k0 + horizon + 1], noise[:horizon + 1], buf)
        for j in range(horizon + 1):
            out[s, j, 0] = buf[j, K.O_THETA_MEAS]
            out[s, j, 1] = buf[j, K.O_CURRENT_MEAS]


PLAY_OFFSETS = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
# the config entries sim.plant.substep_matrices reads
_MATRIX_KEYS = (K.C_R, K.C_L, K.C_KT, K.C_KE, K.C_J, K.C_B, K.C_DT, K.C_NSUB, K.C_JL_FRAC, K.C_BL_BFRAC)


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
    def last_direction(self) -> np.ndarray:
        """Sign of the last clearly non-zero causal speed at each sample (0 before any motion in
        its run): the flank of a gear play in contact after a stop."""
        if not hasattr(self, "_dir"):
            w = self.speed_causal_rad_s
            thr = 0.01 * max(float(np.percentile(np.abs(w), 99)), 1e-12)

            def one(x):
                sgn = np.where(np.abs(x) > thr, np.sign(x), 0.0)
                idx = np.where(sgn != 0, np.arange(len(x)), 0)
                np.maximum.accumulate(idx, out=idx)
                out = sgn[idx]
                out[: np.argmax(sgn != 0) if np.any(sgn != 0) else len(x)] = 0.0
                return out

            self._dir = per_run(one, w, self.runs)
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


class Predictor:
    """Short-horizon predictions of one log for any candidate rig (nominal drive + effects)."""

    def __init__(self, data: MotorData, drive: DriveParams, horizon: int = 50, warmup: int = 25,
                 substeps: int = 8):
        self.data = data
        self.drive = drive
        self.horizon = int(horizon)
        self.warmup = int(warmup)
        self.substeps = substeps
        self._mats: dict[tuple[float, ...], np.ndarray] = {}
        all_starts = segment_starts(data.run_ranges, self.horizon, self.warmup)
        idx = scored_indices(all_starts, self.horizon)
        motion = data.theta_rad[idx] - np.repeat(data.theta_rad[all_starts], self.horizon)
        # not below THETA_SCALE_STEPS reading steps: see THETA_SCALE_STEPS
        self.scale_theta_rad = max(float(np.sqrt(np.mean(motion**2))),
                                   THETA_SCALE_STEPS * resolution_rad(data.theta_rad), 1e-12)
        self.scale_current_a = max(float(np.sqrt(np.mean(data.current_a**2))), 1e-12) if data.has_current else 1.0

    def _substep_matrices(self, cfg: np.ndarray) -> np.ndarray:
        """``substep_matrices(cfg)``, memoised on the entries it reads: most predictions of a fit
        change an effect, not the drive, and the matrix exponential was half of a diagnosis's time."""
        key = tuple(float(cfg[i]) for i in _MATRIX_KEYS)
        mats = self._mats.get(key)
        if mats is None:
            if len(self._mats) >= 512:
                self._mats.clear()
            mats = self._mats[key] = substep_matrices(cfg)
        return mats

    def rig(self, effects=()) -> Rig:
        return Rig(drive=self.drive, effects=tuple(effects), substeps=self.substeps)

    def angle_estimate_rad(self, cfg: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Head angle at samples k from the readings, inside the encoder cell of a quantizing rig
        (the reading is floor(angle / q) q, sim/kernel.py measure_theta)."""
        d = self.data
        th = d.theta_rad[k].copy()
        counts = cfg[K.C_ENC_COUNTS]
        if counts > 0:
            q = 2 * np.pi / counts * (1.0 if cfg[K.C_ENC_AT_HEAD] > 0 else 1.0 / cfg[K.C_N])
            th = np.clip(d.theta_causal_fit_rad[k] + 0.5 * q, th, th + q)
        return th

    def initial_states(self, cfg: np.ndarray, k: np.ndarray) -> np.ndarray:
        d = self.data
        n = cfg[K.C_N]
        th = self.angle_estimate_rad(cfg, k)
        at_head = cfg[K.C_ENC_AT_HEAD] > 0
        w_m = d.speed_causal_rad_s[k] * n
        x0 = np.zeros((len(k), K.N_STATE))
        if d.has_current:
            x0[:, K.X_I] = d.current_a[k] - cfg[K.C_CUR_OFFSET]
        else:  # quasi-static armature current (L/R is far shorter than a sample)
            p = self.drive
            x0[:, K.X_I] = (d.voltage_v[k] - p.back_emf_constant_v_s_per_rad * w_m) / p.resistance_ohm
        x0[:, K.X_WM] = w_m
        x0[:, K.X_WL] = w_m
        gap = 0.5 * cfg[K.C_BACKLASH]
        # the side of the play in contact: that of the last clear motion (past samples only; at
        # rest the motor side stays against the flank it last drove)
        side = d.last_direction[k] if gap > 0 else np.zeros(len(k))
        if at_head:
            x0[:, K.X_TL] = th * n
            x0[:, K.X_TM] = th * n + side * gap
        else:
            x0[:, K.X_TM] = th * n
            x0[:, K.X_TL] = th * n - side * gap
        x0[:, K.X_SIDE] = side
        return x0

    def predict(self, effects, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (theta_rad, current_a) at scored_indices(starts) for the rig with ``effects``."""
        rig = self.rig(effects)
        cfg = rig.config_vector(self.data.dt_s)
        mats = self._substep_matrices(cfg)
        u = self.data.voltage_v
        shaped = _shape_all(u, cfg)
        x0 = self.initial_states(cfg, starts - self.warmup)
        angle0 = self.angle_estimate_rad(cfg, starts) * cfg[K.C_N]
        # A quantizing encoder is predicted by the mean of its reading, angle - q/2: the floor of
        # an uncertain prediction scores worse than its mean (a reading one count off costs q).
        q_head = 0.0
        sim_cfg = cfg
        if cfg[K.C_ENC_COUNTS] > 0:
            q_head = 2 * np.pi / cfg[K.C_ENC_COUNTS] * (1.0 if cfg[K.C_ENC_AT_HEAD] > 0 else 1.0 / cfg[K.C_N])
            sim_cfg = cfg.copy()
            sim_cfg[K.C_ENC_COUNTS] = 0.0
        out = np.zeros((len(starts), self.horizon + 1, 2))
        lo = self.data.run_start(starts)
        _predict_segments(sim_cfg, mats, u, shaped, starts, lo, self.horizon, self.warmup, x0, angle0,
                          bool(cfg[K.C_ENC_AT_HEAD] > 0), self.data.theta_rad, PLAY_OFFSETS, out)
        return out[:, 1:, 0].ravel() - 0.5 * q_head, out[:, 1:, 1].ravel()

    def residuals(self, effects, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised residuals (theta, current) at scored_indices(starts)."""
        idx = scored_indices(starts, self.horizon)
        th, cur = self.predict(effects, starts)
        ri = (cur - self.data.current_a[idx]) / self.scale_current_a if self.data.has_current else np.zeros_like(th)
        return (th - self.data.theta_rad[idx]) / self.scale_theta_rad, ri

    def replay(self, effects=()) -> dict[str, np.ndarray]:
        """Open-loop replay of the measured voltage from the first sample of each run."""
        d = self.data
        parts = []
        for a, b in d.run_ranges:
            plant = Plant(self.rig(effects), seed=0, dt_s=d.dt_s)
            plant.reset(float(d.theta_rad[a]))
            plant.cfg[K.C_CUR_NOISE] = 0.0
            parts.append(plant.run(d.voltage_v[a:b]))
        return {k: np.concatenate([p[k] for p in parts]) for k in ("theta_rad", "current_a")}


def combined_error(r_theta: np.ndarray, r_current: np.ndarray) -> float:
    return float(np.sqrt(0.5 * (np.mean(r_theta**2) + np.mean(r_current**2))))
