"""The reference rig: the default combination of effects, chosen to reproduce the thesis's
observations of the real transmitter (docs/reference-rig.md has the figures it matches).

* Fig 4.11 (duty cycle ramped from 0 %): no motion from standstill until ~1.95 V; the
  torque keeps rising meanwhile  ->  static friction 1.95 V * K_T / R_a at the motor shaft.
* Fig 3.5c (steady speed against voltage, steps of 0.1 V): linear from 0.8 V upwards,
  non-linear below  ->  Stribeck curve (eq 4.16) with a kinetic level of 0.25 V * K_T / R_a
  and a Stribeck velocity of 85 rad/s at the motor (0.29 rad/s at the head): steady speed
  within 2 % of the line for V >= 0.8 V, stall below ~0.7 V.
* Fig 4.15/4.16 (current fluctuations from the back-EMF): commutation ripple 5 % with
  14 ripples per motor turn plus 8 mA white noise on the 500 Hz current samples and a
  5 mA sensor offset.
* Supply: 6 V (not in the thesis; docs/thesis-errata.md).
* Encoder: 4096 counts per motor turn (1024-line quadrature on the motor shaft), i.e.
  2*pi/(4096*296.96) = 5.17 urad at the head = 0.21 mm at 40 m.
"""

from __future__ import annotations

from sim.effects import (
    BackEmfRipple,
    CurrentSensorNoise,
    CurrentSensorOffset,
    EncoderQuantization,
    InputSaturation,
    Rig,
    StribeckFriction,
)
from sim.params import NOMINAL, DriveParams

BREAKAWAY_VOLTAGE_V = 1.95  # Fig 4.11
KINETIC_FRICTION_VOLTAGE_V = 0.25
STRIBECK_VELOCITY_MOTOR_RAD_S = 85.0
ENCODER_COUNTS_PER_MOTOR_REV = 4096


def volts_to_motor_torque_nm(voltage_v: float, drive: DriveParams = NOMINAL) -> float:
    """Stall torque a standstill voltage produces: K_T V / R_a (eq 4.19-4.20 inverted)."""
    return voltage_v * drive.torque_constant_nm_per_a / drive.resistance_ohm


def reference_friction(drive: DriveParams = NOMINAL) -> StribeckFriction:
    return StribeckFriction(
        coulomb_nm=volts_to_motor_torque_nm(KINETIC_FRICTION_VOLTAGE_V, drive),
        static_nm=volts_to_motor_torque_nm(BREAKAWAY_VOLTAGE_V, drive),
        stribeck_velocity_rad_s=STRIBECK_VELOCITY_MOTOR_RAD_S,
    )


def reference_encoder() -> EncoderQuantization:
    return EncoderQuantization(counts_per_rev=ENCODER_COUNTS_PER_MOTOR_REV, location="motor")


def reference_rig(drive: DriveParams = NOMINAL, substeps: int = 8) -> Rig:
    """The default simulated transmitter: every effect the thesis's hardware showed."""
    return Rig(
        drive=drive,
        effects=(
            reference_friction(drive),
            InputSaturation(limit_v=drive.supply_voltage_v),
            reference_encoder(),
            CurrentSensorNoise(std_a=0.008),
            CurrentSensorOffset(offset_a=0.005),
            BackEmfRipple(relative_amplitude=0.05, segments=14),
        ),
        substeps=substeps,
    )
