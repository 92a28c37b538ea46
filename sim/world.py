"""The shared simulated world: one transmitter twin, up to 8 detectors, a surface, and an operator
who places the detectors. The serial emulator and the in-process transport both drive this.

Several detectors (issue 13): the world has ``n_detectors`` slots (``World.detectors``); every
placed detector sees the same head-angle trajectory, each through its own seeded DetectorSim.
Slot 0 is the detector of the one-detector world, bit for bit (same seeds, same records);
``world.placement`` / ``world.detector`` mean slot 0. Records from slot i carry ``detector=i``.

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
MAX_DETECTORS = 8  # detector slots a world can have (as api_schema.live.MAX_DETECTORS; sim imports no api_schema)
_SLOT_FLOOR_INDEX = 1_000_000  # floor-process index offset per slot (slot 0: the placement count, as before)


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


@dataclass
class DetectorSlot:
    """One detector of the world: where it stands (None: not placed), its optics and simulator."""

    index: int
    placement: Placement | None = None
    detector: Detector | None = None
    sim: DetectorSim | None = None
    placements: int = 0  # how often this slot was placed (seeds each placement's streams)


def height_from_v_mm(v_mm: float) -> float:
    """Surface height relative to the laser plane from the PSD's vertical reading."""
    return -v_mm - MAST_MM


class World:
    """Advance with ``advance(dt_s)``; nothing moves between calls (time is passed in)."""

    def __init__(self, tx: TransmitterTwin, detector_template: Detector | None = None,
                 surface: Surface | None = None, laser: LaserParams | None = None,
                 tx_x_mm: float = 0.0, tx_y_mm: float = 0.0, laser_height_mm: float = 0.0, seed: int = 0,
                 laser_drift_mm_per_s: float = 0.0, modulation: Modulation | None = None,
                 floor: Floor | None = None, n_detectors: int = 1):
        if not 1 <= int(n_detectors) <= MAX_DETECTORS:
            raise ValueError(f"n_detectors must be 1..{MAX_DETECTORS}, got {n_detectors}")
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
        self.detectors = [DetectorSlot(i) for i in range(int(n_detectors))]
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

    @property
    def n_detectors(self) -> int:
        return len(self.detectors)

    # slot 0 under its one-detector names
    @property
    def placement(self) -> Placement | None:
        return self.detectors[0].placement

    @property
    def detector(self) -> Detector | None:
        return self.detectors[0].detector

    @property
    def _detsim(self) -> DetectorSim | None:
        return self.detectors[0].sim

    def _slot(self, index: int) -> DetectorSlot:
        if not isinstance(index, int) or not 0 <= index < len(self.detectors):
            raise ValueError(f"detector index {index!r}: this world has {len(self.detectors)} detector(s), "
                             f"0..{len(self.detectors) - 1}")
        return self.detectors[index]

    def _seed_of(self, slot: DetectorSlot):
        """Slot 0: the one-detector world's seed; slot i: its own stream (entropy [seed, 0xDE7, i])."""
        base = self.seed * 100003 + slot.placements
        return base if slot.index == 0 else [base, 0xDE7, slot.index]

    # ---- the operator ----------------------------------------------------------------------
    def place_detector(self, placement: Placement, index: int = 0) -> None:
        slot = self._slot(index)
        distance_m, bearing = self.polar_of(placement.x_mm, placement.y_mm)
        if distance_m < 0.1:
            raise ValueError("the detector cannot stand on the transmitter")
        h = float(self.surface.height_mm(placement.x_mm, placement.y_mm))
        # laser optics frame: transmitter heading 0, detector bearing relative to the head angle
        detector = replace(self.detector_template, distance_m=distance_m, bearing_rad=bearing,
                           yaw_rad=placement.yaw_rad, centre_height_mm=h + MAST_MM - self.laser_height_mm)
        slot.placements += 1
        floor_index = slot.placements + _SLOT_FLOOR_INDEX * slot.index
        slot.sim = DetectorSim(detector, replace(self.laser, heading_rad=0.0), seed=self._seed_of(slot),
                               modulation=self.modulation,
                               disturbance=None if self.floor_sim is None
                               else self.floor_sim.placement(distance_m, floor_index))
        slot.detector, slot.placement = detector, placement

    def bump_detector(self, dx_mm: float = 0.0, dy_mm: float = 0.0, dz_mm: float = 0.0, index: int = 0) -> None:
        """Someone knocks the standing detector (or turns a jack screw under its foot): it moves by
        (dx, dy) on the floor and its PSD centre by dz up, at once; the detector keeps running (its
        readings in flight stay)."""
        slot = self._slot(index)
        if slot.placement is None or slot.sim is None:
            raise ValueError(f"no detector is placed in slot {index}")
        slot.placement = replace(slot.placement, x_mm=slot.placement.x_mm + dx_mm,
                                 y_mm=slot.placement.y_mm + dy_mm)
        distance_m, bearing = self.polar_of(slot.placement.x_mm, slot.placement.y_mm)
        slot.detector = replace(slot.detector, distance_m=distance_m, bearing_rad=bearing,
                                centre_height_mm=slot.detector.centre_height_mm + dz_mm)
        slot.sim.detector = slot.detector

    def remove_detector(self, index: int = 0) -> None:
        slot = self._slot(index)
        slot.placement = slot.detector = slot.sim = None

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
        if n > 0:
            for slot in self.detectors:
                if slot.sim is None:
                    continue
                det = slot.sim.step(t, th)  # every detector sees the same head-angle trajectory
                events, readings = det.events, det.readings
                if slot.index:
                    events = [replace(e, detector=slot.index) for e in events]
                    readings = [replace(r, detector=slot.index) for r in readings]
                out.events += events
                out.readings += readings
            if self.n_detectors > 1:  # in the order they reach the host
                out.events.sort(key=lambda e: e.t_arrival_s)
                out.readings.sort(key=lambda r: r.t_arrival_s)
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
        d["detectors"] = [{"index": s.index, "x_mm": s.placement.x_mm, "y_mm": s.placement.y_mm,
                           "distance_m": s.detector.distance_m, "bearing_rad": s.detector.bearing_rad,
                           "height_mm": float(self.surface.height_mm(s.placement.x_mm, s.placement.y_mm)),
                           "centre_height_mm": s.detector.centre_height_mm}
                          for s in self.detectors if s.placement is not None]
        return d


def default_controllers() -> dict:
    """Controller factories by name, from sim.control (the firmware's control laws)."""
    from sim import control

    return {name: (lambda name=name, **g: control.make_controller(name, **g)) for name in control.CONTROLLER_NAMES}


def make_world(seed: int = 0, rig=None, controllers: dict | None = None, controller: str = "best", **kw) -> World:
    plant = Plant(rig or reference_rig(), seed=seed)
    tx = TransmitterTwin(plant=plant, controllers=controllers or default_controllers(), controller_name=controller)
    return World(tx, seed=seed, **kw)
