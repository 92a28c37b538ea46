"""Nominal parameters of the transmitter drive: brushed DC motor, planetary gearbox, helical gear.

The thesis (Table 3.1, eq 3.6-3.12, eq 3.9, §4.2.2) is not self-consistent; see
docs/thesis-errata.md. This module derives one consistent set from physics:

* electrical data as measured (Table 3.1): R_a = 2.616 ohm, L = 33.6 uH, K_T = 1.96 mNm/A,
  and K_omega = K_T in SI units (energy balance of an ideal DC machine);
* gear ratios as in Table 3.1: n_PG = 185193/2744, n_G = 132/30, total N = n_PG * n_G
  (motor turns per head turn);
* the identified first-order model K = 5.3498 rad/s/V, tau = 0.0200 s (eq 3.9, §4.2.2)
  read at the **planetary-gearbox output shaft** (the test rig of §3.5 measured omega_PG,
  eq 3.13). It is the only shaft at which K lies below the no-load limit 1/(K_omega*n)
  (7.56 rad/s/V there; 1.72 rad/s/V at the head, 510 rad/s/V at the motor);
* lumped viscous damping b and inertia J at the motor shaft chosen so that the
  second-order electromechanical model (eq 3.5) has exactly that DC gain and a pole at
  -1/tau. The head inertia J_H (not in Table 3.1) is whatever remains of J after the
  motor, gearbox and helical-gear inertias reflected by 1/n^2.

All quantities are SI, with the shaft they refer to in the name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

CONTROL_RATE_HZ = 500.0
CONTROL_PERIOD_S = 1.0 / CONTROL_RATE_HZ

# a plain PI position loop on the reference rig: the health check's step response and `bench sim`
KP_V_PER_RAD = 20.0
KI_V_PER_RAD_S = 20.0

# Table 3.1 (measured / datasheet / CAD values we keep)
R_OHM = 2.616
L_H = 0.0336e-3
KT_NM_PER_A = 1.96e-3
J_MOTOR_KG_M2 = 0.288e-7
J_PLANETARY_KG_M2 = 0.015e-7
J_HELICAL_KG_M2 = 85.623e-9  # at the planetary output shaft
N_PLANETARY = 185193 / 2744
N_HELICAL = 132 / 30

# eq 3.9, §4.2.2: identified first-order velocity model, read at the planetary output shaft
K_IDENT_RAD_S_PER_V_AT_PG = 5.3498
TAU_IDENT_S = 0.0200

# Not in the thesis: supply of the H-bridge. 6 V keeps the motor below ~29 krpm no-load,
# the rated range of 1.96 mNm/A micro motors (docs/thesis-errata.md, "supply voltage").
SUPPLY_VOLTAGE_V = 6.0


@dataclass(frozen=True)
class DriveParams:
    """Lumped linear drive model, referred to the motor shaft (thesis eq 3.1-3.4, 3.6 corrected).

    ``gear_ratio`` is motor turns per head turn. ``inertia_kg_m2`` and
    ``viscous_damping_nm_s_per_rad`` are the whole drive train seen at the motor shaft.
    ``head_inertia_fraction`` is the share of that inertia which sits behind the gear play
    (used only by the backlash effect).
    """

    resistance_ohm: float
    inductance_h: float
    torque_constant_nm_per_a: float
    back_emf_constant_v_s_per_rad: float
    inertia_kg_m2: float
    viscous_damping_nm_s_per_rad: float
    gear_ratio: float
    supply_voltage_v: float
    head_inertia_fraction: float

    @property
    def electrical_time_constant_s(self) -> float:
        return self.inductance_h / self.resistance_ohm

    def with_changes(self, **changes: float) -> DriveParams:
        return replace(self, **changes)


def dc_gain_motor_rad_s_per_v(p: DriveParams) -> float:
    """Closed-form steady-state motor speed per volt, eq 3.5 at s = 0: K_T / (R b + K_T K_omega)."""
    return p.torque_constant_nm_per_a / (
        p.resistance_ohm * p.viscous_damping_nm_s_per_rad
        + p.torque_constant_nm_per_a * p.back_emf_constant_v_s_per_rad
    )


def dc_gain_head_rad_s_per_v(p: DriveParams) -> float:
    return dc_gain_motor_rad_s_per_v(p) / p.gear_ratio


def velocity_poles_rad_s(p: DriveParams) -> tuple[float, float]:
    """Both real poles of eq 3.5, J L s^2 + (J R + L b) s + (R b + K_T K_omega) = 0 (slow first)."""
    a = p.inertia_kg_m2 * p.inductance_h
    b = p.inertia_kg_m2 * p.resistance_ohm + p.inductance_h * p.viscous_damping_nm_s_per_rad
    c = p.resistance_ohm * p.viscous_damping_nm_s_per_rad + p.torque_constant_nm_per_a * p.back_emf_constant_v_s_per_rad
    disc = math.sqrt(b * b - 4 * a * c)
    return ((-b + disc) / (2 * a), (-b - disc) / (2 * a))


def mechanical_time_constant_s(p: DriveParams) -> float:
    """Time constant of the slow (mechanical) pole of eq 3.5."""
    return -1.0 / velocity_poles_rad_s(p)[0]


def derive_nominal(
    k_ident_rad_s_per_v_at_pg: float = K_IDENT_RAD_S_PER_V_AT_PG,
    tau_ident_s: float = TAU_IDENT_S,
) -> DriveParams:
    """Derive b and J at the motor shaft from the identified K, tau (see module docstring).

    DC gain: K_m = K_T / (R b + K_T K_w)  =>  b = (K_T / K_m - K_T K_w) / R.
    Slow pole at s = -1/tau of J L s^2 + (J R + L b) s + (R b + K_T K_w):
        J (L / tau^2 - R / tau) = L b / tau - (R b + K_T K_w).
    """
    kt = KT_NM_PER_A
    kw = KT_NM_PER_A
    k_motor = k_ident_rad_s_per_v_at_pg * N_PLANETARY
    b = (kt / k_motor - kt * kw) / R_OHM
    if b <= 0:
        raise ValueError("identified gain is above the no-load limit at the planetary shaft")
    c = R_OHM * b + kt * kw
    j = (L_H * b / tau_ident_s - c) / (L_H / tau_ident_s**2 - R_OHM / tau_ident_s)
    gear = N_PLANETARY * N_HELICAL
    j_head_at_motor = j - (J_MOTOR_KG_M2 + J_PLANETARY_KG_M2 + J_HELICAL_KG_M2 / N_PLANETARY**2)
    return DriveParams(
        resistance_ohm=R_OHM,
        inductance_h=L_H,
        torque_constant_nm_per_a=kt,
        back_emf_constant_v_s_per_rad=kw,
        inertia_kg_m2=j,
        viscous_damping_nm_s_per_rad=b,
        gear_ratio=gear,
        supply_voltage_v=SUPPLY_VOLTAGE_V,
        head_inertia_fraction=j_head_at_motor / j,
    )


NOMINAL = derive_nominal()


def head_inertia_kg_m2(p: DriveParams = NOMINAL) -> float:
    """J_H at the head shaft: the reflected head share of J times N^2."""
    return p.head_inertia_fraction * p.inertia_kg_m2 * p.gear_ratio**2
