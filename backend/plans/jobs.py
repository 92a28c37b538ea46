"""Job plans: ``localize``, ``align``, ``measure`` and ``flatness_grid`` (issue 5), composed
from the localization plan (backend/plans/localize.py).

Per point: ask the operator to place the detector, predict its bearing and distance from the
transmitter pose (re-registered from the located points once three are known), search the
grid-prior window, centre the beam on the PSD, then measure: the PSD readings over a window are
averaged (height = -v, the PSD's vertical axis points up and a higher surface lowers the spot
on it) and their spread reported; if the spread or the centring residual fail the quality gate
the point is centred and measured again. Every point's full-rate trace is stored as
event-model documents (start, descriptor, events, stop).
"""

from __future__ import annotations

import math

import numpy as np

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.analysis.averaging import revisit_due
from backend.localization.geometry import window_half_width_rad
from backend.localization.log import ArrivalLog
from backend.localization.pose import Pose, register_pose
from backend.localization.steps import THESIS_DETECTOR
from backend.plans import messages as m
from backend.plans.localize import LocalizeConfig, Prior, localize
from backend.plans.measuring import AveragingRule, WarmupRule, averaged_readings, wait_until_ready

HEADING_SIGMA_RAD = 0.01  # operator-entered transmitter heading before registration (~0.6 deg)
POSITION_SIGMA_MM = 20.0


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
    """Pass a sub-plan through unchanged while keeping every answer it receives in ``log``."""
    answer = None
    while True:
        try:
            msg = plan.send(answer)
        except StopIteration as stop:
            return stop.value
        answer = yield msg
        if isinstance(answer, m.Arrivals):
            log.add(answer)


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


def _prior_pose(spec: JobCreate) -> Pose:
    cov = np.diag([POSITION_SIGMA_MM**2, POSITION_SIGMA_MM**2, HEADING_SIGMA_RAD**2])
    return Pose(spec.transmitter_x_mm, spec.transmitter_y_mm, spec.transmitter_heading_rad, cov)


def point_procedure(point: PointPublic, pose: Pose, spec: JobCreate, cfg: LocalizeConfig, measure: bool = True,
                    warmup: bool = False):
    """Locate and centre on one point, then (``measure``) measure it.
    Returns (values, readings, status, attempts, log, t0_s, reason)."""
    log = TraceLog()
    t0 = yield m.Now()
    distance_m, bearing, sigma_b = pose.predict(point.x_mm, point.y_mm)
    placement_tol = max(spec.operator.placement_error_mm, 50.0)
    prior = Prior(bearing_rad=bearing, distance_m=distance_m,
                  half_width_rad=window_half_width_rad(distance_m, placement_tol, sigma_b))
    q = spec.quality
    values: dict = {}
    readings: list = []
    for attempt in range(1, q.max_attempts + 1):
        res = yield from recording(localize(prior, cfg), log)
        if not res.found:
            return {"distance_m": None}, [], "failed", attempt, log, t0, res.reason
        if not measure:
            values = {"distance_m": res.distance_m, "bearing_rad": res.bearing_rad,
                      "centring_residual_mm": abs(res.h_mm)}
            return values, [], "measured", attempt, log, t0, ""
        yield m.Laser(True)
        rule = AveragingRule(q.target_u_mm, q.window_s, max(q.max_window_s, q.window_s),
                             white_noise_mm=cfg.spec.noise_h_mm)
        if warmup:
            ready, _checks = yield from wait_until_ready(log, cfg.spec, rule, WarmupRule())
            yield m.UpdateResult({"ready": ready})
        h, v, est, t_mid = yield from averaged_readings(log, cfg.spec, rule)
        yield m.Laser(False)
        if len(v) < 3:
            prior = Prior(bearing_rad=res.bearing_rad, distance_m=res.distance_m, half_width_rad=prior.half_width_rad)
            continue
        spread = float(np.std(v, ddof=1))
        residual = abs(float(np.mean(h)))
        values = {"height_mm": height_from_v_mm(float(np.mean(v))), "spread_mm": spread,
                  "centring_residual_mm": residual, "distance_m": res.distance_m, "bearing_rad": res.bearing_rad,
                  "stats": {"t_s": t_mid, "u_repeat_mm": est.u_mm, "n_eff": est.n_eff, "n": est.n}}
        readings = [(float(i), float(hh), float(vv)) for i, (hh, vv) in enumerate(zip(h, v, strict=True))]
        if spread <= q.max_spread_mm and residual <= q.max_centring_residual_mm:
            return values, readings, "measured", attempt, log, t0, ""
        prior = Prior(bearing_rad=res.bearing_rad, distance_m=res.distance_m, half_width_rad=prior.half_width_rad)
    return values, readings, "failed", q.max_attempts, log, t0, "quality gate failed on every attempt"


