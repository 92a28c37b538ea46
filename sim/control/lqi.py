"""LQI of thesis §4.3.2: the 3-state model of eq 3.10 (corrected) with one integral state,
gains from python-control ``dlqr`` with the Q and R of eq 4.31.

Discretization (ours; the thesis does not say): the plant by ZOH at 500 Hz (sim/linear.py),
the integral state by forward Euler, x_i[k+1] = x_i[k] + T_s (r_k - theta_k), so that x_i is
the integral of eq 4.26 in rad s. The augmented system is eq 4.29 in discrete form:

    A_aug = [[A_d, 0], [-T_s C_theta, 1]],  B_aug = [[B_d], [0]]

and u = -K [x; x_i]. One integral state, on the angle only (eq 4.26-4.27 with y = theta,
docs/thesis-errata.md #16). Eq 4.32 is not what eq 4.31 gives: see ``THESIS_EQ_4_32_K`` and
docs/controllers.md ("LQI gains").

The control law runs in error form on the shortest-path error e = r - theta (eq 4.21):
u = K_theta e - K_omega (omega - omega_r) - K_i x_i - K_c i (the reference enters like the state
it replaces, which is the usual servo form and is the same law for a constant r), with the
EMA speed estimate (eq 4.33) for omega.
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.base import DT_S, ControlInput, clamp, shortest_path_error_rad
from sim.control.filters import EmaVelocity, current_filter, fal_shape
from sim.linear import discrete_model
from sim.params import NOMINAL, DriveParams

Q_EQ_4_31 = np.diag([0.0, 0.1, 0.0, 1.5])
R_EQ_4_31 = 0.1
THESIS_EQ_4_32_K = np.array([0.00016559, 6.80435, 0.21521, -12.1871])


def augmented_model(drive: DriveParams = NOMINAL, dt_s: float = DT_S) -> tuple[np.ndarray, np.ndarray]:
    """Discrete eq 4.29: the ZOH plant and the forward-Euler integral of r - theta."""
    sysd = discrete_model(drive, dt_s)
    a, b = np.asarray(sysd.A), np.asarray(sysd.B)
    c_theta = np.array([[0.0, 1.0, 0.0]])
    a_aug = np.block([[a, np.zeros((3, 1))], [-dt_s * c_theta, np.ones((1, 1))]])
    b_aug = np.vstack([b, np.zeros((1, 1))])
    return a_aug, b_aug


def lqi_gains(drive: DriveParams = NOMINAL, q: np.ndarray = Q_EQ_4_31, r: float = R_EQ_4_31,
              dt_s: float = DT_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, S, E of ``control.dlqr`` on the augmented model (eq 4.24-4.25, 4.29, 4.31).
    K = [K_i_a, K_theta, K_omega, K_int] with u = -K [i, theta, omega, x_i]."""
    a_aug, b_aug = augmented_model(drive, dt_s)
    import control as ct  # lazy: python-control costs ~1 s of an import

    k, s, e = ct.dlqr(a_aug, b_aug, q, np.atleast_2d(r))
    return np.asarray(k).ravel(), np.asarray(s), np.asarray(e)


def closed_loop_poles(k: np.ndarray, drive: DriveParams = NOMINAL, dt_s: float = DT_S) -> np.ndarray:
    """Eigenvalues of A_aug - B_aug K (Fig 4.21)."""
    a_aug, b_aug = augmented_model(drive, dt_s)
    return np.linalg.eigvals(a_aug - b_aug @ np.atleast_2d(k))


