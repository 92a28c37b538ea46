"""The measuring window as a plan step: hold the beam on the detector and average its readings
until the statistics say the mean is good enough (backend/analysis/averaging.py), and the warm-up
wait (the laser is "ready" when its height at a fixed point has stopped creeping)."""

from __future__ import annotations

import numpy as np

from backend.analysis.averaging import (
    AveragingRule,
    MeanEstimate,
    WarmupRule,
    averaging_done,
    reported_uncertainty,
    warmed_up,
)
from backend.localization.log import ArrivalLog
from backend.localization.steps import DetectorSpec, now, wait
from backend.plans import messages as m

SETTLE_S = 0.01
ALIGN_PAD_S = 0.002


def averaged_readings(log: ArrivalLog, spec: DetectorSpec, rule: AveragingRule, aligned: bool = False):
    """At standstill, laser on: readings sampled from now on, in chunks, until ``averaging_done``.
    Only readings that surely arrived (sample time <= now - latency bound) are used, so the window
    is contiguous. ``aligned``: the first check falls exactly at the end of the shortest window
    (else at the next whole chunk). Returns (h_mm, v_mm, MeanEstimate of v or None, t_mid_s)."""
    yield from wait(log, SETTLE_S)
    t_mark = yield from now(log)
    t_first = t_mark + rule.min_window_s + spec.latency_max_s
    t_now = t_mark
    while True:
        # aligned: up to the end of the shortest window, plus one 500 Hz period (the device's clock
        # advances in 2 ms steps; a wait that ends a step short would cost a whole chunk)
        dt = (max(min(rule.chunk_s, t_first - t_now + ALIGN_PAD_S), ALIGN_PAD_S)
              if aligned and t_now < t_first - 1e-9 else rule.chunk_s)
        yield from wait(log, dt)  # short waits: a driver may buffer only ~1 s of readings
        t_now = yield from now(log)
        if t_now < t_first - 1e-9:
            continue
        t_safe = t_now - spec.latency_max_s
        _, h, v = log.on_readings(t_mark, t_safe, "sample", 0.0)
        elapsed = t_safe - t_mark
        if aligned:  # the loop's own 1e-9 tolerance says the shortest window is reached
            elapsed = max(elapsed, rule.min_window_s)
        if v.size < 3 and elapsed >= rule.min_window_s:  # the beam is off the detector
            break
        if averaging_done(v, elapsed, rule):
            break
    est = reported_uncertainty(v, max(t_safe - t_mark, 1e-3), rule) if v.size >= 3 else None
    return h, v, est, 0.5 * (t_mark + t_safe)


def wait_until_ready(log: ArrivalLog, spec: DetectorSpec, rule: AveragingRule, warmup: WarmupRule):
    """Watch the height of the point the beam is on: one averaged window every ``interval_s``
    until ``warmed_up`` or ``max_wait_s``. Emits the "ready" state. Returns (ready, checks)."""
    t0 = yield from now(log)
    checks: list[tuple[float, float, float]] = []
    while True:
        _h, v, est, t_mid = yield from averaged_readings(log, spec, rule)
        if est is not None:
            checks.append((t_mid, -est.mean_mm, est.u_mm))
        arr = np.array(checks).reshape(-1, 3)
        ready = warmed_up(arr[:, 0], arr[:, 1], arr[:, 2], warmup)
        t = yield from now(log)
        yield m.Emit({"type": "ready", "ready": ready, "checks": len(checks), "elapsed_s": t - t0})
        if ready or t - t0 >= warmup.max_wait_s:
            return ready, checks
        yield m.Checkpoint()
        yield from wait(log, max(warmup.interval_s - (t - t_mid), 0.0))


__all__ = ["AveragingRule", "MeanEstimate", "WarmupRule", "averaged_readings", "wait_until_ready"]
