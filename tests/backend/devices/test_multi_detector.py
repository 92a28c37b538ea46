"""Several detectors over the wire (issue 13 item 1): the emulator serves links tx, det, det1, det2
on real ptys and TCP ports; the drivers tag every record with its detector; lockstep waits for
every detector's sim_sync, so a plan over the devices gives what it gives on the world; a lost
detector link is named."""

import asyncio
import contextlib
import math
import socket

import pytest

from api_schema import protocol as p
from backend.devices.executor import run_plan as run_on_devices
from backend.emulator.core import EmulatorCore
from backend.emulator.server import EmulatorServer
from backend.factory import open_devices
from backend.jobs.devices import DeviceNode
from backend.plans import messages as m
from backend.plans.world_executor import run_plan as run_on_world
from backend.wire.codec import Frame, FrameDecoder, encode_frame
from sim.optics import Detector
from sim.world import Placement, World
from tests.sim.test_world import make_tx

BEARINGS_RAD = (0.1, 0.3, -0.2)


def three_detector_world() -> World:
    world = World(make_tx(), detector_template=Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.0),
                  n_detectors=3)
    for i in (0, 1):  # detector 2 is placed over the protocol (sim_place on link det2)
        world.place_detector(Placement(10000.0 * math.cos(BEARINGS_RAD[i]), 10000.0 * math.sin(BEARINGS_RAD[i])),
                             index=i)
    return world


def two_sweeps():
    """Sweep across detector 0, then across detector 1; each WaitFor waits for that detector's exit."""
    out = []
    yield m.Laser(True)
    for i in (0, 1):
        yield m.MoveTo(BEARINGS_RAD[i] - 0.01)
        yield m.WaitFor(("move_done",), timeout_s=5.0)
        yield m.Sweep(0.02, BEARINGS_RAD[i] + 0.01)
        out.append((yield m.WaitFor(("exit",), timeout_s=3.0, detector=i)))
    return out


def summary(sweeps):
    return [[(e.kind, e.detector, round(e.t_detector_s, 6), round(e.h_mm, 6)) for e in s.events] for s in sweeps]


