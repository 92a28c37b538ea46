"""Feed-forward friction compensation: constant (§4.2.4) and Stribeck model (eq 4.16-4.20).

Friction is expressed as the *standstill voltage* that produces the same motor torque,
V = (R_a / K_T) tau (eq 4.19-4.20). That map drops the back-EMF term of eq 3.1, so it is
exact only at standstill, which is where the compensator matters (docs/thesis-errata.md #13);
at speed the feedback loop supplies the back-EMF voltage.

The estimates below are the thesis's own observations of its hardware, not the simulator's
private truth: breakaway at 1.95 V (Fig 4.11) and a kinetic level of 0.25 V read from the
end of the linear part of Fig 3.5c (docs/thesis-errata.md #12); the Stribeck velocity is
estimated from eq 4.18 on the same figure. A plant's own values come from the start-up
identification in sim/control/identify.py (docs/controllers.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.control.base import sign


@dataclass(frozen=True)
class FrictionEstimate:
    """Eq 4.16 parameters in standstill-volt equivalents, speeds at the head."""

    breakaway_v: float = 1.95  # f_max (Fig 4.11)
    kinetic_v: float = 0.25  # f_k (Fig 3.5c)
    stribeck_velocity_head_rad_s: float = 0.29  # omega_s, eq 4.18
    viscous_v_per_rad_s: float = 0.0  # m_v: the linear model's b already holds it

    def level_v(self, omega_head_rad_s: float) -> float:
        """Eq 4.16 magnitude at a speed: f_k + (f_max - f_k) exp(-(w/w_s)^2) + m_v |w|."""
        r = omega_head_rad_s / self.stribeck_velocity_head_rad_s
        return (self.kinetic_v + (self.breakaway_v - self.kinetic_v) * math.exp(-r * r)
                + self.viscous_v_per_rad_s * abs(omega_head_rad_s))


THESIS_FRICTION = FrictionEstimate()


class ConstantFrictionFF:
    """§4.2.4, the 'first friction model' ([22] Fig 5): a constant voltage in the direction of
    the control error, V_ff = V_c sgn(e), off inside a dead band so that it cannot chatter at
    the set-point. V_c defaults to the breakaway level (Fig 4.11), the measured threshold."""

    def __init__(self, level_v: float = THESIS_FRICTION.breakaway_v, deadband_rad: float = 2.0e-5):
        self.level_v = level_v
        self.deadband_rad = deadband_rad

    def __call__(self, error_rad: float, omega_head_rad_s: float = 0.0) -> float:
        if abs(error_rad) <= self.deadband_rad:
            return 0.0
        return self.level_v * sign(error_rad)


class StribeckFrictionFF:
    """§4.2.5, eq 4.16-4.20: V_ff = M_dyna(w) (R_a/K_T) evaluated at the estimated speed, in
    the direction of motion; at standstill in the direction of the control error (the torque
    the friction is about to oppose), off inside the dead band."""

    def __init__(self, estimate: FrictionEstimate = THESIS_FRICTION, deadband_rad: float = 2.0e-5,
                 standstill_rad_s: float = 1.0e-3):
        self.estimate = estimate
        self.deadband_rad = deadband_rad
        self.standstill_rad_s = standstill_rad_s

    def __call__(self, error_rad: float, omega_head_rad_s: float) -> float:
        if abs(omega_head_rad_s) > self.standstill_rad_s:
            return self.estimate.level_v(omega_head_rad_s) * sign(omega_head_rad_s)
        if abs(error_rad) <= self.deadband_rad:
            return 0.0
        return self.estimate.breakaway_v * sign(error_rad)
