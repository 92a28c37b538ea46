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

Lost links (docs/service.md "Lost links"): the link is lost when the transport closes (cable out,
socket closed), when a command gets no answer within its timeout, or when the device starts a new
session by itself (a new ``boot_id`` in an unsolicited status, or its sequence numbers restart).
Then pending commands fail with DeviceDisconnected and the link reconnects by itself: reopen the
transport, ``hello``, clock sync, with an exponential backoff (0.1 s, doubling, at most 5 s) on
wall-clock time, until it succeeds or ``close()`` is called. A session whose hello shows a new boot
id (or whose numbering restarted) counts as a reboot (``reboots``): the device's state is lost and
the executor restores it.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import Counter, deque
from collections.abc import Callable
from datetime import UTC, datetime

from api_schema import protocol as p
from backend.devices.latency import LatencyStats
from backend.devices.transport import Transport, TransportClosed
from backend.wire.codec import Frame, FrameDecoder, FrameFault, SequenceCounter, encode_frame

DEFAULT_TIMEOUT_S = 2.0
CLOCK_SYNC_ROUNDS = 4  # get_status round trips after hello; the tightest sets the clock offset
OFFSET_WINDOW = 16  # the offset comes from the tightest of the last 16 round trips (follows drift)
RECONNECT_FIRST_S = 0.1  # backoff of the reconnect attempts: 0.1, 0.2, 0.4, ... s
RECONNECT_MAX_S = 5.0  # ... at most 5 s apart
MAX_RESENDS = 3  # a command whose answer may have been garbled is sent again (same seq) at most this often
LOSSY_KINDS = ("bad_checksum", "malformed", "truncated", "too_long")  # a frame was lost in these
SEQ_RESTART_BELOW = 64  # a device numbering again from below this, after a higher number, has restarted


class DeviceError(RuntimeError):
    """Base of the drivers' errors."""


class DeviceTimeout(DeviceError):
    pass


class DeviceRefused(DeviceError):
    """The device answered a command with a nak; the message is the firmware's reason."""


class DeviceDisconnected(DeviceError):
    pass


