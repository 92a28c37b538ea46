"""Firmware twins: what the transmitter's and the detector's microcontrollers do, as pure state
machines advanced by explicit time (thesis §5.3: a finite state machine runs the controller at
500 Hz). The serial emulator and the in-process transport wrap these; nothing here does I/O.

Transmitter modes: ``idle`` (0 V, brake by back-EMF), ``position`` (hold / move to theta_ref),
``velocity`` (constant-speed sweep towards an end angle, then hold it), ``e_stop`` (0 V, laser
off, latched until ``reset_fault``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

from sim.params import CONTROL_PERIOD_S
from sim.plant import Plant

SETTLE_BAND_RAD = 50e-6  # ±2 mm at 40 m (thesis RQ1)
SETTLE_SAMPLES = 10  # 20 ms inside the band counts as arrived
MODEL_CONTROLLERS = ("best",)  # control laws that take the drive's identified model (``model=``)
COMMISSIONING_SEED = 424_242


@lru_cache(maxsize=64)
def commissioning_model(rig):
    """The drive's model as its firmware keeps it in flash: the start-up identification
    (sim/control/identify.py, 3.2 s of plant time) run on a commissioning power-up of the same rig
    (its own noise seed), not on the simulator's parameters. Cached per rig (a frozen dataclass)."""
    from sim.control.identify import identify_drive

    return identify_drive(Plant(rig, seed=COMMISSIONING_SEED))


class Controller(Protocol):
    """The control law the firmware runs (sim.control implements it)."""

    name: str

    def reset(self, theta_rad: float) -> None: ...

    def update(self, inp) -> float: ...


@dataclass(frozen=True)
class ControlSample:
    """What the firmware hands the control law each period (sim.control.ControlInput-compatible)."""

    t_s: float
    theta_rad: float
    current_a: float
    theta_ref_rad: float
    omega_ref_rad_s: float = 0.0
    mode: str = "position"


@dataclass(frozen=True)
class TelemetrySample:
    t_s: float
    theta_rad: float
    theta_ref_rad: float
    voltage_v: float
    current_a: float
    mode: str


@dataclass(frozen=True)
class Notice:
    """An unsolicited message from the firmware: move_done, sweep_done, fault."""

    kind: str
    t_s: float
    theta_rad: float
    detail: str = ""


class FirmwareError(RuntimeError):
    """A command the firmware refuses (the driver reports it as a fault with this text)."""


