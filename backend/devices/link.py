"""What both drivers share: one framed, sequence-numbered link to one device over a Transport.

A reader task decodes everything the device sends; answers (ack, nak, status with ``ack_seq``)
resolve the command that is waiting for them, everything else goes to the driver's handler.
Link faults (garbled, truncated, missing frames) are counted and kept, and never end the link.

Clocks and latency: each frame carries the sender's timestamp. The driver estimates the offset
of the device clock from the host clock with the round trip of its commands (NTP style, the
sample with the smallest round trip wins), converts device times to host times with it, and
records for every received frame ``host receive time - device send time`` (per message type,
``link:<type>``) and for every command its round trip (``rtt:<type>``). The offset is the one of
the tightest of the last 16 round trips, so it follows a drifting device clock; its error is at
most half that round trip.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections import Counter, deque
from collections.abc import Callable

from api_schema import protocol as p
from backend.devices.transport import Transport, TransportClosed
from backend.wire.codec import Frame, FrameDecoder, FrameFault, SequenceCounter, encode_frame

DEFAULT_TIMEOUT_S = 2.0
CLOCK_SYNC_ROUNDS = 4  # get_status round trips after hello; the tightest sets the clock offset
OFFSET_WINDOW = 16  # the offset comes from the tightest of the last 16 round trips (follows drift)


class DeviceError(RuntimeError):
    """Base of the drivers' errors."""


class DeviceTimeout(DeviceError):
    pass


class DeviceRefused(DeviceError):
    """The device answered a command with a nak; the message is the firmware's reason."""


class DeviceDisconnected(DeviceError):
    pass


class LatencyStats:
    """Latency samples per key (the newest ``keep``), summarised as count/mean/min/p50/p95/max in s."""

    def __init__(self, keep: int = 10_000):
        self.keep = keep
        self._samples: dict[str, deque[float]] = {}

    def record(self, key: str, latency_s: float) -> None:
        self._samples.setdefault(key, deque(maxlen=self.keep)).append(float(latency_s))

    def keys(self) -> list[str]:
        return sorted(self._samples)

    def summary(self, key: str) -> dict[str, float]:
        xs = sorted(self._samples.get(key, ()))
        if not xs:
            return {"count": 0}

        def q(f: float) -> float:
            return xs[min(len(xs) - 1, int(math.floor(f * (len(xs) - 1) + 0.5)))]

        return {"count": len(xs), "mean_s": sum(xs) / len(xs), "min_s": xs[0], "p50_s": q(0.5), "p95_s": q(0.95),
                "max_s": xs[-1]}

    def summaries(self) -> dict[str, dict[str, float]]:
        return {k: self.summary(k) for k in self.keys()}


