"""The shared simulated world: one transmitter twin, one detector, a surface, and an operator
who places the detector. The serial emulator and the in-process transport both drive this.

Frames: the floor (job) frame has x_mm, y_mm horizontal; the transmitter stands at
``tx_x_mm, tx_y_mm`` with its head angle 0 pointing along ``tx_heading_rad``. The optics
(sim/optics.py) work in the transmitter's frame: a detector at floor point P is at distance
L = |P - T| and bearing atan2(P - T) - heading.

Heights: the detector stands on the surface, so its PSD centre is at height(P) + mast above the
surface datum; the laser plane is at ``laser_height_mm`` above the datum at the transmitter.
The PSD's vertical reading v = (laser plane at P) - (PSD centre), so a higher surface reads a
lower v, and the measured height is -v up to a constant (``height_from_v_mm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim.firmware import Notice, TelemetrySample, TransmitterTwin
from sim.floor import Floor, FloorSim
from sim.optics import BeamEvent, Detector, DetectorSim, LaserParams, Modulation, PSDReading
from sim.params import CONTROL_PERIOD_S
from sim.plant import Plant
from sim.rig import reference_rig
from sim.surfaces import Surface

MAST_MM = 0.0  # PSD centre above the detector's foot; only a constant offset


@dataclass(frozen=True)
class Placement:
    """Where the (simulated) operator really put the detector."""

    x_mm: float
    y_mm: float
    yaw_rad: float = 0.0  # PSD face rotated away from tangential


@dataclass
class WorldOutput:
    telemetry: list[TelemetrySample] = field(default_factory=list)
    notices: list[Notice] = field(default_factory=list)
    events: list[BeamEvent] = field(default_factory=list)
    readings: list[PSDReading] = field(default_factory=list)


def height_from_v_mm(v_mm: float) -> float:
    """Surface height relative to the laser plane from the PSD's vertical reading."""
    return -v_mm - MAST_MM


