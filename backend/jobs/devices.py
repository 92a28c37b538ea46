"""What the job runner and the routes see of one device set (a transmitter and its detectors): plan
messages carried out over the drivers (backend/devices), the safe state, status, the live telemetry
stream; and, on the simulator, the world behind the emulator (truth) and the simulated operator's hands.

The choice sim / serial is made once, in ``backend.factory.open_devices``; here the
device setting is only completed: with ``sim_realtime`` off the simulator runs in lockstep (as
fast as possible) and the world gets the service's surface, pose, detector and its
``sim_detectors`` detector slots.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from backend.devices.link import DeviceDisconnected, DeviceError, DeviceTimeout
from backend.factory import open_devices, parse_device_setting
from backend.plans import messages as m
from backend.settings import Settings
from sim.floor import floor_preset
from sim.optics import Detector, LaserParams
from sim.surfaces import random_surface
from sim.world import Placement, World, make_world


def build_world(settings: Settings) -> World:
    """The simulated floor: reference rig, `best` controller, seeded surface, thesis detector, and
    the floor's disturbances (``sim_floor`` preset, sim/floor.py)."""
    surface = random_surface(settings.sim_seed, kind=settings.sim_surface_kind, size_mm=settings.sim_surface_size_mm,
                             amplitude_mm=settings.sim_surface_amplitude_mm)
    detector = Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.010)
    return make_world(seed=settings.sim_seed, controller="best", detector_template=detector, surface=surface,
                      laser=LaserParams(heading_rad=settings.sim_tx_heading_rad), tx_x_mm=settings.sim_tx_x_mm,
                      tx_y_mm=settings.sim_tx_y_mm, floor=floor_preset(settings.sim_floor),
                      n_detectors=settings.sim_detectors)


def world_from_sim_settings(**sim_settings) -> World:
    """``build_world`` from the ``sim_*`` settings alone: what the simulator's own process is given
    (backend/factory/sim_process.py), so it simulates the floor the service was configured with."""
    return build_world(Settings(**sim_settings))


def device_setting(settings: Settings, device: str | None = None) -> str:
    text = (device or settings.device).strip()
    if text in ("sim", "sim#inprocess") and not settings.sim_realtime:
        return "sim#lockstep"
    return text


def simulated_placement(x_mm: float, y_mm: float, operator, point_index: int) -> Placement:
    """Where the simulated operator's hands put the detector: near the planned point, uniform in
    a disc of the job's placement error, yawed a little; seeded by the point."""
    rng = np.random.default_rng([operator.seed, point_index])
    r = operator.placement_error_mm * math.sqrt(rng.random())
    a = 2 * math.pi * rng.random()
    yaw = operator.yaw_error_rad * (2 * rng.random() - 1)
    return Placement(x_mm + r * math.cos(a), y_mm + r * math.sin(a), yaw)


class SimulatedOperator:
    """Places a detector (``detector``: its index, default 0) in a world directly and remembers where it
    really stood, by point."""

    def __init__(self, world: World):
        self.world = world
        self.placements: dict[int, Placement] = {}

    def place(self, x_mm: float, y_mm: float, operator, point_index: int, detector: int = 0) -> Placement:
        placement = simulated_placement(x_mm, y_mm, operator, point_index)
        self.world.place_detector(placement, index=detector)
        self.placements[point_index] = placement
        return placement


