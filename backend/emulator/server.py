"""Serve an EmulatorCore over real byte streams: one pty or TCP port per link, one select loop.

``laseralign emulate`` uses it; the tests run it on a thread. Real-time pacing lives here (never
in sim/): each loop turn advances the world by the whole 2 ms periods of wall-clock time elapsed.
In lockstep mode the loop only moves bytes; time passes on the host's ``sim_advance``.

Ptys: the emulator holds the master and keeps the slave open (so the line survives the host
closing and reopening it); the host opens the slave's path like any serial device. TCP: the
transmitter listens on PORT and detector i on PORT+1+i (docs/protocol.md); one client per link,
a new client replaces the old one.

Faults (backend.emulator.faults): while the core says a link is cut, a TCP link's client is
disconnected and new connections are accepted and closed at once (a refused cable); a pty stays
open but carries nothing (a radio out of range). In lockstep nobody would advance the world while
a link is down, so the server then paces it in real time itself until the fault is over.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
import time
import tty

from backend.emulator.core import EmulatorCore

PERIOD_S = 0.002
MAX_BACKLOG_BYTES = 1 << 20  # output held for a link nobody reads; beyond this it is dropped
MAX_LAG_S = 1.0  # real time: if the loop falls this far behind, skip ahead instead of racing


class _PtyEnd:
    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def read_fds(self):
        return [self.master]

    def on_readable(self, fd) -> bytes:
        try:
            return os.read(self.master, 65536)
        except (BlockingIOError, OSError):
            return b""

    def write_fd(self):
        return self.master

    def write(self, data: bytes) -> int:
        try:
            return os.write(self.master, data)
        except (BlockingIOError, OSError):
            return 0

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class _TcpEnd:
    def __init__(self, host: str, port: int) -> None:
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.client: socket.socket | None = None
        self.refusing = False  # a link-drop fault: accept and close at once

    def cut(self, down: bool) -> None:
        self.refusing = down
        if down:
            self._drop_client()

    def read_fds(self):
        return [self.listener] + ([self.client] if self.client else [])

    def on_readable(self, fd) -> bytes:
        if fd is self.listener:
            conn, _ = self.listener.accept()
            if self.refusing:
                conn.close()
                return b""
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._drop_client()
            self.client = conn
            return b""
        try:
            data = self.client.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._drop_client()
        return data

    def write_fd(self):
        return self.client

    def write(self, data: bytes) -> int:
        if self.client is None:
            return len(data)  # nobody listening: the bytes are gone, as on a real line
        try:
            return self.client.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            self._drop_client()
            return len(data)

    def _drop_client(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None

    def close(self) -> None:
        self._drop_client()
        self.listener.close()


class EmulatorServer:
    def __init__(self, core: EmulatorCore, realtime: bool):
        self.core, self.realtime = core, realtime
        self.ends: dict = {}
        self._out = {link: bytearray() for link in core.links}
        self._lock = threading.Lock()
        self._injected: list[tuple[str, bytes]] = []
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- endpoints ---------------------------------------------------------------------------------
    def open_ptys(self) -> dict[str, str]:
        """One pty per link; returns the slave path per link ({"tx": "/dev/pts/N", "det": ..., "det1": ...})."""
        self.ends = {link: _PtyEnd() for link in self.core.links}
        return {link: end.path for link, end in self.ends.items()}

    def listen_tcp(self, host: str = "127.0.0.1", port: int = 0, det_port: int | None = None) -> dict[str, int]:
        """Transmitter on ``port``, detector i on ``port + 1 + i`` (or ``det_port + i``); port 0: free ports."""
        first = det_port if det_port is not None else (port + 1 if port else 0)
        self.ends = {"tx": _TcpEnd(host, port)}
        for i, link in enumerate(self.core.detector_links):
            self.ends[link] = _TcpEnd(host, first + i if first else 0)
        return {link: end.port for link, end in self.ends.items()}

    # ---- control (any thread) -----------------------------------------------------------------------
    def inject(self, link: str, data: bytes, wait: bool = False) -> None:
        """Send raw bytes on a link as if the device wrote them (tests: garbled frames). ``wait``:
        return once they are queued, so they go out before any answer to a later command."""
        queued = threading.Event()
        with self._lock:
            self._injected.append((link, bytes(data), queued))
        os.write(self._wake_w, b"x")
        if wait and not queued.wait(5.0):
            raise TimeoutError("emulator loop did not take the injected bytes")

    def start(self) -> threading.Thread:
        self._thread = threading.Thread(target=self.serve, name="emulator", daemon=True)
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):  # already closed
            os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        for end in self.ends.values():
            end.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

    # ---- the loop ------------------------------------------------------------------------------------
    def _queue(self, outs: dict[str, bytes]) -> None:
        for link, data in outs.items():
            buf = self._out[link]
            buf += data
            if len(buf) > MAX_BACKLOG_BYTES:
                buf.clear()

    def _apply_cuts(self) -> None:
        for link, end in self.ends.items():
            cut = getattr(end, "cut", None)
            if cut is not None:
                cut(self.core.link_down(link))

    def serve(self) -> None:
        t_last = time.monotonic()
        paced = self.realtime
        while not self._stop.is_set():
            self._apply_cuts()
            pace = self.realtime or self.core.needs_time()
            if pace and not paced:
                t_last = time.monotonic()  # lockstep: the world moves on by itself from now on
            paced = pace
            owners = {}
            for link, end in self.ends.items():
                for fd in end.read_fds():
                    owners[fd] = (link, end)
            writers = {end.write_fd(): link for link, end in self.ends.items()
                       if self._out[link] and end.write_fd() is not None}
            timeout = max(0.0, t_last + 5 * PERIOD_S - time.monotonic()) if pace else None
            readable, writable, _ = select.select([self._wake_r, *owners], list(writers), [], timeout)
            for fd in readable:
                if fd == self._wake_r:
                    os.read(self._wake_r, 4096)
                    continue
                link, end = owners[fd]
                data = end.on_readable(fd)
                if data:
                    self._queue(self.core.feed(link, data))
            with self._lock:
                injected, self._injected = self._injected, []
            for link, data, queued in injected:
                self._queue({link: data})
                queued.set()
            if pace:
                now = time.monotonic()
                if now - t_last > MAX_LAG_S:
                    t_last = now - PERIOD_S
                n = int((now - t_last) / PERIOD_S)
                if n > 0:
                    self._queue(self.core.advance(n * PERIOD_S))
                    t_last += n * PERIOD_S
            for link, end in self.ends.items():
                if self._out[link]:
                    sent = end.write(bytes(self._out[link]))
                    del self._out[link][:sent]
