"""Execute plan messages (backend.plans.messages) over the device drivers.

The plan executor next to ``backend.plans.world_executor``: same messages, same answers, but
through the wire protocol, so the same plan runs on the in-process simulator, on the emulator
over ptys/TCP, or on the real devices. Time passes through the ``clock`` (RealTimeClock, or
LockstepClock for the simulator: then the results equal world_executor's).

Lost links and stalls are conditions (``m.DeviceUnavailable``), not failures: a driver error
during a message, a link that is down, or a watchdog that sees no transmitter telemetry (or no
detector frame) for ``STALL_S`` of wall-clock time while a job runs. The job runner then waits
with ``wait_ready`` and, before the plan goes on, ``restore`` brings the devices back to a known
state (after a reboot: the controller settings and the head angle).

Several detectors: the executor reads every detector driver; ``Arrivals.events/readings`` merge
their records (each tagged with its ``detector`` index, in arrival order), ``WaitFor(detector=i)``
matches only detector i's beam events, and a lost or stalled detector link is named
("detector 1 (det1)"; detector 0 is "detector", as with one).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Generator
from dataclasses import replace

from backend.devices.clock import Clock
from backend.devices.detector import DetectorDriver
from backend.devices.link import DeviceError
from backend.devices.transmitter import TransmitterDriver
from backend.plans import messages as m

MIN_STEP_S = 0.002  # the transmitter's control period: the smallest time step worth waiting for
STALL_S = 2.0  # no telemetry (transmitter) / no frame (detector) this long while a job runs: stalled
IDLE_GAP_S = 0.5  # a pause between messages longer than this starts the watchdog afresh
WATCH_CHUNK_S = 1.0  # longest sleep between two watchdog checks
REHOME_TIMEOUT_S = 10.0


class DeviceExecutor:
    def __init__(self, transmitter_driver: TransmitterDriver,
                 detector_driver: DetectorDriver | list[DetectorDriver], clock: Clock, chunk_s: float = 0.01):
        dets = list(detector_driver) if isinstance(detector_driver, list | tuple) else [detector_driver]
        if not dets:
            raise ValueError("DeviceExecutor needs at least one detector driver")
        self.tx, self.dets, self.clock, self.chunk_s = transmitter_driver, dets, clock, chunk_s
        self.det = dets[0]
        self._arrived = asyncio.Event()
        for d in (self.tx, *self.dets):
            d.add_listener(self._arrived)
        self._streak_mono = 0.0
        self._last_end_mono = -1e9
        self._reboots_seen = 0
        self._last_good = replace(self.tx.status)

    # ---- conditions ---------------------------------------------------------------------------------
    @property
    def drivers(self) -> dict:
        """Every driver by the name conditions use: "transmitter", "detector", "detector 1 (det1)", ..."""
        return {"transmitter": self.tx, **{d.device_name: d for d in self.dets}}

    def _lost(self) -> m.DeviceUnavailable | None:
        for name, d in self.drivers.items():
            if not d.connected:
                return m.DeviceUnavailable(name, d.lost_reason or "not connected", d.lost_since)
        return None

    def _check(self) -> None:
        """Raise DeviceUnavailable if a link is down or a device stopped moving on (the watchdog)."""
        lost = self._lost()
        if lost is not None:
            raise lost
        now = time.monotonic()
        for name, d in self.drivers.items():
            what = "telemetry" if d is self.tx else "frame"
            if d is self.tx and not self.tx.telemetry_wanted:
                continue
            quiet_s = now - max(d.heartbeat_mono or 0.0, self._streak_mono)
            if quiet_s > STALL_S:
                reason = (f"no {what} from the {name} for {STALL_S:g} s while the job runs (stuck firmware, or "
                          f"a lockstep emulator behind a real-time host)")
                d.mark_stalled(reason)
                raise m.DeviceUnavailable(name, reason, d.stalled_since)

    def _as_condition(self, exc: DeviceError) -> m.DeviceUnavailable:
        lost = self._lost()
        if lost is not None:
            return lost
        text = str(exc)
        name = next((n for n in sorted(self.drivers, key=len, reverse=True) if text.startswith(n)), "transmitter")
        return m.DeviceUnavailable(name, text, time.time())

    def reboots(self) -> int:
        return self.tx.reboots + sum(d.reboots for d in self.dets)

    # ---- execution ------------------------------------------------------------------------------------
    def _collect(self) -> m.Arrivals:
        telemetry, notices = self.tx.drain()
        events, readings = self.det.drain()
        if len(self.dets) > 1:  # every detector's records, in the order they reached the host
            for d in self.dets[1:]:
                ev, rd = d.drain()
                events += ev
                readings += rd
            events.sort(key=lambda e: e.t_received_s)
            readings.sort(key=lambda r: r.t_arrival_s)
        return m.Arrivals(t_s=self.clock.now(), telemetry=telemetry, notices=notices, events=events,
                          readings=readings)

    async def _sleep(self, dt_s: float, wake: asyncio.Event | None = None) -> None:
        """Let ``dt_s`` pass on the clock, checking the links and the watchdog at least every 1 s."""
        t_end = self.clock.now() + dt_s
        while True:
            self._check()
            remaining = t_end - self.clock.now()
            if remaining <= 1e-12:
                return
            await self.clock.sleep(min(remaining, WATCH_CHUNK_S), wake=wake)
            if wake is not None and wake.is_set():
                return

    async def _wait_for(self, msg: m.WaitFor) -> m.Arrivals:
        acc = m.Arrivals(t_s=self.clock.now())
        t_end = self.clock.now() + msg.timeout_s
        while True:
            self._arrived.clear()
            acc.extend(self._collect())
            hit = next((x for x in acc.notices + acc.events if m.matches(msg, x)), None)
            if hit is not None:
                acc.matched = hit
                return acc
            remaining = t_end - self.clock.now()
            if remaining <= 1e-12:
                return acc
            await self._sleep(max(min(self.chunk_s, remaining), MIN_STEP_S), wake=self._arrived)

    async def execute(self, msg):
        """Carry out one plan message; returns the plan's answer (as world_executor.execute).
        Raises m.DeviceUnavailable when a link is lost or a device stalls."""
        now = time.monotonic()
        if now - self._last_end_mono > IDLE_GAP_S:
            self._streak_mono = now
        try:
            self._check()
            answer = await self._execute(msg)
        except DeviceError as exc:
            raise self._as_condition(exc) from exc
        finally:
            self._last_end_mono = time.monotonic()
        self._last_good = replace(self.tx.status)
        return answer

    async def _execute(self, msg):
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
            await self._sleep(msg.dt_s)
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

    # ---- suspension -----------------------------------------------------------------------------------
    async def wait_ready(self, deadline_mono: float, cancelled: Callable[[], bool] = lambda: False,
                         poll_s: float = 0.05) -> bool:
        """Wait (wall clock) until both links are up and both devices move on again; returns True when
        a device rebooted meanwhile. Raises m.Cancelled if ``cancelled()``, and DeviceUnavailable
        (``final``) at ``deadline_mono``. A lockstep clock is advanced a little to see frames flow."""
        t0 = time.monotonic()
        while True:
            if cancelled():
                raise m.Cancelled()
            if self._lost() is None:
                try:
                    await self.clock.sleep(poll_s)
                except DeviceError:
                    pass
                fresh = ((not self.tx.telemetry_wanted or (self.tx.heartbeat_mono or 0) > t0)
                         and all((d.heartbeat_mono or 0) > t0 for d in self.dets))
                if fresh and self._lost() is None:
                    for d in (self.tx, *self.dets):
                        d.mark_stalled(None)
                    self._drain_stale()
                    return self.reboots() > self._reboots_seen
            if time.monotonic() >= deadline_mono:
                lost = self._lost()
                stalled = [(n, d) for n, d in self.drivers.items() if d.stalled_reason]
                name, d = ((lost.device, self.drivers[lost.device]) if lost
                           else (stalled or [("transmitter", self.tx)])[0])
                reason = d.lost_reason or d.stalled_reason or "did not come back"
                raise m.DeviceUnavailable(name, reason, d.lost_since or d.stalled_since, final=True)
            await asyncio.sleep(poll_s)

    def _drain_stale(self) -> None:
        """What arrived while the job was suspended belongs to no measurement."""
        for d in (self.tx, *self.dets):
            d.drain()

    async def restore(self) -> dict:
        """Bring the transmitter back to a known state before the plan goes on; returns
        ``{"rebooted": bool, "steps": [...]}``. Always: laser off, hold. After a reboot also: the
        controller settings the host had set (or the one the device ran before), and re-homing: back
        to the head angle it held (the rig's encoder is absolute, so homing is a move to a known
        angle, awaited until move_done)."""
        tx, before, steps = self.tx, self._last_good, []
        rebooted = self.reboots() > self._reboots_seen
        self._reboots_seen = self.reboots()
        try:
            if tx.status.mode == "e_stop":
                return {"rebooted": rebooted, "steps": ["emergency stop latched: left as it is"]}
            await tx.set_laser(False)
            steps.append("laser off")
            if rebooted:
                if tx.status.fault:
                    await tx.reset_fault()
                    steps.append("fault reset")
                name, gains = tx.controller_setting or (before.controller, {})
                if name and (tx.controller_setting or name != tx.status.controller):
                    await tx.set_controller(name, **gains)
                    steps.append(f"controller {name} restored")
                await tx.move_to(before.theta_ref_rad if before.mode == "position" else before.theta_rad)
                got = await self._wait_for(m.WaitFor(("move_done",), timeout_s=REHOME_TIMEOUT_S))
                steps.append("re-homed" if got.matched is not None else "re-homing did not settle")
            else:
                await tx.stop()
                steps.append("holding")
        except DeviceError as exc:
            raise self._as_condition(exc) from exc
        self._drain_stale()
        self._streak_mono = time.monotonic()
        return {"rebooted": rebooted, "steps": steps}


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