class DeviceLink:
    """One device on one transport. ``now`` is the host clock in s (RealTimeClock / LockstepClock)."""

    device_name = "device"
    status_type: type[p._Msg] = p.TxStatus

    def __init__(self, transport: Transport, now: Callable[[], float], timeout_s: float = DEFAULT_TIMEOUT_S):
        self.transport, self._now, self.timeout_s = transport, now, timeout_s
        self._decoder = FrameDecoder()
        self._seq = SequenceCounter()
        self._pending: dict[int, tuple[asyncio.Future, str]] = {}
        self._sent: dict[int, list] = {}  # seq -> [frame bytes, resends] while its answer is awaited
        self._reader: asyncio.Task | None = None
        self._listeners: list[asyncio.Event] = []
        self._offset_samples: deque[tuple[float, float]] = deque(maxlen=OFFSET_WINDOW)  # (rtt, offset)
        self.offset_s = 0.0  # device clock - host clock
        self.connected = False  # True only with a greeted session (hello and clock sync done): state "connected"
        self._session = False  # the transport is open and read: commands may be sent (the hello itself too)
        self.link_faults: Counter[str] = Counter()
        self.recent_faults: deque[str] = deque(maxlen=50)  # link faults and device faults, as text
        self.latency = LatencyStats()
        self.resends = 0  # commands sent again because a garbled frame may have been their answer
        # link supervision (wall-clock: a link is lost in the real world, whatever the host clock does)
        self.state = "disconnected"  # connecting | connected | reconnecting | disconnected (closed by us)
        self.lost_reason: str | None = None
        self.lost_since: float | None = None  # time.time() of the loss, for operators
        self.lost_since_mono: float | None = None
        self.stalled_reason: str | None = None  # connected, but the device stopped sending (executor's watchdog)
        self.stalled_since: float | None = None
        self.last_rx_mono: float | None = None
        self.heartbeat_mono: float | None = None  # last frame that shows the device moves on (driver-specific)
        self.boot_id: str | None = None
        self.reboots = 0
        self.reconnects = 0
        self.last_reboot: str | None = None
        self.auto_reconnect = True
        self._last_dev_seq: int | None = None
        self._restart_suspected: str | None = None
        self._closing = False
        self._supervisor: asyncio.Task | None = None

    # ---- life cycle --------------------------------------------------------------------------------
    async def connect(self, keep_trying: bool = False) -> p._Msg | None:
        """Open the transport, start reading and greet the device; returns its status. ``keep_trying``:
        if the device is not there, do not raise but keep reconnecting in the background (None)."""
        self._closing = False
        try:
            return await self._open_session()
        except DeviceError as exc:
            if not keep_trying:
                raise
            self._lose(str(exc))
            return None

    async def _open_session(self) -> p._Msg:
        prev_seq = self._last_dev_seq
        if self.state != "reconnecting":
            self.state = "connecting"
        try:
            await self.transport.open()
        except TransportClosed as exc:
            self.state = "reconnecting" if self.state == "reconnecting" else "disconnected"
            raise DeviceDisconnected(f"{self.device_name}: {exc}") from exc
        self._decoder = FrameDecoder()
        self._offset_samples.clear()
        self._reader = asyncio.create_task(self._read_loop(), name=f"{self.device_name} reader")
        self._session = True  # not yet ``connected``: health shows connecting / reconnecting until the hello is done
        try:
            frame = await self.request(p.Hello())
            for _ in range(CLOCK_SYNC_ROUNDS):
                await self.request(p.GetStatus())
            self._note_session(frame, prev_seq)
            await self._after_connect()
        except DeviceError:
            self.connected = self._session = False
            await self._close_transport()
            self.state = "reconnecting" if self.state == "reconnecting" else "disconnected"
            raise
        self.connected, self.state = True, "connected"  # together: no snapshot shows one without the other
        self.lost_reason = self.lost_since = self.lost_since_mono = None
        self.heartbeat_mono = time.monotonic()
        self._notify()
        return frame.msg

    async def resync_clock(self) -> None:
        """Measure the device clock's offset afresh (after the host clock was set, see LockstepClock)."""
        self._offset_samples.clear()
        for _ in range(CLOCK_SYNC_ROUNDS):
            await self.request(p.GetStatus())
    def _note_session(self, frame: Frame, prev_seq: int | None) -> None:
        """A new session after a reboot: the hello shows a new boot id, or the numbering restarted."""
        new_boot = getattr(frame.msg, "boot_id", None)
        why = self._restart_suspected
        if self.boot_id is not None and new_boot is not None:
            why = f"boot id {self.boot_id} -> {new_boot}" if new_boot != self.boot_id else None
        elif new_boot is None and prev_seq is not None and frame.seq < min(prev_seq, SEQ_RESTART_BELOW):
            why = f"sequence numbers restarted ({prev_seq} -> {frame.seq})"
        self._restart_suspected = None
        self.boot_id = new_boot if new_boot is not None else self.boot_id
        if why:
            self.reboots += 1
            self.last_reboot = why
            self.recent_faults.append(f"device rebooted: {why}")

    async def _after_connect(self) -> None:
        """Driver-specific: what a new session needs before it is used (e.g. telemetry back on)."""

    @property
    def clock_synced(self) -> bool:
        """True once a round trip has given the device clock's offset (device times are host times)."""
        return bool(self._offset_samples)

    async def close(self) -> None:
        self._closing = True
        self.connected = self._session = False
        self.state = "disconnected"
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._supervisor
            self._supervisor = None
        await self._close_transport()
        self._fail_pending(DeviceDisconnected(f"{self.device_name}: link closed"))

    async def _close_transport(self) -> None:
        await self.transport.close()
        reader, self._reader = self._reader, None
        if reader is not None and reader is not asyncio.current_task():
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader

    # ---- supervision ------------------------------------------------------------------------------
    def _lose(self, reason: str) -> None:
        """The link is gone: fail what waits on it and reconnect in the background."""
        if self._closing or self.state == "reconnecting":
            return
        self.connected = self._session = False
        self.state = "reconnecting"
        self.lost_reason = reason
        self.lost_since, self.lost_since_mono = time.time(), time.monotonic()
        self.recent_faults.append(f"link lost: {reason}")
        self._fail_pending(DeviceDisconnected(f"{self.device_name}: {reason}"))
        self._notify()
        if self.auto_reconnect and (self._supervisor is None or self._supervisor.done()):
            self._supervisor = asyncio.get_running_loop().create_task(self._reconnect_loop(),
                                                                      name=f"{self.device_name} reconnect")

    async def _reconnect_loop(self) -> None:
        first_reason, delay = self.lost_reason, RECONNECT_FIRST_S
        since, since_mono = self.lost_since, self.lost_since_mono
        while not self._closing:
            await self._close_transport()
            self.state = "reconnecting"
            await asyncio.sleep(delay)
            try:
                await self._open_session()
            except DeviceError as exc:
                self.state = "reconnecting"
                self.lost_reason = f"{first_reason}; last attempt: {exc}"
                self.lost_since, self.lost_since_mono = since, since_mono
                delay = min(2 * delay, RECONNECT_MAX_S)
                continue
            self.reconnects += 1
            return

    def mark_stalled(self, reason: str | None) -> None:
        """The executor's watchdog: connected, but nothing that shows the device moves on (None: clear)."""
        if reason is None:
            self.stalled_reason = self.stalled_since = None
        elif self.stalled_reason is None:
            self.stalled_reason, self.stalled_since = reason, time.time()
            self.recent_faults.append(f"stalled: {reason}")

    def health(self) -> dict:
        """What ``GET /api/v1/health`` shows of this link."""
        state = "stalled" if self.state == "connected" and self.stalled_reason else self.state
        since = self.lost_since if state != "stalled" else self.stalled_since
        return {"connected": self.connected, "state": state,
                "since": None if since is None else datetime.fromtimestamp(since, UTC).isoformat(),
                "reason": self.lost_reason if state != "stalled" else self.stalled_reason,
                "link": self.transport.name, "reconnects": self.reconnects, "reboots": self.reboots,
                "last_reboot": self.last_reboot}

    def add_listener(self, event: asyncio.Event) -> None:
        """``event`` is set whenever a notice, fault or detector event arrives, and when the link changes."""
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
        """Send a command and wait for its answer; raises DeviceRefused / DeviceTimeout / DeviceDisconnected.
        A timeout or a closed transport also loses the link (it reconnects by itself)."""
        if not self._session:
            why = f" ({self.lost_reason})" if self.lost_reason else ""
            raise DeviceDisconnected(f"{self.device_name} is not connected{why}")
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        seq = self._seq.take()
        fut = asyncio.get_running_loop().create_future()
        self._pending[seq] = (fut, msg.type)
        t_send = self._now()
        data = encode_frame(msg, seq, int(round(t_send * 1e6)), "host")
        self._sent[seq] = [data, 0]
        try:
            await self.transport.write(data)
            frame = await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            text = f"{self.device_name} did not answer {msg.type} (seq {seq}) within {timeout_s:g} s"
            if self.state == "connected":
                self._lose(f"no answer to {msg.type} within {timeout_s:g} s")
            raise DeviceTimeout(f"{text}; link: {self.transport.name}") from None
        except TransportClosed as exc:
            if self.state == "connected":
                self._lose(f"link closed: {exc}")
            self.connected = self._session = False
            raise DeviceDisconnected(f"{self.device_name}: {exc}") from exc
        finally:
            self._pending.pop(seq, None)
            self._sent.pop(seq, None)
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
                self.last_rx_mono = time.monotonic()
                for item in self._decoder.feed(chunk):
                    if isinstance(item, FrameFault):
                        self.link_faults[item.kind] += 1
                        self.recent_faults.append(f"link {item}")
                        self._check_restart(item)
                        if item.kind in LOSSY_KINDS:
                            self._on_lossy()
                    else:
                        self._on_frame(item, rx_s)
        except TransportClosed as exc:
            self.connected = self._session = False
            if self.state == "connected":
                self._lose(f"link closed: {exc}")
            self._fail_pending(DeviceDisconnected(f"{self.device_name}: {exc}"))

    def _on_lossy(self) -> None:
        """A frame from the device was lost to noise: it may have been an answer. Send every command
        still waiting again with its own seq (the device answers a repeated seq again; the commands
        are idempotent, and a repeated ``sim_advance`` only lets more simulated time pass)."""
        for seq, entry in self._sent.items():
            if entry[1] < MAX_RESENDS and seq in self._pending:
                entry[1] += 1
                self.resends += 1
                asyncio.get_running_loop().create_task(self._resend(entry[0]))
        self._on_garbled()

    async def _resend(self, data: bytes) -> None:
        with contextlib.suppress(TransportClosed):
            await self.transport.write(data)

    def _on_garbled(self) -> None:
        """Driver-specific: a frame was lost to noise."""

    def _check_restart(self, fault: FrameFault) -> None:
        last = self._last_dev_seq
        if (fault.kind == "out_of_order" and fault.seq is not None and last is not None
                and fault.seq < SEQ_RESTART_BELOW < last and self.state == "connected"):
            self._restart_suspected = f"sequence numbers restarted ({last} -> {fault.seq})"
            self._lose(f"the device started a new session: {self._restart_suspected}")

    def _on_frame(self, frame: Frame, rx_s: float) -> None:
        msg = frame.msg
        self._last_dev_seq = frame.seq
        if self.clock_synced:
            self.latency.record(f"link:{msg.type}", rx_s - self.to_host_s(frame.t_us))
        ack_seq = getattr(msg, "ack_seq", None)
        boot_id = getattr(msg, "boot_id", None)
        if (ack_seq is None and boot_id is not None and self.boot_id is not None and boot_id != self.boot_id
                and self.state == "connected"):
            self._restart_suspected = f"boot id {self.boot_id} -> {boot_id}"
            self._lose(f"the device started a new session: {self._restart_suspected}")
        if self._heartbeat(msg):
            self.heartbeat_mono = time.monotonic()
            if self.stalled_reason is not None:
                self.mark_stalled(None)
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

    def _heartbeat(self, msg: p._Msg) -> bool:
        """Does this frame show that the device moves on? (transmitter: telemetry; detector: any frame)"""
        return True

    def _on_message(self, frame: Frame, rx_s: float) -> None:
        """Driver-specific handling of every received frame (answers included)."""
