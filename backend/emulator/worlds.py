"""The emulator's default simulated world: the reference rig, and the operator has placed the detector."""

from __future__ import annotations

import math

from sim.world import Placement, World, make_world

DEFAULT_DETECTOR_AT_MM = (10000.0 * math.cos(0.05), 10000.0 * math.sin(0.05))  # 10 m, bearing 0.05 rad


def sim_world(seed: int = 0, controller: str = "best", detector_at_mm=DEFAULT_DETECTOR_AT_MM) -> World:
    """The default world: the reference rig with ``controller``, the detector at ``detector_at_mm`` (None: none)."""
    world = make_world(seed, controller=controller)
    if detector_at_mm is not None:
        world.place_detector(Placement(*detector_at_mm))
    return world
