"""The simulated default device for the service: a world with the reference rig, the `best`
controller, a seeded synthetic surface, and the thesis's detector."""

from __future__ import annotations

from backend.jobs.sim_executor import SimWorldExecutor
from backend.settings import Settings
from sim.optics import Detector, LaserParams
from sim.surfaces import random_surface
from sim.world import make_world


def build_world(settings: Settings):
    surface = random_surface(settings.sim_seed, kind=settings.sim_surface_kind, size_mm=settings.sim_surface_size_mm,
                             amplitude_mm=settings.sim_surface_amplitude_mm)
    detector = Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.010)
    world = make_world(seed=settings.sim_seed, controller="best", detector_template=detector, surface=surface,
                       laser=LaserParams(heading_rad=settings.sim_tx_heading_rad), tx_x_mm=settings.sim_tx_x_mm,
                       tx_y_mm=settings.sim_tx_y_mm)
    world.tx.telemetry_on = True
    return world


async def sim_devices(settings: Settings, publish) -> dict:
    world = build_world(settings)
    return {"default": SimWorldExecutor(world, realtime=settings.sim_realtime, publish=publish)}
