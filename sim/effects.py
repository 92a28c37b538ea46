"""Catalog of unmodelled effects: each a small parameterized model that can be switched on alone.

The names are a contract (used by the diagnosis tool and its users):
``coulomb_friction``, ``stribeck_friction``, ``viscous_mismatch``, ``backlash``,
``input_deadzone``, ``input_saturation``, ``input_delay``, ``encoder_quantization``,
``cogging_torque``, ``inertia_mismatch``, ``current_sensor_offset``, plus
``current_sensor_noise`` and ``back_emf_ripple`` (thesis §4.2.7).

Torques are at the motor shaft, angles of the backlash at the head. A ``Rig`` is a
``DriveParams`` plus a tuple of effects; ``Rig.config_vector()`` flattens it for the
compiled kernel (sim/kernel.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import ClassVar

import numpy as np

from sim import kernel as K
from sim.params import NOMINAL, DriveParams


@dataclass(frozen=True)
class Effect:
    name: ClassVar[str] = ""

    def apply(self, cfg: np.ndarray, drive: DriveParams) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def params(self) -> dict[str, float | str]:
        """The effect's parameters by name (the class-level ``name`` is not one of them)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class CoulombFriction(Effect):
    """Constant dry friction, static level = kinetic level (thesis §3.2 'linear friction model')."""

    name: ClassVar[str] = "coulomb_friction"
    torque_nm: float = 3.0e-4

    def apply(self, cfg, drive):
        cfg[K.C_FRIC_COULOMB] += self.torque_nm


@dataclass(frozen=True)
class StribeckFriction(Effect):
    """Eq 4.16: (f_k + (f_max - f_k) exp(-(w/w_s)^2) + m_v |w|) sgn(w), with stiction.

    At standstill the friction holds any drive torque up to f_max; the body moves only
    once the drive exceeds it (Fig 4.11).
    """

    name: ClassVar[str] = "stribeck_friction"
    coulomb_nm: float = 2.6e-4
    static_nm: float = 1.46e-3
    stribeck_velocity_rad_s: float = 60.0
    viscous_nm_s_per_rad: float = 0.0

    def apply(self, cfg, drive):
        cfg[K.C_FRIC_STR_K] += self.coulomb_nm
        cfg[K.C_FRIC_STR_S] += self.static_nm
        cfg[K.C_FRIC_STR_WS] = self.stribeck_velocity_rad_s
        cfg[K.C_FRIC_MV] += self.viscous_nm_s_per_rad


@dataclass(frozen=True)
class ViscousMismatch(Effect):
    """True viscous damping = scale x nominal (the model's b is wrong)."""

    name: ClassVar[str] = "viscous_mismatch"
    scale: float = 1.5

    def apply(self, cfg, drive):
        cfg[K.C_B] *= self.scale


@dataclass(frozen=True)
class InertiaMismatch(Effect):
    """True inertia = scale x nominal."""

    name: ClassVar[str] = "inertia_mismatch"
    scale: float = 1.5

    def apply(self, cfg, drive):
        cfg[K.C_J] *= self.scale


@dataclass(frozen=True)
class Backlash(Effect):
    """Play between motor and head, total width at the head. The head side (a share of the
    inertia, ``head_inertia_fraction``; 0 means the drive's ``Drive.head_inertia_fraction``)
    coasts across the gap with its own share of the viscous damping (``head_damping_fraction``)
    and meets the motor side in an inelastic, momentum-conserving contact.

    ``sensor`` says which side of the play the angle sensor reads: ``"motor"`` (the default, the
    rig's encoder on the motor shaft: the play shows only through the head's inertia) or
    ``"head"`` (an output-side encoder: the play shows as lost motion at each reversal). An
    ``encoder_quantization`` effect applied after it sets the location again."""

    name: ClassVar[str] = "backlash"
    width_head_rad: float = 2.0e-3
    head_damping_fraction: float = 0.1
    head_inertia_fraction: float = 0.0
    sensor: str = "motor"

    def apply(self, cfg, drive):
        if self.sensor not in ("motor", "head"):
            raise ValueError(f"backlash sensor must be 'motor' or 'head', not {self.sensor!r}")
        if not 0.0 <= self.head_inertia_fraction < 1.0:
            raise ValueError(f"head_inertia_fraction must be in [0, 1), not {self.head_inertia_fraction!r}")
        cfg[K.C_BACKLASH] = self.width_head_rad * drive.gear_ratio
        cfg[K.C_BL_BFRAC] = self.head_damping_fraction
        if self.head_inertia_fraction > 0.0:
            cfg[K.C_JL_FRAC] = self.head_inertia_fraction
        if self.sensor == "head":
            cfg[K.C_ENC_AT_HEAD] = 1.0


@dataclass(frozen=True)
class InputDeadzone(Effect):
    """Driver dead zone: |V| < v gives 0 V, above it the output is V - sgn(V) v."""

    name: ClassVar[str] = "input_deadzone"
    voltage_v: float = 0.3

    def apply(self, cfg, drive):
        cfg[K.C_DEADZONE] = self.voltage_v


@dataclass(frozen=True)
class InputSaturation(Effect):
    """Supply voltage: the H-bridge cannot apply more than +-limit."""

    name: ClassVar[str] = "input_saturation"
    limit_v: float = 6.0

    def apply(self, cfg, drive):
        cfg[K.C_SAT] = self.limit_v


@dataclass(frozen=True)
class InputDelay(Effect):
    """Transport delay between the command and the motor terminals, resolved to one substep."""

    name: ClassVar[str] = "input_delay"
    delay_s: float = 0.004

    def apply(self, cfg, drive):
        cfg[K.C_DELAY_S] = self.delay_s


