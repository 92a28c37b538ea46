"""Execute plan messages (backend.plans.messages) over the device drivers.

The plan executor next to ``backend.plans.world_executor``: same messages, same answers, but
through the wire protocol, so the same plan runs on the in-process simulator, on the emulator
over ptys/TCP, or on the real devices. Time passes through the ``clock`` (RealTimeClock, or
LockstepClock for the simulator: then the results equal world_executor's).
"""

from __future__ import annotations

import asyncio
from collections.abc import Generator

from backend.devices.clock import Clock
from backend.devices.detector import DetectorDriver
from backend.devices.transmitter import TransmitterDriver
from backend.plans import messages as m

MIN_STEP_S = 0.002  # the transmitter's control period: the smallest time step worth waiting for


class DeviceExecutor:
    def __init__(self, transmitter_driver: TransmitterDriver, detector_driver: DetectorDriver, clock: Clock,
                 chunk_s: float = 0.01):
        self.tx, self.det, self.clock, self.chunk_s = transmitter_driver, detector_driver, clock, chunk_s
        self._arrived = asyncio.Event()
        self.tx.add_listener(self._arrived)
        self.det.add_listener(self._arrived)

    def _collect(self) -> m.Arrivals:
        telemetry, notices = self.tx.drain()
        events, readings = self.det.drain()
        return m.Arrivals(t_s=self.clock.now(), telemetry=telemetry, notices=notices, events=events,
                          readings=readings)

    async def _wait_for(self, msg: m.WaitFor) -> m.Arrivals:
        acc = m.Arrivals(t_s=self.clock.now())
        t_end = self.clock.now() + msg.timeout_s
        while True:
            self._arrived.clear()
            acc.extend(self._collect())
            hit = next((x for x in acc.notices + acc.events if x.kind in msg.kinds), None)
            if hit is not None:
                acc.matched = hit
                return acc
            remaining = t_end - self.clock.now()
            if remaining <= 1e-12:
                return acc
            await self.clock.sleep(max(min(self.chunk_s, remaining), MIN_STEP_S), wake=self._arrived)

    async def execute(self, msg):
        """Carry out one plan message; returns the plan's answer (as world_executor.execute)."""
        tx = self.tx
        if isinstance(msg, m.MoveTo):
            await tx.move_to(msg.theta_rad)
        elif isinstance(msg, m.Sweep):
            await tx.sweep(msg.omega_rad_s, msg.end_rad)
        elif isinstance(msg, m.Stop):
            await tx.stop()
        elif isinstance(msg, m.EStop):
            await tx.e_stop()
        elif isinstance(msg, m.Laser):
            await tx.set_laser(msg.on)
        elif isinstance(msg, m.SetController):
            await tx.set_controller(msg.name, **msg.gains)
        elif isinstance(msg, m.Wait):
            await self.clock.sleep(msg.dt_s)
            return self._collect()
        elif isinstance(msg, m.WaitFor):
            return await self._wait_for(msg)
        elif isinstance(msg, m.Now):
            return self.clock.now()
        elif isinstance(msg, m.Checkpoint):
            return None
        else:
            raise TypeError(f"unknown plan message {msg!r}")
        return None


async def run_plan(executor: DeviceExecutor, plan: Generator):
    """Drive ``plan`` to completion over the devices; the safe state (laser off, motor holding) is
    reached whatever happens, unless the emergency stop is latched (then it already is)."""
    answer = None
    try:
        while True:
            msg = plan.send(answer)
            answer = await executor.execute(msg)
    except StopIteration as stop:
        return stop.value
    finally:
        plan.close()
        if executor.tx.connected and executor.tx.status.mode != "e_stop":
            await executor.tx.set_laser(False)
            await executor.tx.stop()
