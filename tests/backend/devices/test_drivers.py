"""The driver contract: the same behaviour over the in-process simulator and over the pty emulator."""

import asyncio

import pytest

from api_schema import protocol as p
from backend.devices.detector import DetectorDriver
from backend.devices.link import DeviceRefused, DeviceTimeout
from backend.devices.transmitter import TransmitterDriver
from backend.plans import messages as m
from backend.wire.codec import crc16_ccitt_false, encode_frame
from tests.backend.devices.harness import DETECTOR_BEARING_RAD, TRANSPORTS, harness, make_world, silent_link

pytestmark = pytest.mark.parametrize("kind", TRANSPORTS)


def run(kind, body, **kw):
    async def main():
        async with harness(kind, **kw) as h:
            return await body(h)

    return asyncio.run(main())


def test_connect_reports_both_devices(kind):
    async def body(h):
        return h.tx.status, h.det.status

    tx, det = run(kind, body)
    assert tx.connected and tx.mode == "idle" and not tx.laser_on and tx.controller == "pd"
    assert det.connected and det.placed and det.battery_pct == 100.0
    assert tx.firmware.startswith("laseralign-emulator")


def test_move_to_is_acknowledged_and_move_done_arrives(kind):
    async def body(h):
        ex = h.devices.executor()
        await h.tx.move_to(0.2)
        got = await ex.execute(m.WaitFor(("move_done",), timeout_s=5.0))
        return got, h.tx.status

    got, status = run(kind, body)
    assert got.matched.kind == "move_done"
    assert got.matched.theta_rad == pytest.approx(0.2, abs=1e-4)
    assert not status.moving and status.mode == "position"


def test_sweep_across_the_detector_brings_entry_then_exit(kind):
    async def body(h):
        ex = h.devices.executor()
        await h.tx.set_laser(True)
        await h.tx.move_to(DETECTOR_BEARING_RAD - 0.01)
        await ex.execute(m.WaitFor(("move_done",), timeout_s=5.0))
        await h.tx.sweep(0.02, DETECTOR_BEARING_RAD + 0.01)
        got = await ex.execute(m.WaitFor(("exit",), timeout_s=5.0))
        return got

    got = run(kind, body)
    assert [e.kind for e in got.events] == ["entry", "exit"]
    entry, exit_ = got.events
    assert entry.t_detector_s < exit_.t_detector_s
    assert entry.t_detector_s < entry.t_arrival_s  # detection and radio latency
    assert abs(entry.h_mm) <= 10.0 and abs(exit_.h_mm) <= 10.0
    assert entry.t_true_s is None  # a detector cannot know the true crossing time
    assert got.readings and any(r.on for r in got.readings)


def test_laser_on_and_off_is_reflected_by_the_device(kind):
    async def body(h):
        await h.tx.set_laser(True)
        on = (h.tx.status.laser_on, (await h.tx.get_status()).laser_on)
        await h.tx.set_laser(False)
        off = (h.tx.status.laser_on, (await h.tx.get_status()).laser_on)
        return on, off

    assert run(kind, body) == ((True, True), (False, False))


def test_e_stop_latches_until_reset(kind):
    async def body(h):
        ex = h.devices.executor()
        await h.tx.set_laser(True)
        await h.tx.move_to(1.0)
        await ex.execute(m.Wait(0.05))
        await h.tx.e_stop()
        got = await ex.execute(m.Wait(0.01))
        status = await h.tx.get_status()
        with pytest.raises(DeviceRefused, match="emergency stop is latched"):
            await h.tx.move_to(0.0)
        with pytest.raises(DeviceRefused, match="emergency stop is latched"):
            await h.tx.set_laser(True)
        await h.tx.reset_fault()
        await h.tx.move_to(0.0)
        return got, status, h.tx.status

    got, latched, after = run(kind, body)
    assert [(n.kind, n.detail) for n in got.notices] == [("fault", "e_stop")]
    assert latched.mode == "e_stop" and not latched.laser_on and latched.fault == "e_stop"
    assert after.mode == "position" and after.fault is None


