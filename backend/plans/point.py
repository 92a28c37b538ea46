"""One grid point, from search to stored reading (issue 5, made field-ready in issue 10).

Per point: search the window the pose tracker gives (backend/localization/setup.py: the wide
tolerance window until a point is located, then narrow); a point not found there is searched
again in a widened window before it is given up ("not found in window"). Then centre and
measure: the PSD readings over the quality window are averaged (height = -v, the PSD's vertical
axis points up and a higher surface lowers the spot) and their spread reported.

Faults are conditions, not exceptions (STYLE.md 11):

* readings that vanish while the beam is on the PSD (a person in the beam) are waited out, the
  laser on and the head still, up to ``beam_block_timeout_s``; then the point is measured again
  from its centring (the interrupted window is discarded). A block that outlasts every attempt
  fails the point with "beam blocked";
* a detector bumped during its measurement moves the readings: the spread (std of v) or the
  centring residual (mean h) fails the quality gate and the point is centred and measured
  again; every attempt failing the gate fails the point with "quality gate".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from api_schema.jobs import JobCreate, PointPublic
from backend.localization.log import ArrivalLog
from backend.localization.setup import PoseTracker, Window
from backend.localization.steps import wait
from backend.plans import messages as m
from backend.plans.fastpath import known_bearing, probe_pays, scan_fix
from backend.plans.localize import LocalizeConfig, LocalizeResult, Prior, localize
from backend.plans.measuring import AveragingRule, WarmupRule, averaged_readings, wait_until_ready

NOT_FOUND = "not found in window"
BEAM_BLOCKED = "beam blocked"
QUALITY_GATE = "quality gate"
AT_TRANSMITTER = "at the transmitter"
# a detector planned nearer than this to the transmitter's position cannot stand in its beam (the bodies
# overlap; at 0 the bearing is undefined: a grid point on the transmitter's entered position used to
# end the whole job with a ZeroDivisionError in Pose.predict, thirteenth session)
MIN_RANGE_MM = 50.0
BEAM_POLL_S = 0.25


def height_from_v_mm(v_mm: float) -> float:
    return -float(v_mm)


class TraceLog(ArrivalLog):
    """The arrival log plus the full telemetry samples, for the point's trace documents."""

    def __init__(self):
        super().__init__()
        self.telemetry: list = []

    def add(self, arrivals) -> None:
        super().add(arrivals)
        if arrivals is not None:
            self.telemetry += arrivals.telemetry


def recording(plan, log: ArrivalLog):
    """Pass a sub-plan through unchanged while keeping every answer it receives in ``log``
    (``messages.relay``: exceptions thrown in are forwarded, so its clean-up runs)."""

    def incoming(answer):
        if isinstance(answer, m.Arrivals):
            log.add(answer)
        return answer

    return (yield from m.relay(plan, incoming=incoming))


def trace_documents(log: TraceLog, point: PointPublic, t0_s: float, status: str, result: dict) -> list:
    """Event-model documents of one point: start, descriptor (units, shapes), events, stop."""
    tel = [s for s in log.telemetry if s.t_s >= t0_s]
    rd = [r for r in log.readings if r.t_arrival_s >= t0_s]
    return [
        ("start", {"point_index": point.index, "x_mm": point.x_mm, "y_mm": point.y_mm, "t0_s": t0_s}),
        ("descriptor", {"data_keys": {
            "telemetry": {"t_s": "s", "theta_rad": "rad", "theta_ref_rad": "rad", "voltage_v": "V",
                          "current_a": "A", "rate_hz": 500},
            "psd": {"t_sample_s": "s", "t_arrival_s": "s", "h_mm": "mm", "v_mm": "mm"}}}),
        ("event", {"stream": "telemetry", "t_s": [s.t_s for s in tel], "theta_rad": [s.theta_rad for s in tel],
                   "theta_ref_rad": [s.theta_ref_rad for s in tel], "voltage_v": [s.voltage_v for s in tel],
                   "current_a": [s.current_a for s in tel]}),
        ("event", {"stream": "psd", "t_sample_s": [r.t_sample_s for r in rd],
                   "t_arrival_s": [r.t_arrival_s for r in rd],
                   "h_mm": [None if math.isnan(r.h_mm) else r.h_mm for r in rd],
                   "v_mm": [None if math.isnan(r.v_mm) else r.v_mm for r in rd]}),
        ("stop", {"exit_status": status, **result}),
    ]


