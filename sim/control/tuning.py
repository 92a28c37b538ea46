"""PID design tools of thesis §4.2.1-4.2.2: ITAE by Nelder-Mead (eq 4.1-4.2) and optimal-ITAE pole
placement (Table 4.3, eq 4.7-4.10), for any natural frequency and closed-loop order 2-4.

Plant of eq 4.7: G(s) = K / (s (tau s + 1)), voltage to angle (the identified first-order speed
model of eq 3.9 plus an integrator). The thesis used K = 5.35 rad/s/V at the planetary shaft
(docs/thesis-errata.md #14, #21); pass the gain of the shaft you control.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.optimize import minimize

from sim.control.metrics import itae_simpson
from sim.params import CONTROL_PERIOD_S

# Table 4.3: coefficients of the ITAE-optimal characteristic polynomials, s^n + c_{n-1} w s^{n-1} + ...
# + c_1 w^{n-1} s + w^n (Graham & Lathrop 1953), highest power first, without the leading 1.
ITAE_COEFFICIENTS: dict[int, tuple[float, ...]] = {
    1: (1.0,),
    2: (1.4, 1.0),
    3: (1.75, 2.15, 1.0),
    4: (2.1, 3.4, 2.7, 1.0),
    5: (2.8, 5.0, 5.5, 3.4, 1.0),
    6: (3.25, 6.60, 8.60, 7.45, 3.95, 1.0),
}


def itae_polynomial(order: int, omega_n_rad_s: float) -> np.ndarray:
    """Table 4.3 polynomial for ``order`` 1-6, coefficients highest power first (np.poly1d order)."""
    if order not in ITAE_COEFFICIENTS:
        raise ValueError(f"Table 4.3 has orders 1-6, not {order}")
    c = ITAE_COEFFICIENTS[order]
    return np.array([1.0] + [ci * omega_n_rad_s ** (k + 1) for k, ci in enumerate(c)])


@dataclass(frozen=True)
class PIDGains:
    """C(s) = K_p + K_i / s + K_d s / (T_f s + 1) (T_f = 0: ideal derivative), units V/rad, V/(rad s),
    V s/rad for the voltage-to-angle loop of eq 4.7."""

    k_p: float
    k_i: float
    k_d: float
    t_f_s: float = 0.0

    def transfer_function(self) -> ct.TransferFunction:
        s = ct.tf("s")
        return self.k_p + self.k_i / s + self.k_d * s / (self.t_f_s * s + 1.0)


def optimal_itae_pid(k: float, tau_s: float, omega_n_rad_s: float, order: int = 3) -> PIDGains:
    """Gains that place the closed loop of G = K/(s(tau s + 1)) and C on Table 4.3's polynomial.

    * order 2, PD (K_i = 0): tau s^2 + (1 + K K_d) s + K K_p  ->  s^2 + 1.4 w s + w^2;
    * order 3, PID (eq 4.7-4.10): tau s^3 + (1 + K K_d) s^2 + K K_p s + K K_i  ->  ITAE_3, i.e.
      K_d = (1.75 w tau - 1)/K (eq 4.8), K_p = 2.15 w^2 tau/K (eq 4.9), K_i = w^3 tau/K (eq 4.10).
      K_d >= 0 only for w >= 1/(1.75 tau) (docs/thesis-errata.md #14: the thesis's w = 8 rad/s
      with tau = 0.02 s gives K_d = -0.1346 and the right-half-plane zero of eq 4.11);
    * order 4, PID with derivative filter T_f: tau T_f s^4 + (tau + T_f) s^3
      + (1 + K (K_p T_f + K_d)) s^2 + K (K_p + K_i T_f) s + K K_i  ->  ITAE_4, so
      1/T_f = 2.1 w - 1/tau (needs w > 1/(2.1 tau)), then K_i, K_p, K_d in turn.
    """
    a = itae_polynomial(order, omega_n_rad_s)
    w = omega_n_rad_s
    if order == 2:
        return PIDGains(k_p=a[2] * tau_s / k, k_i=0.0, k_d=(a[1] * tau_s - 1.0) / k)
    if order == 3:
        return PIDGains(k_p=a[2] * tau_s / k, k_i=a[3] * tau_s / k, k_d=(a[1] * tau_s - 1.0) / k)
    if order == 4:
        inv_tf = ITAE_COEFFICIENTS[4][0] * w - 1.0 / tau_s
        if inv_tf <= 0.0:
            raise ValueError(f"order 4 needs omega_n > 1/(2.1 tau) = {1.0 / (2.1 * tau_s):.4g} rad/s")
        t_f = 1.0 / inv_tf
        lead = tau_s * t_f
        k_i = a[4] * lead / k
        k_p = a[3] * lead / k - k_i * t_f
        k_d = (a[2] * lead - 1.0) / k - k_p * t_f
        return PIDGains(k_p=k_p, k_i=k_i, k_d=k_d, t_f_s=t_f)
    raise ValueError(f"a PID on K/(s(tau s + 1)) gives a closed loop of order 2-4, not {order}")


def closed_loop_characteristic(k: float, tau_s: float, gains: PIDGains) -> np.ndarray:
    """Monic denominator of the closed loop G C / (1 + G C), highest power first."""
    s = ct.tf("s")
    cl = ct.feedback(k / (s * (tau_s * s + 1.0)) * gains.transfer_function(), 1)
    den = np.asarray(ct.minreal(cl, verbose=False).den[0][0], dtype=float)
    return den / den[0]


def pid_step_error(k: float, tau_s: float, gains: PIDGains, t_s: np.ndarray) -> np.ndarray:
    """Error r - y of the unit step response of the linear eq 4.7 loop (python-control)."""
    s = ct.tf("s")
    cl = ct.feedback(k / (s * (tau_s * s + 1.0)) * gains.transfer_function(), 1)
    _, y = ct.step_response(cl, T=t_s)
    return 1.0 - np.asarray(y).ravel()


@dataclass(frozen=True)
class ItaeTuneResult:
    gains: tuple[float, ...]
    itae: float
    itae_initial: float
    iterations: int
    success: bool


def itae_tune(error_of: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], x0: Sequence[float],
              xatol: float = 1e-4, fatol: float = 1e-9, maxiter: int = 400) -> ItaeTuneResult:
    """Nelder-Mead (scipy) on the ITAE of eq 4.1, integrated by Simpson's rule (eq 4.2).

    ``error_of(x) -> (t_s, e)`` simulates the loop with gain vector x and returns the error trace
    (any loop: the linear eq 4.7 model via ``pid_itae_objective``, or a closed-loop run on a Plant).
    An unstable or non-finite response scores inf. The search runs in log space |x| (a sign
    change of a gain is never a small step) starting from x0, which must be non-zero."""
    x0 = np.asarray(x0, dtype=float)
    if np.any(x0 == 0.0):
        raise ValueError("x0 must have no zero gains (the search runs on log |x|)")
    sgn = np.sign(x0)

    def cost(z: np.ndarray) -> float:
        t, e = error_of(sgn * np.exp(z))
        j = itae_simpson(t, e)
        return j if np.isfinite(j) else np.inf

    z0 = np.log(np.abs(x0))
    j0 = cost(z0)
    res = minimize(cost, z0, method="Nelder-Mead",
                   options={"xatol": xatol, "fatol": fatol, "maxiter": maxiter, "adaptive": True})
    return ItaeTuneResult(gains=tuple(float(v) for v in sgn * np.exp(res.x)), itae=float(res.fun),
                          itae_initial=float(j0), iterations=int(res.nit), success=bool(res.success))


def pid_itae_objective(k: float, tau_s: float, step_rad: float = 1.0, u_max_v: float = 6.0,
                       t_final_s: float = 1.0, dt_s: float = CONTROL_PERIOD_S
                       ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``error_of`` for ``itae_tune``: the eq 4.7 plant (exact ZOH at the control rate) under a
    discrete PID, x = (K_p, K_i, K_d), u = K_p e + K_i T_s sum(e) + K_d (e_k - e_{k-1})/T_s,
    saturated at +-u_max_v (without the limit the ITAE falls to 0 with infinite gains), for a
    step of ``step_rad``; the error is normalised by the step."""
    n = int(round(t_final_s / dt_s)) // 2 * 2 + 1  # odd: an even number of Simpson intervals
    t = np.arange(n) * dt_s
    a = math.exp(-dt_s / tau_s)
    b_w = k * (1.0 - a)
    c_th = tau_s * (1.0 - a)
    d_th = k * (dt_s - tau_s * (1.0 - a))

    def error_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kp, ki, kd = (float(v) for v in x)
        th = w = acc = 0.0
        e_prev = step_rad
        err = np.empty(n)
        for j in range(n):
            e = step_rad - th
            err[j] = e / step_rad
            acc += e * dt_s
            u = kp * e + ki * acc + kd * (e - e_prev) / dt_s
            u = u_max_v if u > u_max_v else (-u_max_v if u < -u_max_v else u)
            e_prev = e
            th, w = th + c_th * w + d_th * u, a * w + b_w * u
            if abs(th) > 1e3 * abs(step_rad):
                return t, np.full(n, np.inf)
        return t, err

    return error_of