class World:
    """Advance with ``advance(dt_s)``; nothing moves between calls (time is passed in)."""

    def __init__(self, tx: TransmitterTwin, detector_template: Detector | None = None,
                 surface: Surface | None = None, laser: LaserParams | None = None,
                 tx_x_mm: float = 0.0, tx_y_mm: float = 0.0, laser_height_mm: float = 0.0, seed: int = 0,
                 laser_drift_mm_per_s: float = 0.0, modulation: Modulation | None = None,
                 floor: Floor | None = None):
        self.tx = tx
        self.detector_template = detector_template or Detector(distance_m=10.0, bearing_rad=0.0)
        self.surface = surface or Surface(())
        self.laser = laser or LaserParams()
        self.tx_x_mm, self.tx_y_mm = tx_x_mm, tx_y_mm
        self.laser_height_mm = laser_height_mm
        self.laser_drift_mm_per_s = laser_drift_mm_per_s  # the laser plane rises linearly in time (thermal)
        self.modulation = modulation  # M1: the transmitter modulates the laser by head angle (§5.1)
        self.seed = seed
        # the floor's disturbances (sim/floor.py): one drift for the job, one process per placement
        self.floor_sim = FloorSim(floor, seed) if floor is not None and floor.parts else None
        self.placement: Placement | None = None
        self.detector: Detector | None = None
        self._detsim: DetectorSim | None = None
        self._placements = 0
        self.battery_pct = 100.0
        self.beam_blocked = False  # something (a person) stands in the beam: no light reaches the PSD
        self.beam_blocks: list[tuple[float, float]] = []  # (t_start_s, t_end_s): something stands in the beam

    # ---- geometry ------------------------------------------------------------------------
    def polar_of(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """(distance_m, bearing_rad in the head-angle frame) of a floor point."""
        dx, dy = x_mm - self.tx_x_mm, y_mm - self.tx_y_mm
        bearing = math.atan2(dy, dx) - self.laser.heading_rad
        return math.hypot(dx, dy) / 1000.0, math.atan2(math.sin(bearing), math.cos(bearing))

    def surface_height_mm(self, x_mm, y_mm):
        return self.surface.height_mm(x_mm, y_mm)

    # ---- the operator ----------------------------------------------------------------------
    def place_detector(self, placement: Placement) -> None:
        distance_m, bearing = self.polar_of(placement.x_mm, placement.y_mm)
        if distance_m < 0.1:
            raise ValueError("the detector cannot stand on the transmitter")
        h = float(self.surface.height_mm(placement.x_mm, placement.y_mm))
        # laser optics frame: transmitter heading 0, detector bearing relative to the head angle
        self.detector = replace(self.detector_template, distance_m=distance_m, bearing_rad=bearing,
                                yaw_rad=placement.yaw_rad,
                                centre_height_mm=h + MAST_MM - self.laser_height_mm)
        self._placements += 1
        self._detsim = DetectorSim(self.detector, replace(self.laser, heading_rad=0.0),
                                   seed=self.seed * 100003 + self._placements, modulation=self.modulation,
                                   disturbance=None if self.floor_sim is None
                                   else self.floor_sim.placement(distance_m, self._placements))
        self.placement = placement

    def bump_detector(self, dx_mm: float = 0.0, dy_mm: float = 0.0, dz_mm: float = 0.0) -> None:
        """Someone knocks the standing detector: it moves by (dx, dy) on the floor and its PSD
        centre by dz up, at once; the detector keeps running (its readings in flight stay)."""
        if self.placement is None or self._detsim is None:
            raise ValueError("no detector is placed")
        self.placement = replace(self.placement, x_mm=self.placement.x_mm + dx_mm, y_mm=self.placement.y_mm + dy_mm)
        distance_m, bearing = self.polar_of(self.placement.x_mm, self.placement.y_mm)
        self.detector = replace(self.detector, distance_m=distance_m, bearing_rad=bearing,
                                centre_height_mm=self.detector.centre_height_mm + dz_mm)
        self._detsim.detector = self.detector

    def remove_detector(self) -> None:
        self.placement = self.detector = self._detsim = None

    # ---- time ------------------------------------------------------------------------------
    def advance(self, dt_s: float) -> WorldOutput:
        n = int(round(dt_s / CONTROL_PERIOD_S))
        if n < 0:
            raise ValueError("time does not run backwards")
        t = np.empty(n)
        th = np.empty(n)
        for k in range(n):
            self.tx.tick()
            t[k] = self.tx.plant.t_s
            # with the laser off or the beam blocked nothing reaches the PSD: present it as pointing away
            lit = self.tx.laser_on and not self.beam_blocked and not any(a <= t[k] < b for a, b in self.beam_blocks)
            th[k] = self.tx.plant.theta_head_rad + (0.0 if lit else math.pi)
        out = WorldOutput()
        out.telemetry, out.notices = self.tx.drain()
        if self._detsim is not None and n > 0:
            det = self._detsim.step(t, th)
            out.events, out.readings = det.events, det.readings
            if self.laser_drift_mm_per_s:
                rate = self.laser_drift_mm_per_s
                out.readings = [replace(r, v_mm=r.v_mm + rate * r.t_sample_s) for r in out.readings]
        self.battery_pct = max(0.0, self.battery_pct - dt_s / 288.0)  # ~8 h per charge
        return out

    # ---- truth (sim only) ----------------------------------------------------------------------
    def truth(self) -> dict:
        d = {"tx_x_mm": self.tx_x_mm, "tx_y_mm": self.tx_y_mm, "tx_heading_rad": self.laser.heading_rad,
             "theta_head_rad": self.tx.plant.theta_head_rad, "surface": self.surface.to_dict()}
        if self.placement is not None:
            d.update(detector_x_mm=self.placement.x_mm, detector_y_mm=self.placement.y_mm,
                     detector_distance_m=self.detector.distance_m, detector_bearing_rad=self.detector.bearing_rad,
                     detector_height_mm=float(self.surface.height_mm(self.placement.x_mm, self.placement.y_mm)))
        return d


def default_controllers() -> dict:
    """Controller factories by name, from sim.control (the firmware's control laws)."""
    from sim import control

    return {name: (lambda name=name, **g: control.make_controller(name, **g)) for name in control.CONTROLLER_NAMES}


def make_world(seed: int = 0, rig=None, controllers: dict | None = None, controller: str = "best", **kw) -> World:
    plant = Plant(rig or reference_rig(), seed=seed)
    tx = TransmitterTwin(plant=plant, controllers=controllers or default_controllers(), controller_name=controller)
    return World(tx, seed=seed, **kw)
