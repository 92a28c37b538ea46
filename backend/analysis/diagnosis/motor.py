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

import numpy as np
from numba import njit

from api_schema.diagnosis import DcMotorGearModel
from sim import kernel as K
from sim.effects import Rig
from sim.params import NOMINAL, DriveParams
from sim.plant import Plant, substep_matrices

from .motor_data import MotorData, resolution_rad, scored_indices, segment_starts
from .quant import reading_step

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


@njit(cache=True)
def _shape_all(u, cfg):
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        out[k] = K.shape_command(u[k], cfg)
    return out


@njit(cache=True)
def _predict_segments(cfg, mats, u, shaped, starts, lo, horizon, kws, x0s, angle0, angle_at_head, meas,
                      play_offsets, step, out):
    """For each start k0: state x0s[s] at kws[s], command history from ``shaped`` (back to
    the start lo[s] of its run at most, zero before it); run the
    warm-up (the stable speed dynamics forget the crude initial speed), move the angle to
    angle0[s] (motor-shaft units) keeping speed, current and gear play; then simulate
    horizon + 1 samples: out[s, j] = sensors at sample k0 + j.

    With a gear play the position of the motor side inside it is not read by the sensor: each
    of ``play_offsets`` (motor minus head, in half-widths: -1 and 1 are in contact) is tried as
    the state at the warm-up's start kws[s] (k0 - warmup, or earlier: ``Predictor.warmup_starts``), and
    the one whose warm-up reproduces the measured angle changes ``meas`` over the warm-up (past
    samples only; a mismatch within one reading ``step`` of a grid is none) is kept.

    On a tie the first offset is kept, not the flank of the last clear motion (tried in the tenth
    session): a motor that creeps to a stop is braked by the head's inertia, which then presses on
    the other flank (bench 1032/2, a creep in a dead zone before a reversal)."""
    hist = np.zeros(K.HIST_LEN)
    x = np.zeros(K.N_STATE)
    xb = np.zeros(K.N_STATE)
    w_max = 1
    for s in range(starts.shape[0]):
        w_max = max(w_max, starts[s] - kws[s])
    noise = np.zeros(horizon + 1 + w_max)
    buf = np.zeros((horizon + 1, K.N_OUT))
    wbuf = np.zeros((w_max, K.N_OUT))
    half = 0.5 * cfg[K.C_BACKLASH]
    for s in range(starts.shape[0]):
        k0 = starts[s]
        kw = kws[s]
        warmup = k0 - kw
        n_off = play_offsets.shape[0] if (half > 0.0 and warmup > 1) else 1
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
                K.advance(x, hist, cfg, mats, u[kw:k0], noise[:warmup], wbuf[:warmup])
            if n_off > 1:
                sse = 0.0
                for j in range(1, warmup):
                    e = abs((wbuf[j, K.O_THETA_MEAS] - wbuf[0, K.O_THETA_MEAS]) - (meas[kw + j] - meas[kw]))
                    e = max(e - step, 0.0)  # two readings of a grid differ from the angle change by < a step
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
# On a reading grid every model warms up over GRID_WARMUP samples (tenth session): the causal speed of a
# coarse grid's readings is crude (a 64-count head encoder moves one count in many samples), and over
# 25 samples (2.5 mechanical time constants of the benchmarks' drives) its error still shows in the
# predicted current; over 100 the state is the model's response to the logged voltage. For every
# model alike: a longer warm-up for one model only gave it a better initial speed than the others
# (run AA: a play fitted beside five single grids). A continuous reading keeps its 25 samples.
GRID_WARMUP = 100
PLAY_MAX_S = 2.0  # the longest rest a play's warm-up reaches back over (the benchmarks' dwells: 0.8-1.6 s)
# the config entries sim.plant.substep_matrices reads
_MATRIX_KEYS = (K.C_R, K.C_L, K.C_KT, K.C_KE, K.C_J, K.C_B, K.C_DT, K.C_NSUB, K.C_JL_FRAC, K.C_BL_BFRAC)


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
        self.reading_step_rad = reading_step(data.theta_rad)  # a grid's step, 0 for a continuous reading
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

    def warmup_starts(self, cfg: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Where each segment's warm-up begins: ``warmup`` samples before its start; on a reading
        grid ``GRID_WARMUP`` samples before it (every model); for a model with a gear play after
        a rest at zero command, earlier (back to the last motion). A longer warm-up may begin in
        the block before the segment's own: it reads past measurements only (the logged voltage and
        the state at its start), never the segment's samples, and never crosses a run's start.

        A gear play's side after a stop: 25 samples of rest at zero command leave it open (every
        offset reproduces the still angle), and the flank left in contact follows from the stop
        itself (the head coasting on through the gap, a rebound). For a model with a play, such a
        warm-up reaches back to the last clear motion (at most PLAY_MAX_S; tenth session: gear
        1121/17, a step after a 1 s dwell predicted with a lag 20x its error). At rest at zero
        command no other state is hidden, so the other models lose nothing by the shorter
        warm-up; a longer one for all, through motion, would favour the play's fits on a coarse
        encoder by their better initial speed (gear 1121/5: a 64-count grid taken for a play)."""
        lo = self.data.run_start(starts)
        kws = starts - self.warmup
        if self.reading_step_rad > 0.0 and self.warmup > 1:
            kws = np.maximum(starts - max(self.warmup, GRID_WARMUP), lo)
        if cfg[K.C_BACKLASH] > 0 and self.warmup > 1:
            last = self.data.last_motion[starts - 1]
            # a still reading of a grid is no rest while the command drives (a crawl between counts)
            still = (self.data.zero_command_since[starts - 1] <= kws) | (self.reading_step_rad == 0.0)
            rest = (last >= lo) & (last < kws) & still
            back = np.maximum(last - self.warmup, starts - int(PLAY_MAX_S / self.data.dt_s))
            kws = np.where(rest, np.maximum(back, lo), kws)
        return kws

    def predict(self, effects, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (theta_rad, current_a) at scored_indices(starts) for the rig with ``effects``."""
        rig = self.rig(effects)
        cfg = rig.config_vector(self.data.dt_s)
        mats = self._substep_matrices(cfg)
        u = self.data.voltage_v
        shaped = _shape_all(u, cfg)
        lo = self.data.run_start(starts)
        kws = self.warmup_starts(cfg, starts)
        x0 = self.initial_states(cfg, kws)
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
        _predict_segments(sim_cfg, mats, u, shaped, starts, lo, self.horizon, kws, x0, angle0,
                          bool(cfg[K.C_ENC_AT_HEAD] > 0), self.data.theta_rad, PLAY_OFFSETS, self.reading_step_rad, out)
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