PHASES = ("search", "moves", "settle", "averaging", "beam_waits")


@dataclass
class PointOutcome:
    values: dict
    readings: list
    status: str  # measured | failed
    attempts: int
    log: TraceLog
    t0_s: float
    failure_reason: str = ""  # NOT_FOUND, BEAM_BLOCKED, QUALITY_GATE, AT_TRANSMITTER
    detail: str = ""
    searches: int = 0
    beam_waits_s: float = 0.0
    fast_path: str = ""  # "" not tried; "hit": on the PSD at the predicted bearing; "swept": found by the
    # fast scan over the window; "miss": neither, the full window search ran
    phases: dict = field(default_factory=lambda: dict.fromkeys(PHASES, 0.0))  # machine time by phase, s
    sigma_distance_m: float | None = None  # set on the fast path: the prediction's or the scan's (fastpath.py)
    elapsed_s: float = 0.0  # drift revisits: the whole revisit, prompt included
    distance_method: str = ""  # slope (full search), scan_slope (the fast path's scan) or pose (predicted)


def _prior(w: Window) -> Prior:
    return Prior(bearing_rad=w.bearing_rad, distance_m=w.distance_m, half_width_rad=w.half_width_rad,
                 distance_tolerance_m=w.distance_tolerance_m, wide=w.wide)


VANISHED_GAP_S = 0.25  # no reading for this long while the beam should be on the PSD: it was blocked


def _vanished(log: ArrivalLog, t_from_s: float, expected: int) -> bool:
    """Readings sampled since ``t_from_s`` that were off the PSD, or too few of them arrived."""
    rd = [r for r in log.readings if r.t_sample_s >= t_from_s]
    t_on = [r.t_sample_s for r in rd if r.on]
    # a stretch without readings inside the window (a person walking through a long adaptive window)
    gap = max((b - a for a, b in zip(t_on[:-1], t_on[1:], strict=True)), default=0.0) > VANISHED_GAP_S
    return any(not r.on for r in rd) or sum(r.on for r in rd) < 0.8 * expected or gap


def wait_for_beam(log: ArrivalLog, cfg: LocalizeConfig, timeout_s: float):
    """Laser on, head still: wait until three consecutive on-PSD readings sampled after now have
    arrived, at most ``timeout_s``. Returns (back, waited_s); laser off at the end."""
    t0 = yield m.Now()
    yield m.Laser(True)
    try:
        while True:
            yield from wait(log, BEAM_POLL_S)
            t = log.now_s
            rd = [r for r in log.readings if r.t_sample_s >= t0]
            if len(rd) >= 3 and all(r.on for r in rd[-3:]):
                return True, t - t0
            if t - t0 >= timeout_s:
                return False, t - t0
    finally:
        yield m.Laser(False)


