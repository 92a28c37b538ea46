"""The simulated transmitter drive: a Rig (drive + effects) integrated by the compiled kernel.

Pure and deterministic: time advances only by ``step``/``run`` calls (never the wall clock),
and every random draw comes from a seeded stream indexed by the sample number, so the same
seed gives the same trace however the run is split into calls.

Sensors (thesis §1.3): rotary encoder (counts and location set by the
``encoder_quantization`` effect; ideal when it is off) and armature current sensor, both
sampled at the 500 Hz control rate. Logs are kept at that full rate (the thesis could only
log 100 Hz, §1.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim import kernel as K
from sim.effects import Rig
from sim.linear import zoh_matrices
from sim.params import CONTROL_PERIOD_S

NOISE_CHUNK = 4096


class NoiseStream:
    """Standard-normal draws addressed by sample index: chunk c comes from SeedSequence(seed, c)."""

    def __init__(self, seed: int, channel: int = 0):
        self.seed = int(seed)
        self.channel = int(channel)
        self._cache: dict[int, np.ndarray] = {}

    def _chunk(self, c: int) -> np.ndarray:
        if c not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            ss = np.random.SeedSequence(self.seed, spawn_key=(self.channel, c))
            self._cache[c] = np.random.default_rng(ss).standard_normal(NOISE_CHUNK)
        return self._cache[c]

    def at(self, k: int) -> float:
        c, off = divmod(k, NOISE_CHUNK)
        return float(self._chunk(c)[off])

    def get(self, start: int, n: int) -> np.ndarray:
        out = np.empty(n)
        pos = 0
        while pos < n:
            k = start + pos
            c, off = divmod(k, NOISE_CHUNK)
            take = min(NOISE_CHUNK - off, n - pos)
            out[pos:pos + take] = self._chunk(c)[off:off + take]
            pos += take
        return out


def substep_matrices(cfg: np.ndarray) -> np.ndarray:
    """[Phi | Gamma] over one substep for the lumped train (0) and the motor side alone (1).

    Motor-shaft model: di/dt = (V - R i - K_w w)/L, dtheta/dt = w, dw/dt = (K_T i - b w + T)/J.
    """
    r, l, kt, ke = cfg[K.C_R], cfg[K.C_L], cfg[K.C_KT], cfg[K.C_KE]
    j, b = cfg[K.C_J], cfg[K.C_B]
    h = cfg[K.C_DT] / cfg[K.C_NSUB]
    mats = np.zeros((2, 3, 5))
    for idx, (jj, bb) in enumerate(((j, b), (j * (1 - cfg[K.C_JL_FRAC]), b * (1 - cfg[K.C_BL_BFRAC])))):
        a = np.array([[-r / l, 0.0, -ke / l], [0.0, 0.0, 1.0], [kt / jj, 0.0, -bb / jj]])
        bm = np.array([[1.0 / l, 0.0], [0.0, 0.0], [0.0, 1.0 / jj]])
        phi, gam = zoh_matrices(a, bm, h)
        mats[idx, :, :3] = phi
        mats[idx, :, 3:] = gam
    return mats


@dataclass(frozen=True)
class Sample:
    """One 500 Hz sensor sample as the firmware sees it."""

    t_s: float
    theta_rad: float  # encoder reading of the head angle
    current_a: float  # current-sensor reading


class Plant:
    """Stateful wrapper around the kernel for one simulated drive."""

    def __init__(self, rig: Rig | None = None, seed: int = 0, dt_s: float = CONTROL_PERIOD_S,
                 theta0_head_rad: float = 0.0):
        self.rig = rig if rig is not None else Rig()
        self.dt_s = dt_s
        self.cfg = self.rig.config_vector(dt_s)
        if self.cfg[K.C_DELAY_S] > (K.HIST_LEN - 2) * dt_s:
            raise ValueError("input_delay is longer than the command history")
        self.mats = substep_matrices(self.cfg)
        self.noise = NoiseStream(seed)
        self._u1 = np.zeros(1)
        self._noise1 = np.zeros(1)
        self._out1 = np.zeros((1, K.N_OUT))
        self.reset(theta0_head_rad)

    def reset(self, theta0_head_rad: float = 0.0) -> None:
        self.x = np.zeros(K.N_STATE)
        self.x[K.X_TM] = self.x[K.X_TL] = theta0_head_rad * self.cfg[K.C_N]
        self.hist = np.zeros(K.HIST_LEN)

    @property
    def step_index(self) -> int:
        return int(self.x[K.X_K])

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    @property
    def theta_head_rad(self) -> float:
        """True head (beam) angle."""
        return float(self.x[K.X_TL] / self.cfg[K.C_N])

    @property
    def omega_head_rad_s(self) -> float:
        return float(self.x[K.X_WL] / self.cfg[K.C_N])

    def measure(self) -> Sample:
        """Sensors at the present instant (no time passes)."""
        k = self.step_index
        cur = self.x[K.X_I] + self.cfg[K.C_CUR_OFFSET] + self.cfg[K.C_CUR_NOISE] * self.noise.at(k)
        return Sample(t_s=k * self.dt_s, theta_rad=float(K.measure_theta(self.x, self.cfg)), current_a=float(cur))

    def step(self, voltage_v: float) -> Sample:
        """Apply one command for one control period; return the sensors at the period's end."""
        self._u1[0] = voltage_v
        self._noise1[0] = self.noise.at(self.step_index)
        K.advance(self.x, self.hist, self.cfg, self.mats, self._u1, self._noise1, self._out1)
        return self.measure()

    def _advance(self, u: np.ndarray) -> np.ndarray:
        out = np.zeros((u.shape[0], K.N_OUT))
        K.advance(self.x, self.hist, self.cfg, self.mats, u, self.noise.get(self.step_index, u.shape[0]), out)
        return out

    def run(self, voltage_cmd_v: np.ndarray) -> dict[str, np.ndarray]:
        """Open loop: apply a command sequence; returns the full-rate trace (sample k taken
        at the start of period k, before command k)."""
        u = np.ascontiguousarray(voltage_cmd_v, dtype=float)
        k0 = self.step_index
        out = self._advance(u)
        return trace_dict(out, u, k0, self.dt_s)

    def run_pi(self, theta_ref_rad: np.ndarray, kp_v_per_rad: float, ki_v_per_rad_s: float,
               u_max_v: float | None = None) -> dict[str, np.ndarray]:
        """Closed loop under the compiled 500 Hz PI position controller (benchmark workload)."""
        ref = np.ascontiguousarray(theta_ref_rad, dtype=float)
        n = ref.shape[0]
        umax = self.rig.drive.supply_voltage_v if u_max_v is None else u_max_v
        out = np.zeros((n, K.N_OUT))
        u_log = np.zeros(n)
        k0 = self.step_index
        K.run_pi_position(self.x, self.hist, self.cfg, self.mats, ref, kp_v_per_rad, ki_v_per_rad_s, umax,
                          self.noise.get(k0, n), out, u_log)
        tr = trace_dict(out, u_log, k0, self.dt_s)
        tr["theta_ref_rad"] = ref
        return tr


def trace_dict(out: np.ndarray, u: np.ndarray, k0: int, dt_s: float) -> dict[str, np.ndarray]:
    n = out.shape[0]
    return {
        "t_s": (k0 + np.arange(n)) * dt_s,
        "voltage_v": u.copy(),
        "theta_rad": out[:, K.O_THETA_MEAS].copy(),
        "current_a": out[:, K.O_CURRENT_MEAS].copy(),
        "theta_head_true_rad": out[:, K.O_THETA_HEAD].copy(),
        "omega_head_true_rad_s": out[:, K.O_OMEGA_HEAD].copy(),
        "current_true_a": out[:, K.O_CURRENT].copy(),
        "voltage_terminal_v": out[:, K.O_V_TERMINAL].copy(),
    }
