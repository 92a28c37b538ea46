"""The emulator's default simulated world: the reference rig, and the operator has placed the detectors."""

from __future__ import annotations

import math

from sim.world import Placement, World, make_world

DEFAULT_DISTANCE_MM = 10000.0
DEFAULT_DETECTOR_AT_MM = (DEFAULT_DISTANCE_MM * math.cos(0.05), DEFAULT_DISTANCE_MM * math.sin(0.05))  # 10 m, 0.05 rad


def default_detector_at_mm(index: int) -> tuple[float, float]:
    """Where the operator of the default world puts detector ``index``: 10 m out, detector 0 at
    bearing 0.05 rad, each further one an eighth of a turn (pi/4 rad) further on."""
    bearing_rad = 0.05 + index * math.pi / 4
    return DEFAULT_DISTANCE_MM * math.cos(bearing_rad), DEFAULT_DISTANCE_MM * math.sin(bearing_rad)


def sim_world(seed: int = 0, controller: str = "best", detector_at_mm=DEFAULT_DETECTOR_AT_MM,
              n_detectors: int = 1) -> World:
    """The default world: the reference rig with ``controller`` and ``n_detectors`` detector slots.

    ``detector_at_mm``: None (no detector placed), one (x_mm, y_mm) for detector 0 (the others at
    ``default_detector_at_mm``), or a list with one (x_mm, y_mm) or None per detector."""
    world = make_world(seed, controller=controller, n_detectors=n_detectors)
    if detector_at_mm is None:
        return world
    if len(detector_at_mm) == 2 and all(isinstance(v, int | float) for v in detector_at_mm):
        spots = [tuple(detector_at_mm)] + [default_detector_at_mm(i) for i in range(1, n_detectors)]
    else:
        spots = list(detector_at_mm)
        if len(spots) > n_detectors:
            raise ValueError(f"{len(spots)} detector positions for {n_detectors} detector(s)")
    for i, at in enumerate(spots):
        if at is not None:
            world.place_detector(Placement(*at), index=i)
    return world
