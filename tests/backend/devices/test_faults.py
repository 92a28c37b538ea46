"""The emulator's fault injection, exchange by exchange (core in lockstep: bytes in, bytes out)."""

import pytest

from api_schema import protocol as p
from backend.emulator.core import EmulatorCore
from backend.emulator.faults import FaultPlan, parse_fault
from backend.wire.codec import Frame, FrameDecoder, encode_frame
from tests.backend.devices.harness import make_world


def host(msg, seq):
    return encode_frame(msg, seq, 0, "host")


def decoded(data: bytes):
    return FrameDecoder().feed(data)


@pytest.mark.parametrize("text, match", [
    ("link-drop:at=1", "missing for"),
    ("reboot:at=x", "are numbers"),
    ("beam-block:at=1,for=2,device=detector", "unexpected 'device=detector'"),
    ("link-drop:at=1,for=1,device=laser", "transmitter or detector"),
    ("melt:at=1", "unknown fault 'melt'"),
    ("garble:rate=2", "rate within 0..1"),
])
def test_a_bad_fault_option_names_what_is_wrong_and_the_forms(text, match):
    with pytest.raises(ValueError, match=match) as err:
        parse_fault(text)
    assert str(err.value).startswith(f"--fault {text!r}: ")


def test_fault_options_parse_to_links_and_times():
    assert parse_fault("link-drop:at=2,for=0.5,device=detector").links == ("det",)
    assert parse_fault("link-drop:at=2,for=0.5").links == ("tx", "det")
    assert parse_fault("reboot:at=3").links == ("tx",)
    f = parse_fault("beam-block:at=1,for=2")
    assert (f.at_s, f.end_s) == (1.0, 3.0)


def test_a_dropped_link_takes_and_sends_nothing_until_the_drop_ends():
    core = EmulatorCore(make_world(), lockstep=True, faults=FaultPlan.parse(["link-drop:at=0.1,for=0.2"]))
    core.feed("tx", host(p.Telemetry(on=True), 0))
    out = core.feed("tx", host(p.SimAdvance(dt_s=0.15), 1))  # the drop starts during this advance
    assert out["tx"] == b"" and out["det"] == b""  # telemetry, the ack and sim_sync are lost
    assert core.link_down("tx") and core.needs_time()
    assert core.feed("tx", host(p.GetStatus(), 2)) == {"tx": b"", "det": b""}  # the host's bytes too
    core.advance(0.2)  # the server advances the world meanwhile
    assert not core.link_down("tx")
    answer = decoded(core.feed("tx", host(p.GetStatus(), 3))["tx"])
    assert isinstance(answer[0], Frame) and answer[0].msg.ack_seq == 3


def test_a_reboot_loses_the_state_restarts_numbering_and_announces_a_new_boot_id():
    core = EmulatorCore(make_world(), lockstep=True, faults=FaultPlan.parse(["reboot:at=0.1"]), boot_prefix="b")
    first = decoded(core.feed("tx", host(p.Hello(), 0))["tx"])[0]
    core.feed("tx", host(p.Telemetry(on=True), 1))
    core.feed("tx", host(p.Laser(on=True), 2))
    assert first.msg.boot_id == "b-tx-1"
    core.advance(0.2)  # reboot at 0.1; silent until 0.6
    assert core.world.tx.laser_on is False and core.world.tx.telemetry_on is False
    out = core.advance(0.5)["tx"]
    announce = [x for x in decoded(out) if isinstance(x, Frame)]
    assert [(f.seq, f.msg.type, f.msg.ack_seq, f.msg.boot_id) for f in announce] == [(0, "tx_status", None, "b-tx-2")]


def test_a_blocked_beam_keeps_light_off_the_psd():
    world = make_world()
    core = EmulatorCore(world, lockstep=True, faults=FaultPlan.parse(["beam-block:at=0.5,for=1"]))
    world.tx.set_laser(True)
    world.tx.move_to(0.1)  # the detector's bearing
    def readings(dt):
        return [x for f in decoded(core.advance(dt)["det"]) if isinstance(f, Frame) and f.msg.type == "psd"
                for x in f.msg.h_mm]
    before = readings(0.5)
    during = readings(1.0)
    after = readings(1.0)
    assert any(h is not None for h in before[-20:]) and all(h is None for h in during[60:])
    assert any(h is not None for h in after)


def test_garbling_corrupts_frames_at_the_given_rate():
    core = EmulatorCore(make_world(), lockstep=True, faults=FaultPlan.parse(["garble:rate=1"]))
    out = core.feed("tx", host(p.Hello(), 0))["tx"]
    assert [x.kind for x in decoded(out)] in (["bad_checksum"], ["malformed"])
    clean = EmulatorCore(make_world(), lockstep=True, faults=FaultPlan.parse(["garble:rate=0"]))
    assert isinstance(decoded(clean.feed("tx", host(p.Hello(), 0))["tx"])[0], Frame)
