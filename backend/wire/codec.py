"""Frame codec: pure functions from messages to bytes and a streaming decoder back (docs/protocol.md).

    $LA,<version>,<sender>,<seq>,<t_us>,<type>,<json payload>*<CRC-16/CCITT-FALSE hex>\\r\\n

The CRC covers every byte between ``$`` and ``*``. The payload is compact ASCII JSON with ``$``
escaped as ``\\u0024``, so a ``$`` always starts a frame and the decoder resynchronises on it.
Nothing here does I/O; the decoder keeps only its buffer and the last sequence number per sender.
"""

from __future__ import annotations

import binascii
import json
from dataclasses import dataclass

from pydantic import BaseModel, ValidationError

from api_schema.protocol import MESSAGE_TYPES, PROTOCOL_VERSION, SENDERS

SEQ_MODULO = 1 << 16  # sequence numbers wrap at 65536
MAX_FRAME_BYTES = 8192
_PREFIX = b"$"
_TAG = "LA"


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor ("123456789" -> 0x29B1).

    ``binascii.crc_hqx`` is exactly this CRC (XMODEM's, with the init value given), in C: the
    bit-by-bit Python loop cost about 0.8 ms per telemetry frame on the event loop."""
    return binascii.crc_hqx(data, 0xFFFF)


def crc16_ccitt_false_bitwise(data: bytes) -> int:
    """The same CRC bit by bit, as the firmware computes it (the reference for the tests)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def encode_payload(msg: BaseModel) -> str:
    """The message's fields (without ``type``) as compact ASCII JSON; NaN/inf are refused."""
    body = json.dumps(msg.model_dump(mode="json", exclude={"type"}), separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)
    return body.replace("$", "\\u0024")


def encode_frame(msg: BaseModel, seq: int, t_us: int, sender: str) -> bytes:
    """One frame for ``msg`` from ``sender`` with sequence number ``seq`` at device time ``t_us``."""
    if sender not in SENDERS:
        raise ValueError(f"unknown sender {sender!r}; one of {SENDERS}")
    body = f"{_TAG},{PROTOCOL_VERSION},{sender},{seq % SEQ_MODULO},{int(t_us)},{msg.type},{encode_payload(msg)}"
    raw = body.encode("ascii")
    return b"$" + raw + f"*{crc16_ccitt_false(raw):04X}\r\n".encode("ascii")


@dataclass(frozen=True)
class Frame:
    """A decoded, checksummed, validated frame."""

    version: int
    sender: str
    seq: int
    t_us: int
    msg: BaseModel

    @property
    def type(self) -> str:
        return self.msg.type


@dataclass(frozen=True)
class FrameFault:
    """Something wrong on the link. ``kind``: noise, truncated, too_long, malformed, bad_checksum,
    bad_version, unknown_type, bad_payload, sequence_gap, out_of_order. ``seq``/``type`` are set
    when the header could be read (a device answers a bad command with a nak for that seq)."""

    kind: str
    detail: str
    raw: bytes = b""
    seq: int | None = None
    type: str | None = None

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}"


def _fault(kind: str, detail: str, raw: bytes, seq=None, type_=None) -> FrameFault:
    return FrameFault(kind, detail, bytes(raw[:200]), seq, type_)


def parse_line(line: bytes) -> Frame | FrameFault:
    """One frame from ``$`` up to (not including) the line end; pure, no sequence checks."""
    star = line.rfind(b"*")
    if star < 0 or len(line) - star - 1 != 4:
        return _fault("malformed", "no '*' followed by a 4-digit checksum at the end of the frame", line)
    body, crc_text = line[1:star], line[star + 1:]
    try:
        crc_sent = int(crc_text, 16)
    except ValueError:
        return _fault("malformed", f"checksum {crc_text!r} is not hex", line)
    crc = crc16_ccitt_false(body)
    if crc != crc_sent:
        return _fault("bad_checksum", f"checksum {crc_sent:04X} in frame, {crc:04X} computed", line)
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        return _fault("malformed", "frame is not ASCII", line)
    fields = text.split(",", 6)
    if len(fields) != 7 or fields[0] != _TAG:
        return _fault("malformed", "expected LA,<version>,<sender>,<seq>,<t_us>,<type>,<payload>", line)
    tag, version, sender, seq, t_us, type_, payload = fields
    if not (version.isdigit() and seq.isdigit() and t_us.lstrip("-").isdigit()):
        return _fault("malformed", f"version {version!r}, seq {seq!r} and t_us {t_us!r} must be integers", line)
    seq_i = int(seq)
    if int(version) != PROTOCOL_VERSION:
        return _fault("bad_version", f"protocol version {version} (this side speaks {PROTOCOL_VERSION})", line,
                      seq_i, type_)
    if sender not in SENDERS:
        return _fault("malformed", f"unknown sender {sender!r}", line, seq_i, type_)
    cls = MESSAGE_TYPES.get(type_)
    if cls is None:
        return _fault("unknown_type", f"unknown message type {type_!r}", line, seq_i, type_)
    try:
        data = json.loads(payload)
        if not isinstance(data, dict):
            raise ValueError("payload is not a JSON object")
        msg = cls.model_validate({**data, "type": type_})
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or '(payload)'}: {e['msg']}"
                             for e in exc.errors())
        return _fault("bad_payload", f"{type_}: {problems}", line, seq_i, type_)
    except ValueError as exc:
        return _fault("bad_payload", f"{type_}: payload is not a JSON object ({exc})", line, seq_i, type_)
    return Frame(int(version), sender, seq_i, int(t_us), msg)


