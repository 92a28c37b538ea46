"""The controller contract shared by the firmware twin, the plans and the benches.

A controller is a small stateful object run at the 500 Hz control rate (thesis §3.1):
``reset(theta_rad)`` with the measured angle before the first sample, then one
``update(ControlInput)`` per sample returning the voltage command, already limited to the
supply. Time is passed in (``ControlInput.t_s``); nothing here reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

from sim.params import CONTROL_PERIOD_S, NOMINAL

Mode = Literal["position", "velocity"]
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ControlInput:
    """One sample as the firmware sees it: measured angle and current, and the set-points."""

    t_s: float
    theta_rad: float  # encoder reading of the head angle
    current_a: float  # current-sensor reading
    theta_ref_rad: float
    omega_ref_rad_s: float = 0.0
    mode: Mode = "position"


@runtime_checkable
class Controller(Protocol):
    name: str

    def reset(self, theta_rad: float) -> None: ...

    def update(self, inp: ControlInput) -> float: ...


def shortest_path_error_rad(theta_ref_rad: float, theta_meas_rad: float) -> float:
    """Eq 4.21: atan2(sin(r - y), cos(r - y)), the signed shortest rotation in (-pi, pi].

    Computed as a remainder instead of atan2(sin, cos): identical in exact arithmetic, but it
    keeps full precision for tiny errors at large angles (sin/cos lose ~1e-16 * |r - y|).
    """
    d = math.fmod(theta_ref_rad - theta_meas_rad, TWO_PI)
    if d > math.pi:
        d -= TWO_PI
    elif d <= -math.pi:
        d += TWO_PI
    return d


def clamp(x: float, limit: float) -> float:
    """Symmetric saturation to +-limit (supply voltage, §4 'anti-windup and saturation')."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


def sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


DT_S = CONTROL_PERIOD_S
SUPPLY_V = NOMINAL.supply_voltage_v
