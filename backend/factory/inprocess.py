"""The in-process simulator: an EmulatorCore reached through InProcessTransports, on the event loop.

The bytes still go through the codec both ways (encode -> bytes -> decode), exactly as over a
serial line. Lockstep: the world moves only on ``sim_advance``, synchronously inside the host's
write, so a run is deterministic. Real time: a pacing task advances the world by the whole 2 ms
periods of loop time elapsed, every ``tick_s``.
"""

from __future__ import annotations

import asyncio
import contextlib

from backend.devices.transport import InProcessTransport
from backend.emulator.core import EmulatorCore

PERIOD_S = 0.002


class InProcessEmulator:
    def __init__(self, core: EmulatorCore, tick_s: float = 0.01):
        self.core, self.tick_s = core, tick_s
        self.transports = {link: InProcessTransport(f"sim:{link}", lambda data, link=link: self._feed(link, data))
                           for link in core.links}
        self._pacer: asyncio.Task | None = None

    @property
    def world(self):
        return self.core.world

    def _deliver(self, outs: dict[str, bytes]) -> None:
        for link, data in outs.items():
            self.transports[link].push(data)

    def _feed(self, link: str, data: bytes) -> None:
        self._deliver(self.core.feed(link, data))

    def inject(self, link: str, data: bytes) -> None:
        """Raw bytes from a device to the host (tests: garbled frames)."""
        self.transports[link].push(data)

    def start(self) -> None:
        if not self.core.lockstep and self._pacer is None:
            self._pacer = asyncio.create_task(self._pace(), name="in-process emulator pacing")

    async def _pace(self) -> None:
        loop = asyncio.get_running_loop()
        t_last = loop.time()
        while True:
            await asyncio.sleep(self.tick_s)
            n = int((loop.time() - t_last) / PERIOD_S)
            if n > 0:
                self._deliver(self.core.advance(n * PERIOD_S))
                t_last += n * PERIOD_S

    async def close(self) -> None:
        if self._pacer is not None:
            self._pacer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pacer
            self._pacer = None
