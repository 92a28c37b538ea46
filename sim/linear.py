"""Linear state-space model of the drive (thesis eq 3.10, corrected) and its ZOH discretization.

State x = [i_a (A), theta_H (rad), omega_H (rad/s)], input u = V_T (V),
output y = [i_a, theta_H]. With alpha = J N and beta = b N (J, b lumped at the motor
shaft, N motor turns per head turn; eq 3.11-3.12 corrected, see docs/thesis-errata.md):

    d i/dt       = (-R i - K_w N omega_H + V) / L
    d theta_H/dt = omega_H
    d omega_H/dt = (K_T / alpha) i - (beta / alpha) omega_H

The thesis prints the last row as -K_T/alpha and -beta/(-alpha): both signs are wrong
(torque would decelerate the head and damping would be negative, an unstable plant).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sim.params import CONTROL_PERIOD_S, NOMINAL, DriveParams

if TYPE_CHECKING:
    import control as ct


def state_space_matrices(p: DriveParams = NOMINAL) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C, D of eq 3.10 (corrected signs and gear reflection)."""
    n = p.gear_ratio
    alpha = p.inertia_kg_m2 * n
    beta = p.viscous_damping_nm_s_per_rad * n
    a = np.array(
        [
            [-p.resistance_ohm / p.inductance_h, 0.0, -p.back_emf_constant_v_s_per_rad * n / p.inductance_h],
            [0.0, 0.0, 1.0],
            [p.torque_constant_nm_per_a / alpha, 0.0, -beta / alpha],
        ]
    )
    b = np.array([[1.0 / p.inductance_h], [0.0], [0.0]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    d = np.zeros((2, 1))
    return a, b, c, d


def continuous_model(p: DriveParams = NOMINAL) -> ct.StateSpace:
    import control as ct  # lazy: python-control (with matplotlib) costs ~1 s of every import of sim

    return ct.ss(*state_space_matrices(p), inputs=["voltage_v"], outputs=["current_a", "theta_rad"],
                 states=["current_a", "theta_rad", "omega_rad_s"])


def discrete_model(p: DriveParams = NOMINAL, dt_s: float = CONTROL_PERIOD_S) -> ct.StateSpace:
    """Zero-order-hold discretization at the control rate (thesis §3.1, 500 Hz) with python-control."""
    import control as ct  # lazy: python-control (with matplotlib) costs ~1 s of every import of sim

    return ct.c2d(continuous_model(p), dt_s, method="zoh")


def velocity_transfer_function_head(p: DriveParams = NOMINAL) -> ct.TransferFunction:
    """omega_H / V_T of eq 3.5 with reflected J and b: K_T / (N (J L s^2 + (J R + L b) s + R b + K_T K_w))."""
    import control as ct  # lazy: python-control (with matplotlib) costs ~1 s of every import of sim

    j, b = p.inertia_kg_m2, p.viscous_damping_nm_s_per_rad
    num = [p.torque_constant_nm_per_a / p.gear_ratio]
    den = [j * p.inductance_h, j * p.resistance_ohm + p.inductance_h * b,
           p.resistance_ohm * b + p.torque_constant_nm_per_a * p.back_emf_constant_v_s_per_rad]
    return ct.tf(num, den)


def zoh_matrices(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of dx/dt = A x + B u over dt (block matrix exponential, as c2d does)."""
    from scipy.linalg import expm

    n, m = a.shape[0], b.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    e = expm(block * dt_s)
    return e[:n, :n], e[:n, n:]
