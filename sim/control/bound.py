"""The minimum-time bound: the fastest the nominal drive can move the head by a step and come
to rest with |V| <= supply (a time-optimal control problem on the linear model, no friction).

``min_time_bound_s`` solves it on the full 3-state model of eq 3.10 (corrected): bisection on
the final time T, each T tested by a feasibility LP (scipy ``linprog``/HiGHS) over M
piecewise-constant inputs, the state propagated exactly (ZOH over T/M). Terminal set: theta = step,
omega = 0 and i = 0 (at rest and staying there with V = 0). Restricting the input to M pieces
can only lengthen the time, so the bisection converges from above to within ~T/M of the true
optimum; M = 400 keeps that below 0.3 % (checked against M = 1600 in the tests).

``bang_bang_reduced`` is the analytic solution for the 2nd-order reduced model (current
algebraic, omega' = (K u - omega)/tau_m): +U for t1, then -U for t2, used as a cross-check and
to bracket the bisection.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, linprog

from sim.linear import state_space_matrices, zoh_matrices
from sim.params import NOMINAL, DriveParams, dc_gain_head_rad_s_per_v, mechanical_time_constant_s


def bang_bang_reduced(step_rad: float, drive: DriveParams = NOMINAL, supply_v: float | None = None
                      ) -> tuple[float, float]:
    """Switching time t1 and braking time t2 of the time-optimal move of the reduced model.

    Accelerating: omega(t) = K U (1 - exp(-t/tau)); braking with -U from omega_1 reaches zero
    after t2 = tau ln(1 + omega_1 / (K U)); t1 solves theta(t1 + t2) = step."""
    u = drive.supply_voltage_v if supply_v is None else supply_v
    k = dc_gain_head_rad_s_per_v(drive)
    tau = mechanical_time_constant_s(drive)
    ku = k * u
    d = abs(step_rad)

    def travel(t1: float) -> float:
        w1 = ku * (1.0 - math.exp(-t1 / tau))
        th1 = ku * t1 - tau * w1
        t2 = tau * math.log1p(w1 / ku)
        th2 = -ku * t2 + tau * (w1 + ku) * (1.0 - math.exp(-t2 / tau))
        return th1 + th2

    hi = tau
    while travel(hi) < d:
        hi *= 2.0
    t1 = brentq(lambda t: travel(t) - d, 0.0, hi, xtol=1e-12)
    w1 = ku * (1.0 - math.exp(-t1 / tau))
    return t1, tau * math.log1p(w1 / ku)


def _feasible(step_rad: float, t_final_s: float, a: np.ndarray, b: np.ndarray, u_max: float, m: int) -> bool:
    phi, gam = zoh_matrices(a, b, t_final_s / m)
    # column k: effect of input k on the final state, phi^(m-1-k) gam
    cols = np.empty((3, m))
    g = gam[:, 0].copy()
    for k in range(m - 1, -1, -1):
        cols[:, k] = g
        g = phi @ g
    a_eq = cols
    b_eq = np.array([0.0, step_rad, 0.0])  # i = 0, theta = step, omega = 0
    # normalise rows so HiGHS sees comparable magnitudes
    norms = np.maximum(np.abs(a_eq).max(axis=1), 1e-300)
    res = linprog(np.zeros(m), A_eq=a_eq / norms[:, None], b_eq=b_eq / norms,
                  bounds=[(-u_max, u_max)] * m, method="highs")
    return res.status == 0


def min_time_bound_s(step_rad: float, drive: DriveParams = NOMINAL, supply_v: float = 6.0,
                     pieces: int = 400, rel_tol: float = 1e-4) -> float:
    """Minimum time to move the head by ``step_rad`` and come to rest, |V| <= supply_v, on the
    nominal 3-state linear model (see module docstring)."""
    if step_rad == 0.0:
        return 0.0
    a, b, _, _ = state_space_matrices(drive)
    t1, t2 = bang_bang_reduced(step_rad, drive, supply_v)
    t_ref = t1 + t2
    lo, hi = 0.5 * t_ref, 1.5 * t_ref + 1e-3
    while not _feasible(step_rad, hi, a, b, supply_v, pieces):
        lo, hi = hi, 2.0 * hi
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if _feasible(step_rad, mid, a, b, supply_v, pieces):
            hi = mid
        else:
            lo = mid
    return hi


def min_time_bound_discrete_s(step_rad: float, drive: DriveParams = NOMINAL, supply_v: float = 6.0,
                              period_s: float | None = None) -> float:
    """Minimum time of the same move when the voltage can only change every control period (the
    500 Hz loop's zero-order hold): the smallest N such that N held inputs |V| <= supply_v bring
    the 3-state model of eq 3.10 (corrected) exactly to rest at the step (the feasibility LP of
    ``min_time_bound_s`` with M = N pieces of one period each), returned as N * period_s. It is at
    least the continuous bound, and at least 3 periods for any step (rest at the target fixes the
    three states i, theta, omega). The search starts at floor(continuous bound / period)."""
    from sim.params import CONTROL_PERIOD_S

    ts = CONTROL_PERIOD_S if period_s is None else period_s
    if step_rad == 0.0:
        return 0.0
    a, b, _, _ = state_space_matrices(drive)
    n = max(1, int(math.floor(min_time_bound_s(step_rad, drive, supply_v) / ts)))
    while not _feasible(step_rad, n * ts, a, b, supply_v, n):
        n += 1
    return n * ts
