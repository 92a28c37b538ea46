"""Plan steps shared by the localization strategies: sub-generators used with ``yield from``.

Each step yields plan messages (backend.plans.messages), records every answer in the plan's
``ArrivalLog`` and returns plain values. The strategies in ``backend.plans.localize`` compose
them. Telemetry must be on (the encoder log is what makes latency harmless: a reading taken at
t_sample is paired with the angle the head had at t_sample, not when the reading arrived).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.localization.geometry import PSD_WIDTH_MM
from backend.localization.log import ArrivalLog, TimeBase
from backend.plans import messages as m

MOVE_TIMEOUT_S = 5.0
REFERENCE_ENCODER_STEP_RAD = 5.17e-6  # sim/rig.py: 4096 counts per motor turn, N = 296.96


@dataclass(frozen=True)
class DetectorSpec:
    """What a plan may assume about the detector: its data sheet, not the simulator's truth.
    The thesis's unit (§6.2): 50 ms dwell, 150 ms latency with +-10 ms jitter, 100 Hz readings."""

    min_dwell_s: float = 0.050
    latency_s: float = 0.150
    jitter_s: float = 0.010
    reading_rate_hz: float = 100.0
    width_mm: float = PSD_WIDTH_MM
    noise_h_mm: float = 0.01
    beam_sample_period_s: float = 0.002  # the simulator sees the beam only at the 500 Hz samples

    @property
    def min_on_s(self) -> float:
        """Shortest on-time a search may rely on: the dwell, and at least one beam sample.
        On hardware the PSD is watched by its 95 kHz ADC; the simulator's detector looks at the
        head angle every 2 ms, so a shorter crossing can fall between two samples unseen."""
        return max(self.min_dwell_s, self.beam_sample_period_s)

    @property
    def latency_max_s(self) -> float:
        """Latency bound used for waiting: nominal + 4 sigma of the jitter + one reading period."""
        return self.latency_s + 4.0 * self.jitter_s + 1.0 / self.reading_rate_hz


THESIS_DETECTOR = DetectorSpec()
FAST_DETECTOR = DetectorSpec(min_dwell_s=0.001, latency_s=0.010, jitter_s=0.001)


@dataclass(frozen=True)
class PassResult:
    """One sweep over [start, end]: the entry (None if none arrived) and the exit if it arrived."""

    entry: object | None
    exit: object | None
    omega_rad_s: float
    t_start_s: float
    t_end_s: float


def wait(log: ArrivalLog, dt_s: float):
    got = yield m.Wait(dt_s)
    log.add(got)
    return got


def wait_for(log: ArrivalLog, kinds: tuple[str, ...], timeout_s: float):
    got = yield m.WaitFor(kinds, timeout_s)
    log.add(got)
    return got.matched if got is not None else None


def now(log: ArrivalLog):
    t = yield m.Now()
    return float(t)


def move(log: ArrivalLog, theta_rad: float, controller: str | None = None, gains: dict | None = None):
    """Position move; returns True when ``move_done`` arrived within the timeout."""
    if controller is not None:
        yield m.SetController(controller, dict(gains or {}))
    yield m.MoveTo(float(theta_rad))
    hit = yield from wait_for(log, ("move_done", "fault"), MOVE_TIMEOUT_S)
    return hit is not None and hit.kind == "move_done"


def sweep_pass(log: ArrivalLog, start_rad: float, end_rad: float, omega_abs_rad_s: float, spec: DetectorSpec,
               stop_on_entry: bool, move_controller: str | None = None, sweep_controller: str | None = None):
    """Move to ``start``, sweep to ``end``; stop early at the first entry if asked. After the
    sweep (or the stop) wait for the exit and for anything still in flight (latency bound)."""
    if not log.theta_rad:  # a fresh log: one telemetry sample tells in which turn the head is
        yield from wait(log, 0.004)
    if log.theta_rad:  # the firmware moves the short way round: sweep in the turn the head is in
        turns = round((log.theta_rad[-1] - start_rad) / (2.0 * math.pi))
        start_rad, end_rad = start_rad + 2.0 * math.pi * turns, end_rad + 2.0 * math.pi * turns
    yield from move(log, start_rad, move_controller)
    omega = omega_abs_rad_s if end_rad > start_rad else -omega_abs_rad_s
    if sweep_controller is not None:
        yield m.SetController(sweep_controller)
    t0 = yield from now(log)
    n_events = len(log.events)
    yield m.Sweep(omega, float(end_rad))
    timeout = abs(end_rad - start_rad) / omega_abs_rad_s + 2.0
    kinds = ("entry", "sweep_done") if stop_on_entry else ("sweep_done",)
    hit = yield from wait_for(log, kinds, timeout)
    if hit is not None and hit.kind == "entry":
        yield m.Stop()
    t1 = yield from now(log)
    entry = next((e for e in log.events[n_events:] if e.kind == "entry"), None)
    if entry is None:  # a late entry may still be in flight
        late = yield from wait_for(log, ("entry",), spec.latency_max_s + spec.min_dwell_s)
        entry = late if late is not None and late.kind == "entry" else None
    exit_ = None
    if entry is not None:
        exit_ = next((e for e in log.events if e.kind == "exit" and e.t_arrival_s >= entry.t_arrival_s), None)
        if exit_ is None:
            exit_ = yield from wait_for(log, ("exit",), spec.latency_max_s + 0.2)
            exit_ = exit_ if exit_ is not None and exit_.kind == "exit" else None
    yield from wait(log, 1.0 / spec.reading_rate_hz + 4.0 * spec.jitter_s)  # readings trail events
    return PassResult(entry, exit_, omega, t0, t1)


def hold_readings(log: ArrivalLog, spec: DetectorSpec, n_readings: int, timebase: TimeBase = "sample",
                  settle_s: float = 0.01):
    """At standstill: wait until ``n_readings`` sampled after now + settle have arrived.
    Returns (theta_mean_rad, h_mm array, v_mm array); empty arrays if the beam is off."""
    yield from wait(log, settle_s)
    t_mark = yield from now(log)
    yield from wait(log, spec.latency_max_s + n_readings / spec.reading_rate_hz)
    t_end = yield from now(log)
    lat = spec.latency_s if timebase == "arrival" else 0.0
    lo = t_mark + (4.0 * spec.jitter_s if timebase == "arrival" else 0.0)
    _, h, v = log.on_readings(lo, t_end, timebase, lat)
    theta = float(np.mean(log.theta_at(np.linspace(t_mark, t_end, 16))))
    return theta, h, v
