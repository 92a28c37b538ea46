"""The emulator core, exchange by exchange and byte for byte (host bytes in, device bytes out)."""

import pytest

from api_schema import protocol as p
from backend.emulator.core import EmulatorCore
from backend.wire.codec import Frame, FrameDecoder, crc16_ccitt_false, encode_frame
from tests.backend.devices.harness import make_world


def host(msg, seq):
    return encode_frame(msg, seq, 0, "host")


def frames(data: bytes):
    return [x for x in FrameDecoder().feed(data)]


@pytest.fixture
def core():
    return EmulatorCore(make_world(), lockstep=True)


def test_hello_is_answered_with_the_exact_status_frame(core):
    assert core.feed("tx", host(p.Hello(), 0)) == {"tx": (
        b'$LA,1,tx,0,0,tx_status,{"ack_seq":0,"firmware":"laseralign-emulator 0.1","mode":"idle",'
        b'"laser_on":false,"theta_rad":0.0,"theta_ref_rad":0.0,"controller":"pd","fault":null,'
        b'"telemetry_on":false,"moving":false,"boot_id":"emu-tx-1"}*5930\r\n'), "det": b""}
    assert core.feed("det", host(p.Hello(), 0)) == {"tx": b"", "det": (
        b'$LA,1,det,0,0,det_status,{"ack_seq":0,"firmware":"laseralign-emulator 0.1","placed":true,'
        b'"battery_pct":100.0,"boot_id":"emu-det-1"}*AFB2\r\n')}


def test_a_command_is_acked_with_its_seq(core):
    assert core.feed("tx", host(p.MoveTo(theta_rad=0.1), 5)) == {"tx": b'$LA,1,tx,0,0,ack,{"ack_seq":5}*6C02\r\n',
                                                                "det": b""}


def test_sim_advance_sends_detector_frames_then_sync_and_the_ack_last(core):
    out = core.feed("tx", host(p.SimAdvance(dt_s=0.004), 0))
    assert out == {"tx": b'$LA,1,tx,0,4000,ack,{"ack_seq":0}*1951\r\n',
                   "det": b'$LA,1,det,0,4000,battery,{"pct":99.99998611111111}*070C\r\n'
                          b'$LA,1,det,1,4000,sim_sync,{}*BE41\r\n'}


def test_lockstep_flushes_partial_telemetry_at_the_end_of_each_advance(core):
    core.feed("tx", host(p.Telemetry(on=True), 0) + host(p.MoveTo(theta_rad=0.1), 1))
    tx = frames(core.feed("tx", host(p.SimAdvance(dt_s=0.06), 2))["tx"])
    batches = [f.msg for f in tx if f.type == "telemetry_batch"]
    assert [len(b.theta_rad) for b in batches] == [25, 5]
    assert batches[1].t0_us == 50_000 and tx[-1].type == "ack"


def test_real_time_batches_25_samples_and_refuses_sim_advance():
    core = EmulatorCore(make_world(), lockstep=False)
    core.feed("tx", host(p.Telemetry(on=True), 0))
    sizes = []
    for _ in range(10):
        sizes += [len(f.msg.theta_rad) for f in frames(core.advance(0.01)["tx"]) if f.type == "telemetry_batch"]
    assert sizes == [25, 25]
    (nak,) = frames(core.feed("tx", host(p.SimAdvance(dt_s=0.01), 1))["tx"])
    assert nak.msg == p.Nak(ack_seq=1, error="sim_advance: the emulator runs in real time")


def test_a_mode_change_starts_a_new_telemetry_batch(core):
    core.feed("tx", host(p.Telemetry(on=True), 0) + host(p.Sweep(omega_rad_s=0.5, end_rad=0.01), 1))
    tx = frames(core.feed("tx", host(p.SimAdvance(dt_s=0.04), 2))["tx"])
    modes = [(f.msg.mode, len(f.msg.theta_rad)) for f in tx if f.type == "telemetry_batch"]
    assert modes[0][0] == "velocity" and modes[1][0] == "position"
    assert sum(n for _, n in modes) == 20


def test_a_refused_command_is_a_nak_with_the_firmware_text(core):
    (nak,) = frames(core.feed("tx", host(p.Sweep(omega_rad_s=0.5, end_rad=-1.0), 3))["tx"])
    assert nak.msg.ack_seq == 3 and "behind the sweep direction" in nak.msg.error


def test_an_unreadable_command_with_a_seq_is_a_nak_naming_the_field(core):
    body = b'LA,1,host,9,0,move_to,{"theta":1}'
    (nak,) = frames(core.feed("tx", b"$" + body + f"*{crc16_ccitt_false(body):04X}\r\n".encode())["tx"])
    assert nak.msg.ack_seq == 9 and "theta_rad" in nak.msg.error and "bad_payload" in nak.msg.error


def test_a_garbled_command_is_reported_as_a_fault_and_the_next_one_served(core):
    garbled = host(p.Stop(), 0).replace(b"stop", b"stip")
    out = frames(core.feed("tx", garbled + host(p.Stop(), 1))["tx"])
    assert out[0].msg.code == "bad_frame" and "bad_checksum" in out[0].msg.detail
    assert out[1].msg == p.Ack(ack_seq=1)


def test_the_detector_refuses_transmitter_commands(core):
    (nak,) = frames(core.feed("det", host(p.Laser(on=True), 0))["det"])
    assert nak.msg.error == "the detector does not accept laser"


def test_e_stop_fault_goes_out_with_the_next_period(core):
    core.feed("tx", host(p.EStop(), 0))
    tx = frames(core.feed("tx", host(p.SimAdvance(dt_s=0.002), 1))["tx"])
    assert [f.type for f in tx] == ["fault", "ack"]
    assert tx[0].msg.code == "e_stop" and isinstance(tx[0], Frame)


def test_the_protocol_exports_a_json_schema_with_every_type():
    schema = p.protocol_json_schema()
    assert set(schema["discriminator"]["mapping"]) == set(p.MESSAGE_TYPES)