def _localize_config(spec: JobCreate) -> LocalizeConfig:
    return LocalizeConfig(spec=THESIS_DETECTOR)


def _register(located, spec: JobCreate, pose: Pose) -> Pose:
    if len(located) < 3:
        return pose
    xy = np.array([r[:2] for r in located])
    return register_pose(xy, [r[2] for r in located], [r[3] for r in located],
                         placement_sigma_mm=max(spec.operator.placement_error_mm, 1.0) / 2, guess=pose)


def drift_revisit(first: PointPublic, pose: Pose, spec: JobCreate, cfg: LocalizeConfig, revisits: list,
                  sequence_index: float):
    """Measure the first point again; the (sequence index, height) pair is stored at once."""
    label = first.label or first.index + 1
    yield m.AskOperator(first.index, first.x_mm, first.y_mm,
                        f"Drift check: place the detector back at {label} "
                        f"(x {first.x_mm:.0f} mm, y {first.y_mm:.0f} mm)")
    yield m.Checkpoint()
    values, _readings, status, _attempts, _log, _t0, reason = yield from point_procedure(first, pose, spec, cfg)
    if status == "measured":
        st = values["stats"]
        revisits.append([sequence_index, values["height_mm"], st["t_s"], st["u_repeat_mm"]])
        yield m.UpdateResult({"drift_revisits": revisits})
    else:
        yield m.UpdateResult({"drift_check_failed": reason})


def flatness_grid(job: JobPublic, points: list[PointPublic], measure: bool = True):
    spec = job.spec
    cfg = _localize_config(spec)
    pose = _prior_pose(spec)
    located = [(p.x_mm, p.y_mm, p.distance_m, p.bearing_rad) for p in points
               if p.state == "measured" and p.distance_m is not None]
    revisits = list((job.result or {}).get("drift_revisits", []))
    sequence = max([p.sequence or 0 for p in points], default=0)
    measured = sum(p.state == "measured" for p in points)
    first_ok = bool(points) and points[0].state == "measured"
    failed = 0
    point_stats = dict((job.result or {}).get("point_stats", {}))
    warmup = measure and spec.warmup_wait and not (job.result or {}).get("ready")
    t_revisit, since_revisit = (yield m.Now()), 0
    for p in points:
        if p.state == "measured":
            continue
        pose = _register(located, spec, pose)
        yield m.AskOperator(p.index, p.x_mm, p.y_mm,
                            f"Place the detector at {p.label or p.index + 1} (x {p.x_mm:.0f} mm, y {p.y_mm:.0f} mm)")
        yield m.Checkpoint()
        values, readings, status, attempts, log, t0, reason = yield from point_procedure(p, pose, spec, cfg, measure,
                                                                                         warmup)
        warmup = warmup and status != "measured"
        result = {k: v for k, v in values.items() if v is not None and k != "stats"}
        docs = trace_documents(log, p, t0, status, {**result, "reason": reason})
        yield m.RecordPoint(p.index, status, result, readings, docs, attempts)
        if status == "measured" and "stats" in values:  # the budget's inputs (backend/jobs/results.py)
            point_stats[str(p.index)] = values["stats"]
            yield m.UpdateResult({"point_stats": point_stats})
        yield m.Checkpoint()
        sequence += 1
        if status == "measured":
            located.append((p.x_mm, p.y_mm, values["distance_m"], values["bearing_rad"]))
            measured += 1
        else:
            failed += 1
        if p.index == points[0].index:
            first_ok = status == "measured"
        since_revisit += status == "measured"
        t_now = yield m.Now()
        if measure and first_ok and status == "measured" and p is not points[-1] and revisit_due(
                since_revisit, t_now - t_revisit, spec.drift_check_every, spec.drift_check_every_s):
            yield from drift_revisit(points[0], _register(located, spec, pose), spec, cfg, revisits, sequence + 0.5)
            t_revisit, since_revisit = (yield m.Now()), 0
    if measure and first_ok and spec.drift_check and job.kind == "flatness_grid" and len(points) >= 2 and (
            not revisits or revisits[-1][0] < sequence):
        yield from drift_revisit(points[0], _register(located, spec, pose), spec, cfg, revisits, sequence + 0.5)
    return {"points_failed": failed, "pose": {"x_mm": pose.x_mm, "y_mm": pose.y_mm, "heading_rad": pose.heading_rad}}


def single_point(job: JobPublic, points: list[PointPublic]):
    """``localize`` and ``align`` find the detector and centre the beam on it (bearing, distance,
    centring residual); ``measure`` also takes the reading."""
    return (yield from flatness_grid(job, points, measure=job.kind == "measure"))


PLANS = {"flatness_grid": flatness_grid, "localize": single_point, "align": single_point, "measure": single_point}


def job_plan(job: JobPublic, points: list[PointPublic]):
    return PLANS[job.kind](job, points)