def _free_run(n: int) -> int:
    """A first port with the next ``n - 1`` free too (for the socket:// shorthand's PORT+1+i)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            base = s.getsockname()[1]
        if base + n < 65535:
            try:
                with contextlib.ExitStack() as stack:
                    for k in range(n):
                        stack.enter_context(socket.create_server(("127.0.0.1", base + k)))
                return base
            except OSError:
                continue
    raise RuntimeError("no run of free ports")


@contextlib.contextmanager
def served(world: World, where: str):
    """The emulator in lockstep on ptys or TCP; yields the device setting for the host."""
    server = EmulatorServer(EmulatorCore(world, lockstep=True), realtime=False)
    if where == "pty":
        paths = server.open_ptys()
        setting = ",".join(paths[link] for link in ("tx", "det", "det1", "det2")) + "#lockstep"
    else:
        ports = server.listen_tcp("127.0.0.1", _free_run(4))
        assert ports["det2"] == ports["tx"] + 3
        setting = f"socket://127.0.0.1:{ports['tx']}?detectors=3#lockstep"
    server.start()
    try:
        yield setting
    finally:
        server.close()


def test_the_core_names_each_detector_link_and_sender():
    core = EmulatorCore(three_detector_world(), lockstep=True)
    assert core.links == ("tx", "det", "det1", "det2")
    out = core.feed("det2", encode_frame(p.Hello(), 0, 0, "host"))
    (frame,) = FrameDecoder().feed(out["det2"])
    assert isinstance(frame, Frame) and frame.sender == "det2" and frame.msg.placed is False
    assert out["det"] == out["det1"] == out["tx"] == b""
    core.feed("det2", encode_frame(p.SimPlace(x_mm=0.0, y_mm=-10000.0), 1, 0, "host"))
    assert core.world.detectors[2].placement == Placement(0.0, -10000.0)
    out = core.feed("tx", encode_frame(p.SimAdvance(dt_s=0.01), 0, 0, "host"))
    for link in ("det", "det1", "det2"):  # every detector link gets its sim_sync
        assert [f.msg.type for f in FrameDecoder().feed(out[link])][-1] == "sim_sync"


@pytest.mark.parametrize("where", ["pty", "tcp"])
def test_three_detectors_over_real_links_equal_the_plan_on_the_world(where):
    expected = summary(run_on_world(three_detector_world(), two_sweeps()))
    assert [[(k, d) for k, d, *_ in s] for s in expected] == [[("entry", 0), ("exit", 0)],
                                                             [("entry", 1), ("exit", 1)]]

    async def main(setting):
        async with open_devices(setting, timeout_s=5.0) as devices:
            assert [d.name for d in devices.detectors] == ["det", "det1", "det2"]
            await devices.detectors[2].sim_place(0.0, -10000.0)
            statuses = [await d.get_status() for d in devices.detectors]
            got = await run_on_devices(devices.executor(), two_sweeps())
            return statuses, got

    with served(three_detector_world(), where) as setting:
        statuses, got = asyncio.run(main(setting))
    assert [s.placed for s in statuses] == [True, True, True]
    assert summary(got) == expected  # lockstep waited for every detector's frames


def test_stream_status_and_health_list_every_detector_and_name_a_lost_one():
    world = three_detector_world()
    docs = []

    async def main():
        devices = open_devices("sim#lockstep", world=world, timeout_s=5.0)
        await devices.connect()
        node = DeviceNode(devices, world, docs.append)
        try:
            await node.execute(m.Laser(True))
            await node.execute(m.MoveTo(BEARINGS_RAD[1]))
            await node.execute(m.Wait(1.0))
            status, health = node.status(), node.link_health()
            await devices.detectors[1].close()  # the link of detector 1 goes
            with pytest.raises(m.DeviceUnavailable) as lost:
                await node.execute(m.Wait(0.1))
            return status, health, node.link_health(), lost.value
        finally:
            await node.close()

    status, health, after, lost = asyncio.run(main())
    psd = [d for d in docs if d["type"] == "psd"]
    assert {d["detector"] for d in psd} == {0, 1}  # detector 2 stands nowhere: it sends no readings
    on = {d["detector"] for d in psd for h in d["h_mm"] if h is not None}
    assert on == {1}  # the head points at detector 1
    assert [d["name"] for d in status["detectors"]] == ["det", "det1", "det2"]
    assert [d["placed"] for d in status["detectors"]] == [True, True, False] and status["detector"]["placed"]
    assert [h["state"] for h in health["detectors"]] == ["connected"] * 3 and health["ok"]
    assert [h["state"] for h in after["detectors"]] == ["connected", "disconnected", "connected"]
    assert not after["ok"] and not after["connected"]
    assert lost.device == "detector 1 (det1)"


def test_operator_place_puts_the_named_detector():
    world = three_detector_world()

    class Operator:
        seed, placement_error_mm, yaw_error_rad = 0, 0.0, 0.0

    async def main():
        async with open_devices("sim#lockstep", world=world, timeout_s=5.0) as devices:
            node = DeviceNode(devices, world)
            await node.operator_place(2000.0, 3000.0, Operator(), point_index=7, detector=2)
            with pytest.raises(ValueError, match="detector 3: this device set has 3 detector"):
                await node.operator_place(0.0, 0.0, Operator(), point_index=8, detector=3)
            return node.detector_placements

    placements = asyncio.run(main())
    assert world.detectors[2].placement == Placement(2000.0, 3000.0, 0.0) == placements[2]
    assert world.detectors[0].placement.x_mm == pytest.approx(10000.0 * math.cos(BEARINGS_RAD[0]))


def test_the_lockstep_clock_waits_for_every_detectors_sim_sync():
    from backend.devices.clock import LockstepClock

    waited = []

    class Tx:
        async def sim_advance(self, dt_s):
            return 1.25

    class Det:
        def __init__(self, name):
            self.name = name

        async def wait_synced(self, t_us, timeout_s=None):
            waited.append((self.name, t_us))

    clock = LockstepClock()
    clock.attach(Tx(), Det("det"), Det("det1"), Det("det2"))
    asyncio.run(clock.sleep(0.5))
    assert waited == [("det", 1_250_000), ("det1", 1_250_000), ("det2", 1_250_000)] and clock.now() == 1.25


def test_the_served_simulator_has_sim_detectors_detectors(monkeypatch):
    from pydantic import ValidationError

    from backend.jobs.devices import open_node
    from backend.settings import Settings

    monkeypatch.setenv("LASERALIGN_SIM_DETECTORS", "4")
    settings = Settings(sim_realtime=False)
    assert settings.sim_detectors == 4 and Settings.model_fields["sim_detectors"].default == 1

    async def main():
        node = await open_node(settings, lambda doc: None)
        try:
            return node.world.n_detectors, node.link_health()
        finally:
            await node.close()

    n, health = asyncio.run(main())
    assert n == 4 and [h["name"] for h in health["detectors"]] == ["det", "det1", "det2", "det3"] and health["ok"]
    with pytest.raises(ValidationError, match="sim_detectors"):
        Settings(sim_detectors=9)


def test_faults_name_any_detector_and_a_plain_link_drop_cuts_every_link():
    from backend.emulator.faults import FaultPlan, parse_fault

    assert parse_fault("link-drop:at=1,for=2,device=detector1").links == ("det1",)
    assert parse_fault("reboot:at=1,device=detector7").links == ("det7",)
    assert parse_fault("link-drop:at=1,for=2,device=detector0").links == ("det",)
    plan = FaultPlan.parse(["link-drop:at=1,for=2"])
    assert all(plan.link_down(link, 1.5) for link in ("tx", "det", "det1", "det7"))
    assert not plan.link_down("det3", 3.5)
    one = FaultPlan.parse(["link-drop:at=1,for=2,device=detector2"])
    assert one.link_down("det2", 1.5) and not one.link_down("det", 1.5) and one.any_link_down(1.5)


def test_devices_built_with_one_detector_driver_as_before_still_work():
    from backend.devices.clock import RealTimeClock
    from backend.factory import Devices

    one = open_devices("loop://,loop://")
    devices = Devices(one.transmitter, one.detector, RealTimeClock(), "loop://,loop://")
    assert devices.detectors == [one.detector] and devices.detector is one.detector
