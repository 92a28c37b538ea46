"""The frame codec, byte for byte: golden frames, round trips, and every fault named."""

import binascii
import random

import pytest

from api_schema import protocol as p
from backend.wire.codec import (
    Frame,
    FrameDecoder,
    FrameFault,
    crc16_ccitt_false,
    crc16_ccitt_false_bitwise,
    encode_frame,
    parse_line,
)

GOLDEN_MOVE_TO = b'$LA,1,host,7,1234567,move_to,{"theta_rad":0.25}*F7DA\r\n'


def frame_bytes(body: str) -> bytes:
    """A correctly checksummed frame around an arbitrary body (to build bad-but-intact frames)."""
    raw = body.encode()
    return b"$" + raw + f"*{crc16_ccitt_false(raw):04X}\r\n".encode()


def kinds(items):
    return [x.kind if isinstance(x, FrameFault) else x.type for x in items]


def test_crc_is_ccitt_false():
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"LA,1,tx,0,0,ack,{}") == binascii.crc_hqx(b"LA,1,tx,0,0,ack,{}", 0xFFFF)


def test_the_fast_crc_equals_the_firmwares_bitwise_crc():
    rng = random.Random(7)
    for n in (0, 1, 2, 17, 255, 2048):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert crc16_ccitt_false(data) == crc16_ccitt_false_bitwise(data)


def test_move_to_encodes_to_the_golden_bytes():
    assert encode_frame(p.MoveTo(theta_rad=0.25), seq=7, t_us=1234567, sender="host") == GOLDEN_MOVE_TO


@pytest.mark.parametrize(("msg", "golden"), [
    (p.Ack(ack_seq=3), b'$LA,1,tx,0,0,ack,{"ack_seq":3}*'),
    (p.Stop(), b"$LA,1,tx,0,0,stop,{}*"),
    (p.Laser(on=True), b'$LA,1,tx,0,0,laser,{"on":true}*'),
    (p.SetController(name="lqi", gains={"q": 2.0}), b'$LA,1,tx,0,0,set_controller,{"name":"lqi","gains":{"q":2.0}}*'),
    (p.PsdBatch(t_sample_us=[10], h_mm=[None], v_mm=[1.5]), b'$LA,1,tx,0,0,psd,{"t_sample_us":[10],"h_mm":[null],'
                                                            b'"v_mm":[1.5]}*'),
])
def test_payload_is_compact_json_of_the_fields_without_type(msg, golden):
    frame = encode_frame(msg, 0, 0, "tx")
    assert frame.startswith(golden)
    assert frame.endswith(b"\r\n") and len(frame) == len(golden) + 6


def test_dollar_in_a_text_is_escaped_so_it_cannot_start_a_frame():
    frame = encode_frame(p.Nak(ack_seq=1, error="costs $5"), 0, 0, "tx")
    assert frame.count(b"$") == 1
    assert FrameDecoder().feed(frame)[0].msg.error == "costs $5"


def test_nan_is_refused_when_encoding():
    with pytest.raises(ValueError):
        encode_frame(p.MoveTo(theta_rad=float("nan")), 0, 0, "host")


@pytest.mark.parametrize("cls", sorted(p.MESSAGE_TYPES.values(), key=lambda c: c.__name__))
def test_every_message_type_round_trips(cls):
    examples = {
        "ack": dict(ack_seq=1), "nak": dict(ack_seq=1, error="no"), "fault": dict(code="e_stop", t_event_us=5),
        "move_to": dict(theta_rad=-0.1), "sweep": dict(omega_rad_s=0.02, end_rad=0.3), "laser": dict(on=False),
        "set_controller": dict(name="pd", gains={"kp": 40.0}), "telemetry": dict(on=True),
        "sim_advance": dict(dt_s=0.01), "sim_place": dict(x_mm=1000.0, y_mm=-20.0, yaw_rad=0.01),
        "tx_status": dict(firmware="x", mode="idle", laser_on=False, theta_rad=0.0, theta_ref_rad=0.0,
                          controller="pd"),
        "telemetry_batch": dict(t0_us=0, period_us=2000, mode="position", theta_rad=[0.1, 0.2],
                                theta_ref_rad=[0.2, 0.2], voltage_v=[1.0, -1.0], current_a=[0.01, 0.02]),
        "notice": dict(kind="move_done", t_event_us=10, theta_rad=0.2),
        "det_status": dict(firmware="x", placed=True, battery_pct=99.5),
        "beam": dict(kind="entry", t_detector_us=10, h_mm=-9.9, v_mm=0.125), "psd": dict(t_sample_us=[], h_mm=[],
                                                                                         v_mm=[]),
        "battery": dict(pct=42.0),
    }
    msg = cls(**examples.get(cls.model_fields["type"].default, {}))
    (frame,) = FrameDecoder().feed(encode_frame(msg, 65535, 123, "det"))
    assert frame == Frame(1, "det", 65535, 123, msg)