class FrameDecoder:
    """Streaming decoder: ``feed(bytes) -> [Frame | FrameFault, ...]`` in arrival order.

    Bad input costs only itself: bytes outside frames are reported as noise, a frame cut short by
    the next ``$`` as truncated, and decoding resumes at that ``$``. Sequence numbers are checked
    per sender: a jump forward is reported as sequence_gap (then the frame is delivered), a number
    at or behind the last one as out_of_order (the frame is still delivered; it passed its CRC).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._last_seq: dict[str, int] = {}

    def reset_sequence(self, sender: str | None = None) -> None:
        """Forget the last sequence number (the peer restarted)."""
        if sender is None:
            self._last_seq.clear()
        else:
            self._last_seq.pop(sender, None)

    def feed(self, data: bytes) -> list[Frame | FrameFault]:
        self._buf += data
        out: list[Frame | FrameFault] = []
        while self._buf:
            start = self._buf.find(_PREFIX)
            if start < 0:
                self._noise(self._buf, out)
                self._buf.clear()
                break
            if start > 0:
                self._noise(self._buf[:start], out)
                del self._buf[:start]
            nxt = self._buf.find(_PREFIX, 1)
            end = self._buf.find(b"\n")
            if end >= 0 and (nxt < 0 or end < nxt):
                line = bytes(self._buf[:end]).rstrip(b"\r")
                del self._buf[:end + 1]
                if len(line) > MAX_FRAME_BYTES:
                    out.append(_fault("too_long", f"{len(line)} bytes (limit {MAX_FRAME_BYTES})", line))
                else:
                    self._deliver(parse_line(line), out)
                continue
            if nxt > 0:
                out.append(_fault("truncated", f"frame of {nxt} bytes cut off by the next '$'", self._buf[:nxt]))
                del self._buf[:nxt]
                continue
            if len(self._buf) > MAX_FRAME_BYTES:
                out.append(_fault("too_long", f"no line end within {MAX_FRAME_BYTES} bytes", self._buf))
                self._buf.clear()
            break  # wait for the rest of this frame
        return out

    def _noise(self, chunk: bytes | bytearray, out: list) -> None:
        if chunk.strip(b"\r\n \t\x00"):
            out.append(_fault("noise", f"{len(chunk)} bytes outside any frame", chunk))

    def _deliver(self, item: Frame | FrameFault, out: list) -> None:
        if isinstance(item, Frame):
            last = self._last_seq.get(item.sender)
            if last is not None:
                ahead = (item.seq - last) % SEQ_MODULO
                if ahead == 0 or ahead > SEQ_MODULO // 2:
                    out.append(_fault("out_of_order", f"{item.sender} seq {item.seq} after {last}", b"",
                                      item.seq, item.type))
                    out.append(item)
                    return
                if ahead > 1:
                    out.append(_fault("sequence_gap", f"{item.sender} seq {item.seq} after {last}: "
                                      f"{ahead - 1} frame(s) missing", b"", item.seq, item.type))
            self._last_seq[item.sender] = item.seq
        out.append(item)


class SequenceCounter:
    """The sender's side: 0, 1, 2, ... modulo 65536."""

    def __init__(self) -> None:
        self._next = 0

    def take(self) -> int:
        seq, self._next = self._next, (self._next + 1) % SEQ_MODULO
        return seq