def test_refused_command_carries_the_firmware_reason(kind):
    async def body(h):
        with pytest.raises(DeviceRefused, match="transmitter refused sweep: .*behind the sweep direction"):
            await h.tx.sweep(0.5, -0.2)
        with pytest.raises(DeviceRefused, match="unknown controller 'mpc'"):
            await h.tx.set_controller("mpc")
        with pytest.raises(DeviceRefused, match="detector does not accept move_to"):
            await h.det.request(p.MoveTo(theta_rad=0.0))
        return await h.tx.get_status()

    assert run(kind, body).connected


def test_garbled_frames_from_the_device_do_not_kill_the_link(kind):
    good = encode_frame(p.Ack(ack_seq=0), 60000, 0, "tx")
    body_bad = b'LA,1,tx,60001,0,notice,{"kind":"move_done"}'
    garbage = [
        good.replace(b"ack_seq", b"ack_seX"),  # bad checksum
        b"\x00\x13 line noise ",  # noise
        b"$" + body_bad + f"*{crc16_ccitt_false(body_bad):04X}\r\n".encode(),  # bad payload
        good[:15],  # truncated by the next frame
    ]

    async def body(h):
        for chunk in garbage:
            h.inject("tx", chunk)
        status = await h.tx.get_status()
        await h.tx.get_status()  # any answer to a resent command has arrived by now
        return status, dict(h.tx.link_faults), h.tx.resends

    status, faults, resends = run(kind, body)
    assert status.connected
    # a command waiting while a frame is lost to noise is sent again; its second answer arrives late
    assert faults.pop("late_answer", 0) == resends <= 2
    assert faults == {"bad_checksum": 1, "noise": 1, "bad_payload": 1, "truncated": 1}


def test_telemetry_streams_500_hz_samples_when_asked(kind):
    async def body(h):
        ex = h.devices.executor()
        await h.tx.set_telemetry(True)
        await h.tx.move_to(0.1)
        got = await ex.execute(m.Wait(0.1))
        await h.tx.set_telemetry(False)
        quiet = await ex.execute(m.Wait(0.02))
        return got, quiet

    got, quiet = run(kind, body)
    assert len(got.telemetry) == 50
    assert [s.t_s for s in got.telemetry] == pytest.approx([0.002 * k for k in range(50)], abs=1e-6)
    assert {s.mode for s in got.telemetry} == {"position"}
    assert quiet.telemetry == []


def test_latency_statistics_are_kept_per_message_type(kind):
    async def body(h):
        ex = h.devices.executor()
        await h.tx.set_laser(True)
        await h.tx.move_to(DETECTOR_BEARING_RAD)
        await ex.execute(m.Wait(0.5))
        return h.tx.latency.summaries(), h.det.latency.summaries()

    tx, det = run(kind, body)
    assert tx["rtt:move_to"]["count"] == 1
    assert tx["rtt:sim_advance"]["count"] == 2  # the clock sync at connect (LockstepClock.sync), the wait
    assert det["psd_age"]["count"] > 0 and det["event_age:entry"]["count"] == 1
    assert set(det["event_age:entry"]) == {"count", "mean_s", "min_s", "p50_s", "p95_s", "max_s"}


def test_a_device_that_never_answers_times_out_with_a_clear_error(kind):
    async def main():
        for cls, name in ((TransmitterDriver, "transmitter"), (DetectorDriver, "detector")):
            with silent_link(kind) as transport:
                driver = cls(transport, now=lambda: 0.0, timeout_s=0.05)
                with pytest.raises(DeviceTimeout, match=f"{name} did not answer hello \\(seq 0\\) within 0.05 s"):
                    await driver.connect()
                assert not driver.connected

    asyncio.run(main())


def test_detector_not_placed_is_reported(kind):
    async def body(h):
        return h.det.status

    assert not run(kind, body, world=make_world(placed=False)).placed