def _fast_path(point: PointPublic, tracker: PoseTracker, cfg: LocalizeConfig, log: TraceLog, out: PointOutcome,
               window: Window):
    """The known-detector fast path (backend/plans/fastpath.py) once the pose is registered: the
    probe at the predicted bearing when it pays, else (or after a miss) one fast scan over the
    narrow window and the head moved to its fix. Returns a found ``LocalizeResult`` (distance: the
    scan's slope or the prediction) or None (not tried, or neither found it: the full search follows)."""
    if not tracker.registered or window.wide:
        return None
    distance_m, bearing_rad, sigma_b = tracker.pose.predict(point.x_mm, point.y_mm)
    prior = _prior(window)
    fp = None
    if probe_pays(distance_m, sigma_b, tracker.placement_sigma_mm(), len(tracker.located), prior, cfg):
        fp = yield from recording(known_bearing(log, bearing_rad, distance_m, cfg), log)
        out.phases["moves"] += fp.moves_s
        out.phases["settle"] += fp.reading_s
        out.fast_path = "hit"
    if fp is None or not fp.on_psd:
        out.fast_path = "miss"
        fp, pass_s = yield from recording(scan_fix(log, prior, cfg), log)
        out.phases["search"] += pass_s
        if fp is not None:
            out.phases["moves"] += fp.moves_s
        if fp is None or not fp.on_psd:
            yield m.Laser(False)
            return None
        out.fast_path = "swept"
    out.sigma_distance_m = fp.sigma_distance_m
    return LocalizeResult(found=True, bearing_rad=fp.bearing_rad, distance_m=fp.distance_m,
                          distance_method=fp.distance_method, h_mm=fp.h_mm, t_start_s=fp.t_start_s,
                          t_found_s=fp.t_end_s, t_end_s=fp.t_end_s)


