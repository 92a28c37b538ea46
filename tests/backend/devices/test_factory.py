"""The factory's settings, the serial transport over pyserial URLs, TCP, and real-time pacing."""

import asyncio

import pytest

from backend.devices.clock import LockstepClock, RealTimeClock
from backend.devices.link import DeviceDisconnected, DeviceRefused
from backend.devices.transport import InProcessTransport, SerialTransport, TransportClosed
from backend.emulator.core import EmulatorCore
from backend.emulator.server import EmulatorServer
from backend.factory import DeviceSetting, open_devices, parse_device_setting
from backend.plans import messages as m
from tests.backend.devices.harness import make_world


@pytest.mark.parametrize(("setting", "expected"), [
    ("sim", DeviceSetting("sim", False)),
    ("sim#lockstep", DeviceSetting("sim", True)),
    ("sim#inprocess", DeviceSetting("sim", False, on_loop=True)),
    ("/dev/ttyUSB0,/dev/ttyUSB1", DeviceSetting("serial", False, ("/dev/ttyUSB0", "/dev/ttyUSB1"))),
    ("socket://127.0.0.1:7000", DeviceSetting("serial", False, ("socket://127.0.0.1:7000",
                                                                "socket://127.0.0.1:7001"))),
    ("socket://h:1,socket://h:9#lockstep", DeviceSetting("serial", True, ("socket://h:1", "socket://h:9"))),
    ("/dev/pts/3, /dev/pts/4,/dev/pts/5", DeviceSetting("serial", False, ("/dev/pts/3", "/dev/pts/4", "/dev/pts/5"))),
    ("socket://127.0.0.1:7000?detectors=3#lockstep", DeviceSetting("serial", True, (
        "socket://127.0.0.1:7000", "socket://127.0.0.1:7001", "socket://127.0.0.1:7002", "socket://127.0.0.1:7003"))),
])
def test_device_settings_are_parsed(setting, expected):
    assert parse_device_setting(setting) == expected


@pytest.mark.parametrize("setting", ["/dev/ttyUSB0", "", "a,,c", "socket://host", ",".join("abcdefghij"),
                                     "socket://h:7000?detectors=9", "socket://h:7000?detectors=0",
                                     "socket://h:7000?dets=2"])
def test_a_setting_without_two_links_is_refused(setting):
    with pytest.raises(ValueError, match="device setting"):
        parse_device_setting(setting)


def test_three_links_give_a_transmitter_and_two_detectors():
    devices = open_devices("loop://,loop://,loop://")
    assert [d.name for d in devices.detectors] == ["det", "det1"] and devices.detector is devices.detectors[0]
    assert [d.index for d in devices.detectors] == [0, 1]
    assert devices.detectors[1].device_name == "detector 1 (det1)"


def test_the_factory_picks_transports_and_clock():
    sim = open_devices("sim#lockstep", world=make_world())
    serial = open_devices("loop://,loop://")
    assert isinstance(sim.transmitter.transport, InProcessTransport) and isinstance(sim.clock, LockstepClock)
    assert isinstance(serial.detector.transport, SerialTransport) and isinstance(serial.clock, RealTimeClock)
    assert serial.emulator is None


def test_serial_transport_moves_bytes_over_a_pyserial_url():
    async def main():
        t = SerialTransport("loop://")
        await t.open()
        await t.write(b"$LA,hello\r\n")
        got = b""
        while len(got) < 11:
            got += await t.read()
        await t.close()
        return got

    assert asyncio.run(main()) == b"$LA,hello\r\n"


def test_a_missing_serial_device_is_a_clear_error():
    async def main():
        await SerialTransport("/dev/does-not-exist").open()

    with pytest.raises(TransportClosed, match="cannot open /dev/does-not-exist"):
        asyncio.run(main())


def test_a_missing_device_fails_connect_with_a_device_error():
    async def main():
        await open_devices("/dev/does-not-exist-tx,/dev/does-not-exist-det").connect()

    with pytest.raises(DeviceDisconnected, match="transmitter: cannot open /dev/does-not-exist-tx"):
        asyncio.run(main())


def test_the_emulator_over_tcp_in_lockstep():
    runner = EmulatorServer(EmulatorCore(make_world(), lockstep=True), realtime=False)
    ports = runner.listen_tcp("127.0.0.1", 0)
    runner.start()

    async def main():
        setting = f"socket://127.0.0.1:{ports['tx']},socket://127.0.0.1:{ports['det']}#lockstep"
        async with open_devices(setting, timeout_s=5.0) as devices:
            await devices.transmitter.move_to(0.05)
            return await devices.executor().execute(m.WaitFor(("move_done",), timeout_s=5.0))

    try:
        got = asyncio.run(main())
    finally:
        runner.close()
    assert got.matched.kind == "move_done"


def test_real_time_in_process_simulator_paces_itself_and_refuses_sim_advance():
    async def main():
        async with open_devices("sim#inprocess", world=make_world(), timeout_s=5.0) as devices:
            await devices.transmitter.move_to(0.05)
            got = await devices.executor().execute(m.WaitFor(("move_done",), timeout_s=30.0))
            try:
                await devices.transmitter.sim_advance(0.01)
            except DeviceRefused as exc:
                refused = str(exc)
            return got, refused

    got, refused = asyncio.run(main())
    assert got.matched.kind == "move_done"
    assert "emulator runs in real time" in refused