@dataclass(frozen=True)
class EncoderQuantization(Effect):
    """Incremental encoder: reading = floor(angle / quantum) * quantum at the shaft it sits on."""

    name: ClassVar[str] = "encoder_quantization"
    counts_per_rev: int = 4096
    location: str = "motor"

    def apply(self, cfg, drive):
        if self.location not in ("motor", "head"):
            raise ValueError(f"encoder location must be 'motor' or 'head', not {self.location!r}")
        cfg[K.C_ENC_COUNTS] = float(self.counts_per_rev)
        cfg[K.C_ENC_AT_HEAD] = 1.0 if self.location == "head" else 0.0

    def head_resolution_rad(self, drive: DriveParams = NOMINAL) -> float:
        q = 2 * math.pi / self.counts_per_rev
        return q / drive.gear_ratio if self.location == "motor" else q


@dataclass(frozen=True)
class CoggingTorque(Effect):
    """Detent torque amplitude * sin(periods * theta_motor + phase)."""

    name: ClassVar[str] = "cogging_torque"
    amplitude_nm: float = 1.0e-4
    periods_per_rev: int = 6
    phase_rad: float = 0.0

    def apply(self, cfg, drive):
        cfg[K.C_COG_AMP] = self.amplitude_nm
        cfg[K.C_COG_PER] = float(self.periods_per_rev)
        cfg[K.C_COG_PHASE] = self.phase_rad


@dataclass(frozen=True)
class CurrentSensorOffset(Effect):
    name: ClassVar[str] = "current_sensor_offset"
    offset_a: float = 0.02

    def apply(self, cfg, drive):
        cfg[K.C_CUR_OFFSET] = self.offset_a


@dataclass(frozen=True)
class CurrentSensorNoise(Effect):
    """White Gaussian noise on each 500 Hz current sample (Fig 4.15)."""

    name: ClassVar[str] = "current_sensor_noise"
    std_a: float = 0.01

    def apply(self, cfg, drive):
        cfg[K.C_CUR_NOISE] = self.std_a


@dataclass(frozen=True)
class BackEmfRipple(Effect):
    """Commutation ripple of a brushed motor (§4.2.7): e = K_w w (1 + r sin(segments * theta_motor))."""

    name: ClassVar[str] = "back_emf_ripple"
    relative_amplitude: float = 0.05
    segments: int = 14

    def apply(self, cfg, drive):
        cfg[K.C_RIPPLE] = self.relative_amplitude
        cfg[K.C_RIPPLE_SEG] = float(self.segments)


EFFECT_TYPES: dict[str, type[Effect]] = {
    cls.name: cls
    for cls in (
        CoulombFriction, StribeckFriction, ViscousMismatch, Backlash, InputDeadzone, InputSaturation,
        InputDelay, EncoderQuantization, CoggingTorque, InertiaMismatch, CurrentSensorOffset,
        CurrentSensorNoise, BackEmfRipple,
    )
}

# The catalog the diagnosis ranks (issue contract); the two sensor-noise-like effects are extra.
CATALOG: tuple[str, ...] = (
    "coulomb_friction", "stribeck_friction", "viscous_mismatch", "backlash", "input_deadzone",
    "input_saturation", "input_delay", "encoder_quantization", "cogging_torque", "inertia_mismatch",
    "current_sensor_offset",
)


def make_effect(name: str, **params) -> Effect:
    try:
        cls = EFFECT_TYPES[name]
    except KeyError:
        raise ValueError(f"unknown effect {name!r}; known: {', '.join(EFFECT_TYPES)}") from None
    return cls(**params)


@dataclass(frozen=True)
class Rig:
    """A drive plus the effects switched on. ``substeps`` integration steps per 2 ms period."""

    drive: DriveParams = NOMINAL
    effects: tuple[Effect, ...] = field(default_factory=tuple)
    substeps: int = 8

    def __post_init__(self):
        names = [e.name for e in self.effects]
        if len(names) != len(set(names)):
            raise ValueError(f"an effect is listed twice: {names}")
        if self.substeps < 1:
            raise ValueError("substeps must be >= 1")

    def with_effects(self, *effects: Effect) -> Rig:
        new = {e.name: e for e in self.effects}
        new.update({e.name: e for e in effects})
        return replace(self, effects=tuple(new.values()))

    def without(self, *names: str) -> Rig:
        return replace(self, effects=tuple(e for e in self.effects if e.name not in names))

    def effect(self, name: str) -> Effect | None:
        return next((e for e in self.effects if e.name == name), None)

    @property
    def effect_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.effects)

    def config_vector(self, dt_s: float) -> np.ndarray:
        d = self.drive
        cfg = np.zeros(K.N_CFG)
        cfg[K.C_R] = d.resistance_ohm
        cfg[K.C_L] = d.inductance_h
        cfg[K.C_KT] = d.torque_constant_nm_per_a
        cfg[K.C_KE] = d.back_emf_constant_v_s_per_rad
        cfg[K.C_J] = d.inertia_kg_m2
        cfg[K.C_B] = d.viscous_damping_nm_s_per_rad
        cfg[K.C_N] = d.gear_ratio
        cfg[K.C_NSUB] = float(self.substeps)
        cfg[K.C_DT] = dt_s
        cfg[K.C_SAT] = math.inf
        cfg[K.C_FRIC_STR_WS] = 1.0
        cfg[K.C_JL_FRAC] = d.head_inertia_fraction
        for e in self.effects:
            e.apply(cfg, d)
        return cfg
