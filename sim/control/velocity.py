"""Constant-speed sweep controller of thesis §4.3.3 (detector search, Table 6.3 speeds down to
0.01 rad/s at 40 m).

The thesis's speed PID on the EMA speed estimate (eq 4.33) stalls at low speed (Fig 4.26:
"coming to a halt similar to a stepping behavior"): at 0.01 rad/s the head moves 20 urad (4
encoder counts) per sample and the Stribeck friction (eq 4.16) near standstill is 8x the
kinetic level, so any speed-only loop lets the angle error build up until breakaway and then
slips (stick-slip). We therefore control the *integral* of the speed reference: a moving
set-point theta_r(t) = theta_0 + int omega_ref dt is tracked by a PI position loop, with the
model feed-forward omega_ref / K (eq 3.9), the Stribeck friction feed-forward at omega_ref
(eq 4.16-4.20) and EMA speed damping (eq 4.33, alpha = 0.1 as in Fig 4.26b). Because the
position error is bounded, the mean speed equals omega_ref exactly over any window longer
than a stick-slip cycle, and the cycles themselves are a few encoder counts.
"""

from __future__ import annotations

from sim.control.base import DT_S, ControlInput, clamp, shortest_path_error_rad, sign
from sim.control.filters import EmaVelocity
from sim.control.friction import THESIS_FRICTION, FrictionEstimate
from sim.params import NOMINAL, DriveParams, dc_gain_head_rad_s_per_v


class VelocityController:
    def __init__(self, name: str = "velocity", drive: DriveParams = NOMINAL,
                 friction: FrictionEstimate = THESIS_FRICTION, kp_v_per_rad: float = 400.0,
                 ki_v_per_rad_s: float = 4000.0, kd_v_per_rad_s: float = 1.0, ema_alpha: float = 0.1,
                 dt_s: float = DT_S):
        self.name = name
        self.dt_s = dt_s
        self.v_max = drive.supply_voltage_v
        self.k = dc_gain_head_rad_s_per_v(drive)
        self.friction = friction
        self.kp, self.ki, self.kd = kp_v_per_rad, ki_v_per_rad_s, kd_v_per_rad_s
        self.velocity = EmaVelocity(ema_alpha, dt_s)
        self.reset(0.0)

    def reset(self, theta_rad: float) -> None:
        self.theta_r = theta_rad
        self.theta_prev = theta_rad
        self.integral = 0.0
        self.velocity.reset(theta_rad)

    def update(self, inp: ControlInput) -> float:
        w_ref = inp.omega_ref_rad_s
        omega = self.velocity(inp.theta_rad, shortest_path_error_rad(inp.theta_rad, self.theta_prev))
        self.theta_prev = inp.theta_rad
        e = shortest_path_error_rad(self.theta_r, inp.theta_rad)
        u_ff = w_ref / self.k + self.friction.level_v(w_ref) * sign(w_ref)
        u_unsat = u_ff + self.kp * e + self.ki * self.integral + self.kd * (w_ref - omega)
        u = clamp(u_unsat, self.v_max)
        if not (u != u_unsat and (u_unsat > 0) == (e > 0)):
            self.integral = clamp(self.integral + e * self.dt_s, self.v_max / self.ki)
        self.theta_r += w_ref * self.dt_s  # set-point for the next sample
        return u
