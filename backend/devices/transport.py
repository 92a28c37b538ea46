"""Transports: byte pipes between a driver and one device. Thin: no framing, no protocol.

* ``SerialTransport``: pyserial ``serial_for_url`` (device paths such as /dev/ttyUSB0 or a pty's
  slave path, ``socket://host:port``, ``loop://``). A reader thread hands chunks to the event
  loop; writes run in a worker thread, so the loop never blocks on the line.
* ``InProcessTransport``: the host end of an in-memory pipe. ``write`` hands the bytes to the
  device side's ``sink``; the device side calls ``push`` with its bytes. Used with the in-process
  emulator, so the "sim" device speaks the same frames as the serial one.
"""

from __future__ import annotations

import asyncio
import contextlib
import select
import threading
from collections.abc import Callable
from typing import Protocol


class TransportClosed(ConnectionError):
    """The link is gone (closed by us, unplugged, or the peer went away)."""


class Transport(Protocol):
    name: str

    async def open(self) -> None: ...

    async def write(self, data: bytes) -> None: ...

    async def read(self) -> bytes:
        """The next chunk of received bytes (waits); raises TransportClosed when the link is gone."""
        ...

    async def close(self) -> None: ...


class InProcessTransport:
    """Host end of an in-memory byte pipe to an in-process device."""

    def __init__(self, name: str, sink: Callable[[bytes], None]):
        self.name = name
        self._sink = sink
        self._rx: asyncio.Queue[bytes | None] = asyncio.Queue()
        self._open = False

    async def open(self) -> None:
        self._rx = asyncio.Queue()
        self._open = True

    def push(self, data: bytes) -> None:
        """The device side delivers bytes to the host (call on the event loop's thread)."""
        if self._open and data:
            self._rx.put_nowait(bytes(data))

    async def write(self, data: bytes) -> None:
        if not self._open:
            raise TransportClosed(f"{self.name}: not open")
        self._sink(bytes(data))

    async def read(self) -> bytes:
        if not self._open and self._rx.empty():
            raise TransportClosed(f"{self.name}: closed")
        chunk = await self._rx.get()
        if chunk is None:
            raise TransportClosed(f"{self.name}: closed")
        return chunk

    async def close(self) -> None:
        if self._open:
            self._open = False
            self._rx.put_nowait(None)


class SerialTransport:
    """pyserial link: ``url`` is anything ``serial.serial_for_url`` opens."""

    def __init__(self, url: str, baudrate: int = 115200, read_timeout_s: float = 0.05):
        self.name = url
        self.url, self.baudrate, self.read_timeout_s = url, baudrate, read_timeout_s
        self._ser = None
        self._rx: asyncio.Queue[bytes | None] | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._write_lock = asyncio.Lock()

    async def open(self) -> None:
        import serial

        loop = asyncio.get_running_loop()
        self._rx = asyncio.Queue()
        try:
            self._ser = await asyncio.to_thread(serial.serial_for_url, self.url, baudrate=self.baudrate,
                                                timeout=self.read_timeout_s)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise TransportClosed(f"cannot open {self.url}: {exc}") from exc
        self._stop.clear()
        self._thread = threading.Thread(target=self._reader, args=(loop,), name=f"serial-rx {self.url}", daemon=True)
        self._thread.start()

    def _reader(self, loop: asyncio.AbstractEventLoop) -> None:
        """Hand every chunk to the loop as soon as it is there. Where the port has a file descriptor
        (serial devices, ptys, sockets) wait on it and read all that is available without blocking;
        pyserial's socket:// reports in_waiting as 0/1 only, which would mean a byte per call."""
        ser, rx = self._ser, self._rx
        try:
            fd = ser.fileno()
        except (AttributeError, OSError, ValueError):  # loop:// and others: io.UnsupportedOperation
            fd = None
        try:
            if fd is not None:
                ser.timeout = 0
            while not self._stop.is_set():
                if fd is not None:
                    ready, _, _ = select.select([fd], [], [], self.read_timeout_s)
                    chunk = ser.read(65536) if ready else b""
                else:
                    chunk = ser.read(max(1, ser.in_waiting))
                if chunk:
                    loop.call_soon_threadsafe(rx.put_nowait, chunk)
        except Exception:  # any failure of the line ends the link
            pass
        finally:
            with contextlib.suppress(RuntimeError):  # the loop may already be closed
                loop.call_soon_threadsafe(rx.put_nowait, None)

    async def write(self, data: bytes) -> None:
        if self._ser is None:
            raise TransportClosed(f"{self.url}: not open")
        async with self._write_lock:
            try:
                await asyncio.to_thread(self._ser.write, data)
            except Exception as exc:  # pyserial raises several types
                raise TransportClosed(f"{self.url}: write failed: {exc}") from exc

    async def read(self) -> bytes:
        if self._rx is None:
            raise TransportClosed(f"{self.url}: not open")
        chunk = await self._rx.get()
        if chunk is None:
            self._rx.put_nowait(None)  # stay closed for later readers
            raise TransportClosed(f"{self.url}: closed")
        return chunk

    async def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 2.0)
            self._thread = None
        if self._ser is not None:
            with contextlib.suppress(Exception):
                self._ser.close()
            self._ser = None
