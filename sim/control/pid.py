"""Cascade PID of thesis §4.2 (Fig 4.2): an outer angle loop and an inner current loop at 500 Hz.

Units (the thesis does not state them; docs/controllers.md "Cascade units"): the outer PID maps
the shortest-path angle error (eq 4.21, rad) to a current reference i_ref (A); the inner PI
maps the current error i_ref - i_filtered (A) to the terminal voltage (V). Table gains map as

    outer: K_p = THETA_P A/rad,  K_i = THETA_I A/(rad s),  D term = THETA_D (e_k - e_{k-1}) A
    inner: K_p = I_P V/A,        K_i = I_I V/(A s),        I_D unused (0 in every table)

i.e. THETA_D multiplies the per-sample error difference (K_d = THETA_D T_s in A s/rad). This is
the only reading under which the ITAE set (Table 4.2) gives the thesis's 0.12 s rise time on a
plant with the identified speed (with K_d = THETA_D A s/rad the loop is over-damped, rise > 1 s).

Anti-windup: each integrator is clamped so that its term alone cannot exceed its stage's limit
(for the outer, the current reference that drives the inner stage into saturation,
V_supply/I_P + V_supply/R_a; the supply for the inner) and is frozen while the
stage output saturates in the direction of the error (conditional integration).
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.control.base import DT_S, ControlInput, clamp, shortest_path_error_rad
from sim.control.filters import EmaVelocity, SosFilter, current_filter
from sim.params import NOMINAL, DriveParams


@dataclass(frozen=True)
class CascadeGains:
    """One row set of Tables 4.1/4.2/4.4 (inner I_*, outer THETA_*)."""

    i_p: float
    i_i: float
    i_d: float
    theta_p: float
    theta_i: float
    theta_d: float


TABLE_4_1_ZN = CascadeGains(i_p=0.9, i_i=0.01, i_d=0.0, theta_p=120.0, theta_i=40.0, theta_d=0.046)
TABLE_4_2_ITAE = CascadeGains(i_p=1.0, i_i=0.0, i_d=0.0, theta_p=35.6024, theta_i=157.6069, theta_d=24.9886)
TABLE_4_4_OPTIMAL_ITAE = CascadeGains(i_p=1.0, i_i=0.0, i_d=0.0, theta_p=0.5144, theta_i=1.9141, theta_d=-0.1346)


class CascadePID:
    """Fig 4.2 with optional current filter (§4.2.7), friction feed-forward (§4.2.4/4.2.5) and a
    reference prefilter (§4.2.2). ``friction_ff(error_rad, omega_rad_s) -> V`` is added to the
    voltage; its speed argument is the EMA estimate of eq 4.33."""

    def __init__(self, gains: CascadeGains, name: str = "pid", drive: DriveParams = NOMINAL,
                 current_filter_sos=None, use_current_filter: bool = True, friction_ff=None,
                 prefilter: SosFilter | None = None, ema_alpha: float = 0.5, dt_s: float = DT_S):
        self.name = name
        self.g = gains
        self.dt_s = dt_s
        self.v_max = drive.supply_voltage_v
        # current reference that saturates the inner stage from standstill: V/I_P + V/R_a
        self.i_max = drive.supply_voltage_v / max(abs(gains.i_p), 1e-9) + drive.supply_voltage_v / drive.resistance_ohm
        self.kd_outer = gains.theta_d  # per-sample difference, see module docstring
        if use_current_filter:
            self.cur_filter = SosFilter(current_filter_sos) if current_filter_sos is not None else current_filter()
        else:
            self.cur_filter = None
        self.friction_ff = friction_ff
        self.prefilter = prefilter
        self.velocity = EmaVelocity(ema_alpha, dt_s)
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self.int_outer = 0.0
        self.int_inner = 0.0
        self.e_prev = None
        self.velocity.reset(theta_rad)
        self.theta_prev = theta_rad
        self._ref_unwrapped = None
        self._theta0 = theta_rad
        if self.cur_filter is not None:
            self.cur_filter.reset(0.0)
        if self.prefilter is not None:
            self.prefilter.reset(0.0)
        self.i_ref_a = 0.0

    def theta_i_term(self) -> float:
        """Present outer integral term THETA_I * int e dt (A)."""
        return self.g.theta_i * self.int_outer

    def _reference(self, inp: ControlInput) -> float:
        """Reference after the prefilter, unwrapped relative to the reset angle."""
        if self.prefilter is None:
            return inp.theta_ref_rad
        target = self._theta0 + shortest_path_error_rad(inp.theta_ref_rad, self._theta0)
        if self._ref_unwrapped is None:
            self._ref_unwrapped = target
        else:
            self._ref_unwrapped += shortest_path_error_rad(target, self._ref_unwrapped)
        return self._theta0 + self.prefilter(self._ref_unwrapped - self._theta0)

    def update(self, inp: ControlInput) -> float:
        g, dt = self.g, self.dt_s
        e = shortest_path_error_rad(self._reference(inp), inp.theta_rad)
        omega = self.velocity(inp.theta_rad, shortest_path_error_rad(inp.theta_rad, self.theta_prev))
        self.theta_prev = inp.theta_rad
        de = 0.0 if self.e_prev is None else e - self.e_prev
        self.e_prev = e
        # outer: angle error -> current reference (A)
        i_unsat = g.theta_p * e + g.theta_i * self.int_outer + self.kd_outer * de
        i_ref = clamp(i_unsat, self.i_max)
        self.i_ref_a = i_ref
        # inner: current error -> voltage (V)
        i_meas = self.cur_filter(inp.current_a) if self.cur_filter is not None else inp.current_a
        ei = i_ref - i_meas
        v_unsat = g.i_p * ei + g.i_i * self.int_inner
        if self.friction_ff is not None:
            v_unsat += self.friction_ff(e, omega)
        v = clamp(v_unsat, self.v_max)
        saturated = v != v_unsat
        if g.i_i != 0.0 and not (saturated and (v_unsat > 0) == (ei > 0)):
            self.int_inner = clamp(self.int_inner + ei * dt, self.v_max / abs(g.i_i))
        if g.theta_i != 0.0 and not ((saturated or i_ref != i_unsat) and (v_unsat > 0) == (e > 0)):
            self.int_outer = clamp(self.int_outer + e * dt, self.i_max / abs(g.theta_i))
        return v