class DeviceLink:
    """One device on one transport. ``now`` is the host clock in s (RealTimeClock / LockstepClock)."""

    device_name = "device"
    status_type: type[p._Msg] = p.TxStatus

    def __init__(self, transport: Transport, now: Callable[[], float], timeout_s: float = DEFAULT_TIMEOUT_S):
        self.transport, self._now, self.timeout_s = transport, now, timeout_s
        self._decoder = FrameDecoder()
        self._seq = SequenceCounter()
        self._pending: dict[int, tuple[asyncio.Future, str]] = {}
        self._reader: asyncio.Task | None = None
        self._listeners: list[asyncio.Event] = []
        self._offset_samples: deque[tuple[float, float]] = deque(maxlen=OFFSET_WINDOW)  # (rtt, offset)
        self.offset_s = 0.0  # device clock - host clock
        self.connected = False
        self.link_faults: Counter[str] = Counter()
        self.recent_faults: deque[str] = deque(maxlen=50)  # link faults and device faults, as text
        self.latency = LatencyStats()

    # ---- life cycle --------------------------------------------------------------------------------
    async def connect(self) -> p._Msg:
        """Open the transport, start reading and greet the device; returns its status."""
        try:
            await self.transport.open()
        except TransportClosed as exc:
            raise DeviceDisconnected(f"{self.device_name}: {exc}") from exc
        self._reader = asyncio.create_task(self._read_loop(), name=f"{self.device_name} reader")
        self.connected = True
        try:
            frame = await self.request(p.Hello())
            for _ in range(CLOCK_SYNC_ROUNDS):
                await self.request(p.GetStatus())
        except DeviceError:
            await self.close()
            raise
        return frame.msg

    async def resync_clock(self) -> None:
        """Measure the device clock's offset afresh (after the host clock was set, see LockstepClock)."""
        self._offset_samples.clear()
        for _ in range(CLOCK_SYNC_ROUNDS):
            await self.request(p.GetStatus())

    @property
    def clock_synced(self) -> bool:
        """True once a round trip has given the device clock's offset (device times are host times)."""
        return bool(self._offset_samples)

    async def close(self) -> None:
        self.connected = False
        await self.transport.close()
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reader
            self._reader = None
        self._fail_pending(DeviceDisconnected(f"{self.device_name}: link closed"))

    def add_listener(self, event: asyncio.Event) -> None:
        """``event`` is set whenever a notice, fault or detector event arrives."""
        self._listeners.append(event)

    def _notify(self) -> None:
        for ev in self._listeners:
            ev.set()

    # ---- time ------------------------------------------------------------------------------------
    def to_host_s(self, t_us: int) -> float:
        """A device timestamp in host-clock seconds."""
        return t_us / 1e6 - self.offset_s

    # ---- commands ---------------------------------------------------------------------------------
    async def request(self, msg: p._Msg, timeout_s: float | None = None) -> Frame:
        """Send a command and wait for its answer; raises DeviceRefused / DeviceTimeout / DeviceDisconnected."""
        if not self.connected:
            raise DeviceDisconnected(f"{self.device_name} is not connected")
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        seq = self._seq.take()
        fut = asyncio.get_running_loop().create_future()
        self._pending[seq] = (fut, msg.type)
        t_send = self._now()
        try:
            await self.transport.write(encode_frame(msg, seq, int(round(t_send * 1e6)), "host"))
            frame = await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            raise DeviceTimeout(f"{self.device_name} did not answer {msg.type} (seq {seq}) within {timeout_s:g} s; "
                                f"link: {self.transport.name}") from None
        except TransportClosed as exc:
            self.connected = False
            raise DeviceDisconnected(f"{self.device_name}: {exc}") from exc
        finally:
            self._pending.pop(seq, None)
        t_recv = self._now()
        rtt = t_recv - t_send
        self.latency.record(f"rtt:{msg.type}", rtt)
        # NTP style: the device stamped its answer about half-way through the round trip
        self._offset_samples.append((rtt, frame.t_us / 1e6 - 0.5 * (t_send + t_recv)))
        self.offset_s = min(self._offset_samples)[1]
        return frame

    def _fail_pending(self, exc: Exception) -> None:
        for fut, _ in self._pending.values():
            if not fut.done():
                fut.set_exception(exc)

    # ---- receiving ---------------------------------------------------------------------------------
    async def _read_loop(self) -> None:
        try:
            while True:
                chunk = await self.transport.read()
                rx_s = self._now()
                for item in self._decoder.feed(chunk):
                    if isinstance(item, FrameFault):
                        self.link_faults[item.kind] += 1
                        self.recent_faults.append(f"link {item}")
                    else:
                        self._on_frame(item, rx_s)
        except TransportClosed as exc:
            self.connected = False
            self._fail_pending(DeviceDisconnected(f"{self.device_name}: {exc}"))

    def _on_frame(self, frame: Frame, rx_s: float) -> None:
        msg = frame.msg
        if self.clock_synced:
            self.latency.record(f"link:{msg.type}", rx_s - self.to_host_s(frame.t_us))
        ack_seq = getattr(msg, "ack_seq", None)
        if ack_seq is not None:
            fut, cmd = self._pending.get(ack_seq, (None, ""))
            if fut is None or fut.done():
                self.link_faults["late_answer"] += 1
                self.recent_faults.append(f"link late_answer: {msg.type} for seq {ack_seq}")
            elif isinstance(msg, p.Nak):
                fut.set_exception(DeviceRefused(f"{self.device_name} refused {cmd}: {msg.error}"))
            else:
                fut.set_result(frame)
        if isinstance(msg, p.Fault):
            self.recent_faults.append(f"device {msg.code}: {msg.detail}")
        try:
            self._on_message(frame, rx_s)
        except Exception as exc:  # a handler bug must not end the link
            self.link_faults["handler_error"] += 1
            self.recent_faults.append(f"handler error on {msg.type}: {exc!r}")

    def _on_message(self, frame: Frame, rx_s: float) -> None:
        """Driver-specific handling of every received frame (answers included)."""