@dataclass
class TransmitterTwin:
    """Transmitter firmware on a simulated drive. ``controllers`` maps a name to a factory."""

    plant: Plant
    controllers: dict
    controller_name: str
    laser_on: bool = False
    mode: str = "idle"
    theta_ref_rad: float = 0.0
    omega_ref_rad_s: float = 0.0
    sweep_end_rad: float | None = None
    fault: str | None = None
    telemetry_on: bool = False
    _controller: Controller | None = None
    _settled_count: int = 0
    _move_pending: bool = False
    _voltage_v: float = 0.0
    telemetry: list[TelemetrySample] = field(default_factory=list)
    notices: list[Notice] = field(default_factory=list)
    # the identified drive model the firmware hands ``MODEL_CONTROLLERS`` (issue 13: the ``best``
    # controller's landing law needs it); None with ``identify_at_power_up``: ``commissioning_model``
    drive_model: object | None = None
    identify_at_power_up: bool = True

    def __post_init__(self) -> None:
        if self.drive_model is None and self.identify_at_power_up:
            self.drive_model = commissioning_model(self.plant.rig)
        self.set_controller(self.controller_name)

    # ---- state -------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.plant.t_s

    @property
    def theta_rad(self) -> float:
        """The encoder reading (what the firmware knows)."""
        return self.plant.measure().theta_rad

    @property
    def moving(self) -> bool:
        return self.mode == "velocity" or (self.mode == "position" and self._move_pending)

    # ---- commands ------------------------------------------------------------------------
    def _check_not_stopped(self) -> None:
        if self.mode == "e_stop":
            raise FirmwareError("emergency stop is latched: send reset_fault first")

    def set_controller(self, name: str, **gains: float) -> None:
        self._check_not_stopped() if self._controller is not None else None
        if name not in self.controllers:
            raise FirmwareError(f"unknown controller {name!r}; known: {', '.join(sorted(self.controllers))}")
        if name in MODEL_CONTROLLERS and self.drive_model is not None and "model" not in gains:
            gains = {"model": self.drive_model, **gains}
        self._controller = self.controllers[name](**gains)
        self.controller_name = name
        self._controller.reset(self.plant.measure().theta_rad)

    def move_to(self, theta_rad: float) -> None:
        self._check_not_stopped()
        if not math.isfinite(theta_rad):
            raise FirmwareError("move_to: theta_rad must be finite")
        if self.mode != "position":
            self._controller.reset(self.plant.measure().theta_rad)
        self.mode, self.theta_ref_rad, self.omega_ref_rad_s = "position", float(theta_rad), 0.0
        self.sweep_end_rad = None
        self._move_pending, self._settled_count = True, 0

    def sweep(self, omega_rad_s: float, end_rad: float) -> None:
        """Constant-speed sweep from the present angle to ``end_rad`` (sign of omega must agree)."""
        self._check_not_stopped()
        theta = self.plant.measure().theta_rad
        if omega_rad_s == 0 or not math.isfinite(omega_rad_s) or not math.isfinite(end_rad):
            raise FirmwareError("sweep: omega_rad_s must be non-zero and finite, end_rad finite")
        if (end_rad - theta) * omega_rad_s <= 0:
            raise FirmwareError("sweep: end_rad lies behind the sweep direction")
        if self.mode == "idle":
            self._controller.reset(theta)
        self.theta_ref_rad = theta if self.mode != "position" else self.theta_ref_rad
        self.mode, self.omega_ref_rad_s, self.sweep_end_rad = "velocity", float(omega_rad_s), float(end_rad)
        self._move_pending = False

    def stop(self) -> None:
        """Hold the present angle (controlled stop)."""
        self._check_not_stopped()
        self.mode, self.omega_ref_rad_s, self.sweep_end_rad = "position", 0.0, None
        self.theta_ref_rad = self.plant.measure().theta_rad
        self._move_pending, self._settled_count = True, 0

    def e_stop(self) -> None:
        self.mode, self.laser_on, self.fault = "e_stop", False, "e_stop"
        self._move_pending = False
        self.notices.append(Notice("fault", self.t_s, self.plant.measure().theta_rad, "e_stop"))

    def reset_fault(self) -> None:
        self.fault = None
        if self.mode == "e_stop":
            self.mode = "idle"

    def set_laser(self, on: bool) -> None:
        if on:
            self._check_not_stopped()
        self.laser_on = bool(on)

    def set_idle(self) -> None:
        self._check_not_stopped()
        self.mode, self._move_pending = "idle", False

    def reboot(self, controller_name: str) -> None:
        """Power cycle: everything the firmware held in RAM is gone (mode idle, laser off, telemetry
        off, no fault, queued output dropped); the controller is the power-on one. The drive and
        its absolute encoder keep their physical state."""
        self.mode, self.laser_on, self.telemetry_on, self.fault = "idle", False, False, None
        self.omega_ref_rad_s, self.sweep_end_rad, self._move_pending, self._settled_count = 0.0, None, False, 0
        self.telemetry, self.notices = [], []
        self._controller = None
        self.set_controller(controller_name)
        self.theta_ref_rad = self.plant.measure().theta_rad

    # ---- the 500 Hz loop -------------------------------------------------------------------
    def tick(self) -> None:
        """One control period: sample, compute, apply (thesis §5.3 state machine)."""
        s = self.plant.measure()
        if self.mode in ("idle", "e_stop"):
            v = 0.0
        else:
            if self.mode == "velocity":
                self.theta_ref_rad += self.omega_ref_rad_s * CONTROL_PERIOD_S
                if (self.theta_ref_rad - self.sweep_end_rad) * self.omega_ref_rad_s >= 0:
                    self.theta_ref_rad, self.mode, self.omega_ref_rad_s = self.sweep_end_rad, "position", 0.0
                    self._move_pending, self._settled_count = True, 0
                    self.notices.append(Notice("sweep_done", s.t_s, s.theta_rad))
            v = float(self._controller.update(ControlSample(
                s.t_s, s.theta_rad, s.current_a, self.theta_ref_rad, self.omega_ref_rad_s, self.mode)))
            if self.mode == "position" and self._move_pending:
                err = math.atan2(math.sin(self.theta_ref_rad - s.theta_rad), math.cos(self.theta_ref_rad - s.theta_rad))
                self._settled_count = self._settled_count + 1 if abs(err) <= SETTLE_BAND_RAD else 0
                if self._settled_count >= SETTLE_SAMPLES:
                    self._move_pending = False
                    self.notices.append(Notice("move_done", s.t_s, s.theta_rad))
        self._voltage_v = v
        if self.telemetry_on:
            self.telemetry.append(TelemetrySample(s.t_s, s.theta_rad, self.theta_ref_rad, v, s.current_a, self.mode))
        self.plant.step(v)

    def drain(self) -> tuple[list[TelemetrySample], list[Notice]]:
        tel, nots = self.telemetry, self.notices
        self.telemetry, self.notices = [], []
        return tel, nots