def point_procedure(point: PointPublic, tracker: PoseTracker, spec: JobCreate, cfg: LocalizeConfig,
                    measure: bool = True, warmup: bool = False, fast_path: bool = True,
                    rule_for=None):
    """Locate and centre on one point, then (``measure``) measure it (module docstring). With
    ``fast_path`` and a registered pose, the point is first tried at its predicted bearing
    (backend/plans/fastpath.py); the window search runs only if the spot is not on the PSD.
    ``rule_for(distance_m)`` gives the averaging rule (default: the quality gate's).
    Returns a ``PointOutcome``."""
    log = TraceLog()
    t0 = yield m.Now()
    out = PointOutcome({"distance_m": None}, [], "failed", 0, log, t0)
    off_mm = math.hypot(point.x_mm - tracker.pose.x_mm, point.y_mm - tracker.pose.y_mm)
    if off_mm < MIN_RANGE_MM:  # nothing to search: the point fails with its reason, the job goes on
        out.failure_reason = AT_TRANSMITTER
        out.detail = (f"planned {off_mm:.0f} mm from the transmitter's position ({tracker.pose.x_mm:.0f}, "
                      f"{tracker.pose.y_mm:.0f}) mm, under {MIN_RANGE_MM:g} mm: a detector there is not in the beam; "
                      "move the point or the transmitter")
        return out
    window = tracker.window(point.x_mm, point.y_mm)
    widened = False
    prior = _prior(window)
    q = spec.quality
    last_reason, last_detail = QUALITY_GATE, "quality gate failed on every attempt"
    found_fast = (yield from _fast_path(point, tracker, cfg, log, out, window)) if fast_path and measure else None
    while out.attempts < q.max_attempts:
        out.attempts += 1
        if found_fast is not None:
            res, found_fast = found_fast, None
        else:
            out.searches += 1
            t_s = yield m.Now()
            res = yield from recording(localize(prior, cfg), log)
            out.phases["search"] += (yield m.Now()) - t_s
        if not res.found and math.isfinite(res.t_found_s):  # seen, then lost while centring: blocked
            back, waited = yield from recording(wait_for_beam(log, cfg, spec.beam_block_timeout_s), log)
            out.beam_waits_s += waited
            last_reason, last_detail = BEAM_BLOCKED, f"{res.reason}; waited {waited:.1f} s"
            continue
        if not res.found and last_reason == BEAM_BLOCKED:  # seen before, the beam still blocked: no wider search
            out.failure_reason, out.detail = BEAM_BLOCKED, f"{last_detail}; then {res.reason}"
            return out
        if not res.found:
            if not widened:  # a second search in a widened window, not counted as a measuring attempt
                widened, out.attempts = True, out.attempts - 1
                prior = _prior(tracker.widened(window, point.x_mm, point.y_mm))
                continue
            out.failure_reason, out.detail = NOT_FOUND, res.reason
            return out
        narrow = Prior(bearing_rad=res.bearing_rad, distance_m=res.distance_m,
                       half_width_rad=math.atan(max(spec.operator.placement_error_mm, 50.0) / 1000.0 / res.distance_m))
        if not measure:
            out.values = {"distance_m": res.distance_m, "bearing_rad": res.bearing_rad,
                          "centring_residual_mm": abs(res.h_mm)}
            out.status = "measured"
            return out
        # the averaging window follows the statistics (backend/plans/measuring.py, issue 11)
        rule = rule_for(res.distance_m) if rule_for is not None else None
        if rule is None:
            rule = AveragingRule(q.target_u_mm, q.window_s, max(q.max_window_s, q.window_s),
                                 white_noise_mm=cfg.spec.noise_h_mm)
        yield m.Laser(True)
        if warmup:  # the first point: wait until the laser height is stable (the "ready" state)
            ready, _checks = yield from wait_until_ready(log, cfg.spec, rule, WarmupRule())
            yield m.UpdateResult({"ready": ready})
            warmup = False
        t_on = yield m.Now()
        h, v, est, t_mid = yield from averaged_readings(log, cfg.spec, rule, aligned=rule_for is not None)
        yield m.Laser(False)
        t_off = yield m.Now()
        out.phases["averaging"] += t_off - t_on
        n = max(3, int(round(2.0 * max(t_mid - t_on, 0.0) * cfg.spec.reading_rate_hz)))
        if v.size < 3 or _vanished(log, t_on + 0.01, n):
            t_w = yield m.Now()
            back, waited = yield from recording(wait_for_beam(log, cfg, spec.beam_block_timeout_s), log)
            out.phases["beam_waits"] += (yield m.Now()) - t_w
            out.beam_waits_s += waited
            last_reason, last_detail = BEAM_BLOCKED, (
                f"readings vanished during the measurement; {'back' if back else 'still blocked'} after {waited:.1f} s")
            prior = narrow
            continue
        spread = float(np.std(v, ddof=1))
        residual = abs(float(np.mean(h)))
        bearing = res.bearing_rad
        if res.distance_method in ("pose", "scan_slope"):  # fast path: the bearing from the window's angle and mean h
            theta = float(np.mean(log.theta_at(np.linspace(t_on, max(2.0 * t_mid - t_on, t_on), 16))))
            bearing = theta - math.atan(float(np.mean(h)) / (1000.0 * res.distance_m))
        out.values = {"height_mm": height_from_v_mm(float(np.mean(v))), "spread_mm": spread,
                      "centring_residual_mm": residual, "distance_m": res.distance_m, "bearing_rad": bearing}
        out.distance_method = res.distance_method
        if est is not None:
            out.values["stats"] = {"t_s": t_mid, "u_repeat_mm": est.u_mm, "n_eff": est.n_eff, "n": est.n,
                                   "window_s": rule.min_window_s, "distance_m": res.distance_m}
            if est.white_var_mm2 is not None:  # the result redoes u with the job's final wander evidence
                out.values["stats"] |= {"white_var_mm2": est.white_var_mm2, "ou_factor": est.ou_factor,
                                        "white_only": est.white_only}
        out.readings = [(float(i), float(hh), float(vv)) for i, (hh, vv) in enumerate(zip(h, v, strict=True))]
        if spread <= q.max_spread_mm and residual <= q.max_centring_residual_mm:
            out.status, out.failure_reason, out.detail = "measured", "", ""
            return out
        last_reason, last_detail = QUALITY_GATE, (
            f"spread {spread:.3f} mm (gate {q.max_spread_mm}), "
            f"centring residual {residual:.3f} mm (gate {q.max_centring_residual_mm})")
        prior = narrow
    out.failure_reason, out.detail = last_reason, last_detail
    return out
