"""``TcpTransport``: a byte pipe to a device on a TCP port, on the event loop itself (asyncio streams).

No threads: reading waits in the loop's selector, a write goes straight to the socket (pyserial's
``socket://`` in ``SerialTransport`` needs a reader thread and a worker thread per write). Used for
the simulated devices in their own process (backend/factory/sim_process.py); the address is asked
for at every ``open``, so a device process restarted on other ports is found again.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Callable

from backend.devices.transport import TransportClosed

CLOSE_WAIT_S = 0.2  # the service gives a device 1 s to close, the simulator process included


class TcpTransport:
    def __init__(self, name: str, address: Callable[[], tuple[str, int]]):
        self.name = name
        self._address = address
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None

    async def open(self) -> None:
        try:
            host, port = self._address()
            self._reader, self._writer = await asyncio.open_connection(host, port)
        except (OSError, RuntimeError) as exc:  # refused, or the device process is not (yet) up
            self._reader = self._writer = None
            raise TransportClosed(f"cannot open {self.name}: {exc}") from exc
        sock = self._writer.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    async def write(self, data: bytes) -> None:
        writer = self._writer
        if writer is None or writer.is_closing():
            raise TransportClosed(f"{self.name}: not open")
        try:
            writer.write(data)
            await writer.drain()
        except (ConnectionError, OSError) as exc:
            raise TransportClosed(f"{self.name}: write failed: {exc}") from exc

    async def read(self) -> bytes:
        reader = self._reader
        if reader is None:
            raise TransportClosed(f"{self.name}: not open")
        try:
            chunk = await reader.read(65536)
        except (ConnectionError, OSError) as exc:
            raise TransportClosed(f"{self.name}: {exc}") from exc
        if not chunk:
            raise TransportClosed(f"{self.name}: closed by the device")
        return chunk

    async def close(self) -> None:
        writer, self._writer, self._reader = self._writer, None, None
        if writer is not None:
            writer.close()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(writer.wait_closed(), CLOSE_WAIT_S)
