"""Batched simulation for Monte Carlo: many independent drives (each its own Rig and seed)
run at once, in parallel over the batch with numba ``prange``."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from sim import kernel as K
from sim.effects import Rig
from sim.params import CONTROL_PERIOD_S
from sim.plant import NoiseStream, substep_matrices, trace_dict


@njit(parallel=True, cache=True)
def _pi_batch(cfgs, mats, theta_ref, kp, ki, u_max, noise, out, u_log):
    for b in prange(cfgs.shape[0]):
        x = np.zeros(K.N_STATE)
        hist = np.zeros(K.HIST_LEN)
        K.run_pi_position(x, hist, cfgs[b], mats[b], theta_ref, kp, ki, u_max[b], noise[b], out[b], u_log[b])


@njit(parallel=True, cache=True)
def _open_loop_batch(cfgs, mats, u_cmd, noise, out):
    for b in prange(cfgs.shape[0]):
        x = np.zeros(K.N_STATE)
        hist = np.zeros(K.HIST_LEN)
        K.advance(x, hist, cfgs[b], mats[b], u_cmd[b], noise[b], out[b])


def _prepare(rigs: list[Rig], seeds: list[int], n: int, dt_s: float):
    if len(rigs) != len(seeds):
        raise ValueError("one seed per rig is needed")
    cfgs = np.stack([r.config_vector(dt_s) for r in rigs])
    mats = np.stack([substep_matrices(c) for c in cfgs])
    noise = np.stack([NoiseStream(s).get(0, n) for s in seeds])
    return cfgs, mats, noise


def run_pi_batch(rigs: list[Rig], seeds: list[int], theta_ref_rad: np.ndarray, kp_v_per_rad: float,
                 ki_v_per_rad_s: float, dt_s: float = CONTROL_PERIOD_S) -> list[dict[str, np.ndarray]]:
    """Each rig from rest under the same PI position loop and reference; one trace per rig."""
    ref = np.ascontiguousarray(theta_ref_rad, dtype=float)
    n = ref.shape[0]
    cfgs, mats, noise = _prepare(rigs, seeds, n, dt_s)
    u_max = np.array([r.drive.supply_voltage_v for r in rigs])
    out = np.zeros((len(rigs), n, K.N_OUT))
    u_log = np.zeros((len(rigs), n))
    _pi_batch(cfgs, mats, ref, kp_v_per_rad, ki_v_per_rad_s, u_max, noise, out, u_log)
    return [trace_dict(out[b], u_log[b], 0, dt_s) for b in range(len(rigs))]


def run_open_loop_batch(rigs: list[Rig], seeds: list[int], voltage_cmd_v: np.ndarray,
                        dt_s: float = CONTROL_PERIOD_S) -> list[dict[str, np.ndarray]]:
    """Each rig from rest under its own command row (shape (len(rigs), n)) or a shared one (n,)."""
    u = np.asarray(voltage_cmd_v, dtype=float)
    if u.ndim == 1:
        u = np.broadcast_to(u, (len(rigs), u.shape[0]))
    u = np.ascontiguousarray(u)
    n = u.shape[1]
    cfgs, mats, noise = _prepare(rigs, seeds, n, dt_s)
    out = np.zeros((len(rigs), n, K.N_OUT))
    _open_loop_batch(cfgs, mats, u, noise, out)
    return [trace_dict(out[b], u[b], 0, dt_s) for b in range(len(rigs))]