class StatePrefilter:
    """Reference model that turns a step of r into a smooth, feasible state trajectory
    (theta_r, omega_r): theta_r'' = w^2 (r - theta_r) - 2 w omega_r (critically damped), run
    exactly (ZOH) at the control rate. Feeding the LQI the state error instead of the raw step
    removes the large initial omega-error kick (Fig 4.20's undershoot of the current state and
    the saturated start) and limits the speed demand, so the integrator does not wind up."""

    def __init__(self, omega_n_rad_s: float = 12.0, dt_s: float = DT_S):
        from sim.linear import zoh_matrices

        w = omega_n_rad_s
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        b = np.array([[0.0], [w * w]])
        phi, gam = zoh_matrices(a, b, dt_s)
        self._m = (float(phi[0, 0]), float(phi[0, 1]), float(phi[1, 0]), float(phi[1, 1]),
                   float(gam[0, 0]), float(gam[1, 0]))
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self.theta_r = theta_rad
        self.omega_r = 0.0

    def __call__(self, target_rad: float) -> tuple[float, float]:
        """Advance one period towards ``target_rad`` (unwrapped by the caller)."""
        p00, p01, p10, p11, g0, g1 = self._m
        th, w = self.theta_r, self.omega_r
        self.theta_r = p00 * th + p01 * w + g0 * target_rad
        self.omega_r = p10 * th + p11 * w + g1 * target_rad
        return self.theta_r, self.omega_r


class LQIController:
    """Eq 4.26-4.31 with the options of §4.3: friction feed-forward (``friction_ff(e, omega)``),
    current filter (§4.2.7), nonlinear error shaping of the integrated error (§4.3.4) and a state
    prefilter. Anti-windup: |K_int x_i| <= V_supply and integration frozen in saturation."""

    def __init__(self, name: str = "lqi", drive: DriveParams = NOMINAL, q: np.ndarray = Q_EQ_4_31,
                 r: float = R_EQ_4_31, friction_ff=None, use_current_filter: bool = False,
                 error_shaping: bool = False, prefilter_omega_n_rad_s: float | None = None,
                 ema_alpha: float = 0.5, dt_s: float = DT_S):
        self.name = name
        self.dt_s = dt_s
        self.v_max = drive.supply_voltage_v
        self.k, _, self.poles = lqi_gains(drive, q, r, dt_s)
        self.k_cur, self.k_theta, self.k_omega, self.k_int = (float(v) for v in self.k)
        self.friction_ff = friction_ff
        self.cur_filter = current_filter() if use_current_filter else None
        self.error_shaping = error_shaping
        self.prefilter = StatePrefilter(prefilter_omega_n_rad_s, dt_s) if prefilter_omega_n_rad_s else None
        self.velocity = EmaVelocity(ema_alpha, dt_s)
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self.x_i = 0.0
        self.theta_prev = theta_rad
        self.velocity.reset(theta_rad)
        if self.prefilter is not None:
            self.prefilter.reset(theta_rad)
        if self.cur_filter is not None:
            self.cur_filter.reset(0.0)
        self._target = None

    def update(self, inp: ControlInput) -> float:
        omega = self.velocity(inp.theta_rad, shortest_path_error_rad(inp.theta_rad, self.theta_prev))
        self.theta_prev = inp.theta_rad
        omega_r = inp.omega_ref_rad_s
        if self.prefilter is None:
            e = shortest_path_error_rad(inp.theta_ref_rad, inp.theta_rad)
        else:
            # the prefilter runs on an unwrapped target near its own state
            if self._target is None:
                self._target = self.prefilter.theta_r
            self._target += shortest_path_error_rad(inp.theta_ref_rad, self._target)
            theta_r, omega_r = self.prefilter(self._target)
            e = shortest_path_error_rad(theta_r, inp.theta_rad)
        cur = self.cur_filter(inp.current_a) if self.cur_filter is not None else inp.current_a
        e_int = fal_shape(e) if self.error_shaping else e
        u_unsat = self.k_theta * e - self.k_omega * (omega - omega_r) - self.k_int * self.x_i - self.k_cur * cur
        if self.friction_ff is not None:
            u_unsat += self.friction_ff(e, omega)
        u = clamp(u_unsat, self.v_max)
        if not (u != u_unsat and (u_unsat > 0) == (e_int > 0)):
            lim = self.v_max / abs(self.k_int) if self.k_int != 0.0 else math.inf
            self.x_i = clamp(self.x_i + self.dt_s * e_int, lim)
        return u
