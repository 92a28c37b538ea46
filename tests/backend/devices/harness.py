"""Both simulated device paths, ready to drive: in-process transports, and the emulator on two ptys
(served by EmulatorServer on a thread, reached through pyserial). Lockstep, so runs are
deterministic and as fast as the simulation."""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass

from backend.emulator.core import EmulatorCore
from backend.emulator.server import EmulatorServer
from backend.factory import Devices, open_devices
from sim.firmware import TransmitterTwin
from sim.optics import Detector
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import Placement, World
from tests.sim.test_world import SimplePD

TRANSPORTS = ["inprocess", "pty"]
DETECTOR_BEARING_RAD = 0.1


def make_world(placed: bool = True) -> World:
    tx = TransmitterTwin(plant=Plant(reference_rig()), controllers={"pd": SimplePD}, controller_name="pd")
    world = World(tx, detector_template=Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.0))
    if placed:
        world.place_detector(Placement(x_mm=10000.0 * math.cos(DETECTOR_BEARING_RAD),
                                       y_mm=10000.0 * math.sin(DETECTOR_BEARING_RAD)))
    return world


@dataclass
class Harness:
    devices: Devices
    world: World
    inject: object  # inject(link, raw bytes): bytes "from the device", in order with its frames

    @property
    def tx(self):
        return self.devices.transmitter

    @property
    def det(self):
        return self.devices.detector


@contextlib.asynccontextmanager
async def harness(kind: str, world: World | None = None, timeout_s: float = 5.0):
    world = world or make_world()
    if kind == "inprocess":
        devices = open_devices("sim#lockstep", world=world, timeout_s=timeout_s)
        async with devices:
            yield Harness(devices, world, devices.emulator.inject)
        return
    runner = EmulatorServer(EmulatorCore(world, lockstep=True), realtime=False)
    paths = runner.open_ptys()
    runner.start()
    try:
        devices = open_devices(f"{paths['tx']},{paths['det']}#lockstep", timeout_s=timeout_s)
        async with devices:
            yield Harness(devices, world, lambda link, data: runner.inject(link, data, wait=True))
    finally:
        runner.close()


@contextlib.contextmanager
def silent_link(kind: str):
    """A link whose device never answers: (transport factory argument) -> yields a Transport."""
    from backend.devices.transport import InProcessTransport, SerialTransport

    if kind == "inprocess":
        yield InProcessTransport("silent", sink=lambda data: None)
        return
    master, slave = os.openpty()
    try:
        yield SerialTransport(os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)