def test_a_frame_fed_byte_by_byte_is_decoded_once():
    dec = FrameDecoder()
    out = [item for b in GOLDEN_MOVE_TO for item in dec.feed(bytes([b]))]
    assert kinds(out) == ["move_to"]
    assert out[0].seq == 7 and out[0].t_us == 1234567 and out[0].msg.theta_rad == 0.25


def test_a_flipped_byte_is_a_bad_checksum_and_the_next_frame_survives():
    bad = GOLDEN_MOVE_TO.replace(b"0.25", b"0.26")
    out = FrameDecoder().feed(bad + encode_frame(p.Stop(), 8, 0, "host"))
    assert kinds(out) == ["bad_checksum", "stop"]
    assert "F7DA in frame" in out[0].detail


def test_a_frame_cut_short_is_truncated_and_decoding_resumes_at_the_next_dollar():
    out = FrameDecoder().feed(GOLDEN_MOVE_TO[:20] + GOLDEN_MOVE_TO)
    assert kinds(out) == ["truncated", "move_to"]


def test_bytes_between_frames_are_noise_and_cost_nothing_else():
    out = FrameDecoder().feed(b"\x00\xffgarbage" + GOLDEN_MOVE_TO + b"\r\n")
    assert kinds(out) == ["noise", "move_to"]


def test_unknown_type_is_named_with_its_seq():
    (fault,) = FrameDecoder().feed(frame_bytes('LA,1,tx,4,0,jump,{"x":1}'))
    assert (fault.kind, fault.seq, fault.type) == ("unknown_type", 4, "jump")
    assert "'jump'" in fault.detail


def test_other_protocol_version_is_refused():
    (fault,) = FrameDecoder().feed(frame_bytes("LA,2,tx,4,0,stop,{}"))
    assert fault.kind == "bad_version"
    assert "version 2" in fault.detail


@pytest.mark.parametrize(("body", "field"), [
    ('LA,1,host,1,0,move_to,{"theta_deg":0.1}', "theta_rad"),  # missing field
    ('LA,1,host,1,0,move_to,{"theta_rad":"north"}', "theta_rad"),  # wrong type
    ('LA,1,host,1,0,move_to,{"theta_rad":0.1,"speed":2}', "speed"),  # unknown field
    ('LA,1,tx,1,0,notice,{"kind":"arrived","t_event_us":1,"theta_rad":0}', "kind"),
])
def test_bad_payload_names_the_field(body, field):
    (fault,) = FrameDecoder().feed(frame_bytes(body))
    assert fault.kind == "bad_payload"
    assert field in fault.detail


def test_payload_that_is_not_json_is_a_bad_payload():
    (fault,) = FrameDecoder().feed(frame_bytes("LA,1,host,1,0,stop,{oops"))
    assert fault.kind == "bad_payload" and fault.seq == 1


@pytest.mark.parametrize(("line", "what"), [
    (b"$LA,1,host,1,0,stop,{}", "checksum"),  # no checksum
    (b"$LA,1,host,1,0,stop,{}*ZZZZ", "not hex"),
    (frame_bytes("XX,1,host,1,0,stop,{}").rstrip(), "expected LA"),
    (frame_bytes("LA,1,host,one,0,stop,{}").rstrip(), "integers"),
    (frame_bytes("LA,1,tablet,1,0,stop,{}").rstrip(), "sender"),
])
def test_malformed_frames_say_what_is_wrong(line, what):
    fault = parse_line(line)
    assert fault.kind == "malformed" and what in fault.detail


def test_a_sequence_gap_is_reported_and_the_frame_still_delivered():
    dec = FrameDecoder()
    out = dec.feed(encode_frame(p.Stop(), 5, 0, "tx") + encode_frame(p.Stop(), 8, 0, "tx"))
    assert kinds(out) == ["stop", "sequence_gap", "stop"]
    assert "2 frame(s) missing" in out[1].detail


def test_reordered_and_repeated_frames_are_out_of_order_but_not_lost():
    dec = FrameDecoder()
    frames = [encode_frame(p.Ack(ack_seq=k), k, 0, "tx") for k in (5, 7, 6, 8, 8)]
    out = dec.feed(b"".join(frames))
    assert kinds(out) == ["ack", "sequence_gap", "ack", "out_of_order", "ack", "ack", "out_of_order", "ack"]
    assert [x.msg.ack_seq for x in out if isinstance(x, Frame)] == [5, 7, 6, 8, 8]


def test_sequence_numbers_wrap_without_a_fault():
    out = FrameDecoder().feed(encode_frame(p.Stop(), 65535, 0, "tx") + encode_frame(p.Stop(), 65536, 0, "tx"))
    assert kinds(out) == ["stop", "stop"] and out[1].seq == 0


def test_sequences_are_tracked_per_sender():
    out = FrameDecoder().feed(encode_frame(p.Stop(), 5, 0, "tx") + encode_frame(p.Stop(), 0, 0, "det"))
    assert kinds(out) == ["stop", "stop"]


def test_an_endless_line_is_dropped_as_too_long():
    out = FrameDecoder().feed(b"$LA," + b"x" * 9000)
    assert kinds(out) == ["too_long"]