class DeviceNode:
    def __init__(self, devices, world: World | None, publish=lambda doc: None):
        self.devices = devices
        self.world = world
        self.publish = publish
        self.executor = devices.executor()
        self.placements: dict[int, Placement] = {}  # sim: where the detector really stood, by point
        self.detector_placements: dict[int, Placement] = {}  # sim: where each detector stands now, by index

    @property
    def detectors(self) -> list:
        return self.devices.detectors

    async def execute(self, msg):
        answer = await self.executor.execute(msg)
        if isinstance(answer, m.Arrivals) and answer.telemetry:
            tel = answer.telemetry
            self.publish({"type": "telemetry", "t_s": [s.t_s for s in tel],
                          "t_device_s": [s.t_device_s for s in tel], "theta_rad": [s.theta_rad for s in tel],
                          "theta_ref_rad": [s.theta_ref_rad for s in tel], "voltage_v": [s.voltage_v for s in tel],
                          "current_a": [s.current_a for s in tel]})
        if isinstance(answer, m.Arrivals) and answer.readings:
            for index in sorted({r.detector for r in answer.readings}):  # one document per detector
                rd = [r for r in answer.readings if r.detector == index]
                self.publish({"type": "psd", "detector": index, "t_sample_s": [r.t_sample_s for r in rd],
                              "h_mm": [r.h_mm if r.on else None for r in rd],
                              "v_mm": [r.v_mm if r.on else None for r in rd]})
        return answer

    async def safe_state(self) -> None:
        tx = self.devices.transmitter
        if tx.connected and tx.status.mode != "e_stop":
            try:
                await tx.set_laser(False)
                await tx.stop()
            except DeviceError:  # the link went meanwhile; the executor restores it on reconnect
                pass

    # ---- lost links: the job runner's suspension goes through the executor ---------------------
    async def wait_ready(self, deadline_mono: float, cancelled=lambda: False) -> bool:
        return await self.executor.wait_ready(deadline_mono, cancelled)

    async def restore(self) -> dict:
        return await self.executor.restore()

    def link_health(self) -> dict:
        """Per device link: connected, state (connected/reconnecting/stalled/disconnected), since, reason.
        ``detectors``: every detector's link in index order (``detector`` is detector 0's)."""
        tx = self.devices.transmitter.health()
        dets = [{**d.health(), "name": d.name, "label": d.device_name} for d in self.detectors]
        links = [tx, *dets]
        return {"connected": all(h["connected"] for h in links), "ok": all(h["state"] == "connected" for h in links),
                "transmitter": tx, "detector": dets[0], "detectors": dets}

    @property
    def simulated(self) -> bool:
        """The far end is the simulator (known once the detector has answered hello)."""
        return self.devices.detector.simulated

    def now_s(self) -> float:
        """The executor's clock (the job clock: simulated time in lockstep)."""
        return self.executor.clock.now()

    async def operator_place(self, x_mm: float, y_mm: float, operator, point_index: int, detector: int = 0) -> None:
        """Simulator only: the simulated operator's hands put detector ``detector`` (over the protocol too)."""
        if not 0 <= detector < len(self.detectors):
            raise ValueError(f"detector {detector}: this device set has {len(self.detectors)} detector(s), "
                             f"0..{len(self.detectors) - 1}")
        placement = simulated_placement(x_mm, y_mm, operator, point_index)
        try:
            await self.detectors[detector].sim_place(placement.x_mm, placement.y_mm, placement.yaw_rad)
        except (DeviceDisconnected, DeviceTimeout) as exc:
            raise self.executor._as_condition(exc) from exc
        self.placements[point_index] = placement
        self.detector_placements[detector] = placement

    def status(self) -> dict:
        """A flat summary (what the console and the 3D view show) plus every driver's details:
        ``detector`` is detector 0's, ``detectors`` lists each (index, name, link, status, latency)."""
        tx, det = self.devices.transmitter.status, self.devices.detector.status
        dets = [(d, d.status) for d in self.detectors]
        return {"kind": "sim" if self.simulated else "serial", "device": self.devices.description,
                "simulated": self.simulated, "connected": tx.connected and all(s.connected for _, s in dets),
                "laser_on": tx.laser_on, "mode": tx.mode, "theta_rad": tx.theta_rad, "controller": tx.controller,
                "fault": tx.fault or next((s.fault for _, s in dets if s.fault), None),
                "detector_placed": det.placed, "battery_pct": det.battery_pct,
                "transmitter": asdict(tx), "detector": asdict(det),
                "detectors": [{"index": d.index, "name": d.name, "label": d.device_name, "link": d.transport.name,
                               **asdict(s), "latency_ms": d.latency.summaries()} for d, s in dets],
                "latency_ms": self.devices.transmitter.latency.summaries() | self.devices.detector.latency.summaries()}

    async def close(self) -> None:
        await self.devices.close()


SimDeviceNode = DeviceNode  # the far end is the simulator when ``simulated`` (kept for older imports)


async def open_node(settings: Settings, publish, device: str | None = None, keep_trying: bool = False) -> DeviceNode:
    """Build and connect one device pair. ``keep_trying`` (the service's start-up): a device that
    is not there yet gives a node whose links keep reconnecting in the background (health
    degraded) instead of an error; a malformed setting is always an error (ValueError)."""
    setting = device_setting(settings, device)
    cfg = parse_device_setting(setting)
    world = build_world(settings) if cfg.kind == "sim" and cfg.in_process else None
    sim_settings = settings.model_dump(mode="json", include={k for k in Settings.model_fields if k.startswith("sim_")})
    devices = open_devices(setting, world=world, seed=settings.sim_seed, sim_detectors=settings.sim_detectors,
                           world_builder=(f"{__name__}:world_from_sim_settings", sim_settings))
    devices.transmitter.telemetry_wanted = True  # switched on in every session (_after_connect)
    await devices.connect(keep_trying=keep_trying)
    return DeviceNode(devices, devices.world, publish)


async def service_devices(settings: Settings, publish) -> dict:
    return {"default": await open_node(settings, publish, keep_trying=True)}
