"""Host clocks for the drivers and the executor: how the host's time passes.

* ``RealTimeClock``: the monotonic wall clock; ``sleep`` really waits (and wakes early when told).
* ``LockstepClock``: simulator only. Time passes only when the host says so: ``sleep(dt)`` sends
  ``sim_advance(dt)`` to the emulator, waits for the transmitter's ack and every detector's
  ``sim_sync``, and sets the host time to the device time. Deterministic and as fast as the
  simulation; the factory picks it (never chosen anywhere else).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float: ...

    async def sleep(self, dt_s: float, wake: asyncio.Event | None = None) -> None:
        """Let ``dt_s`` pass; a real-time clock may return early once ``wake`` is set."""
        ...


class RealTimeClock:
    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    async def sleep(self, dt_s: float, wake: asyncio.Event | None = None) -> None:
        if wake is None:
            await asyncio.sleep(max(0.0, dt_s))
            return
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(wake.wait(), max(0.0, dt_s))


class LockstepClock:
    """Host time = the emulator's world time, advanced by the host. ``attach`` the drivers first."""

    def __init__(self) -> None:
        self._t_s = 0.0
        self._tx = None
        self._dets: tuple = ()

    def attach(self, transmitter, *detectors) -> None:
        """The transmitter (it takes ``sim_advance``) and every detector driver (each sends ``sim_sync``)."""
        self._tx, self._dets = transmitter, detectors

    def now(self) -> float:
        return self._t_s

    async def sync(self) -> None:
        """Take the emulator's present world time as the host's and let both links measure their
        clock offsets afresh: an emulator that ran before this host session (a restarted service)
        is not at t = 0, and offsets measured before the host clock jumped to its time would put
        every later reading seconds into the past."""
        if self._tx is None:
            raise RuntimeError("LockstepClock: attach(transmitter, detector) before syncing")
        self._t_s = await self._tx.sim_advance(0.0)
        for link in (self._tx, *self._dets):
            await link.resync_clock()

    async def sleep(self, dt_s: float, wake: asyncio.Event | None = None) -> None:
        if dt_s <= 0:
            return
        if self._tx is None:
            raise RuntimeError("LockstepClock: attach(transmitter, detector) before sleeping")
        self._t_s += dt_s  # frames that arrive during the advance are received at its end
        t_device_s = await self._tx.sim_advance(dt_s)
        for det in self._dets:  # every detector's frames for this advance are in
            await det.wait_synced(int(round(t_device_s * 1e6)))
        self._t_s = t_device_s
