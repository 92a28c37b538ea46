"""Job plans: ``localize``, ``align``, ``measure`` and ``flatness_grid`` (issues 5 and 10),
composed from the localization plan (backend/plans/localize.py) and the point procedure
(backend/plans/point.py).

The transmitter pose is the operator's rough entry (position within
``transmitter_position_tolerance_mm``, heading within ``transmitter_heading_tolerance_rad`` or
unknown) until points are located; ``backend.localization.setup.PoseTracker`` registers it from
every located point and sizes each point's search window: the first point(s) in a window as
wide as the tolerance, then narrow ones. Per point the operator is asked to place the detector,
the point is located, centred and measured (point.py), and its result, failure reason and
full-rate trace (event-model documents: start, descriptor, events, stop) are stored at once.

A device restart (the runner throws ``RecheckPose`` into the plan) re-measures one measured
point to check the pose and the laser height before the job goes on (backend/plans/recheck.py).
"""

from __future__ import annotations

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.analysis.averaging import revisit_due
from backend.localization.setup import EnteredPose, PoseTracker
from backend.localization.steps import THESIS_DETECTOR
from backend.plans import messages as m
from backend.plans.localize import LocalizeConfig
from backend.plans.point import (  # noqa: F401 - re-exported for the runner and older callers
    TraceLog,
    height_from_v_mm,
    point_procedure,
    recording,
    trace_documents,
)
from backend.plans.recheck import RecheckPose, reboot_check, reference_point

__all__ = ["RecheckPose", "job_plan", "flatness_grid", "single_point", "tracker_for"]


def _localize_config(spec: JobCreate) -> LocalizeConfig:
    return LocalizeConfig(spec=THESIS_DETECTOR)


def tracker_for(spec: JobCreate) -> PoseTracker:
    entered = EnteredPose(spec.transmitter_x_mm, spec.transmitter_y_mm, spec.transmitter_heading_rad,
                          spec.transmitter_position_tolerance_mm, spec.transmitter_heading_tolerance_rad)
    return PoseTracker(entered, placement_mm=max(spec.operator.placement_error_mm, 50.0))


def drift_revisit(first: PointPublic, tracker: PoseTracker, spec: JobCreate, cfg: LocalizeConfig, revisits: list,
                  sequence_index: float):
    """Measure the first point again; the (sequence index, height) pair is stored at once."""
    label = first.label or first.index + 1
    yield m.AskOperator(first.index, first.x_mm, first.y_mm,
                        f"Drift check: place the detector back at {label} "
                        f"(x {first.x_mm:.0f} mm, y {first.y_mm:.0f} mm)")
    yield m.Checkpoint()
    out = yield from point_procedure(first, tracker, spec, cfg)
    if out.status == "measured":
        st = out.values.get("stats") or {}
        # [sequence, height, time, standard uncertainty]: the budget's drift term (backend/jobs/results.py)
        revisits.append([sequence_index, out.values["height_mm"], st.get("t_s"), st.get("u_repeat_mm")])
        yield m.UpdateResult({"drift_revisits": revisits})
    else:
        yield m.UpdateResult({"drift_check_failed": f"{out.failure_reason}: {out.detail}"})


class _Job:
    """The grid plan's state across points (so that a restart check can be run between any two)."""

    def __init__(self, job: JobPublic, points: list[PointPublic], measure: bool):
        self.spec, self.points, self.measure = job.spec, points, measure
        self.cfg = _localize_config(job.spec)
        self.tracker = tracker_for(job.spec)
        self.stored = {p.index: p.model_dump() for p in points if p.state == "measured"}
        result = job.result or {}
        last = next((c for c in reversed(result.get("reboot_checks", [])) if c.get("re_registered")), None)
        after = last.get("after_sequence", 0) if last else -1  # re-registered at a restart: newer points only
        if last and last.get("located"):
            loc = last["located"]
            self.tracker.add(loc["x_mm"], loc["y_mm"], loc["distance_m"], loc["bearing_rad"])
        for p in points:
            if (p.state == "measured" and p.distance_m is not None and p.bearing_rad is not None
                    and (p.sequence or 0) > after):
                self.tracker.add(p.x_mm, p.y_mm, p.distance_m, p.bearing_rad)
        self.revisits = list(result.get("drift_revisits", []))
        self.checks = list(result.get("reboot_checks", []))
        self.sequence = max([p.sequence or 0 for p in points], default=0)
        self.failed = 0
        self.point_stats = dict(result.get("point_stats", {}))
        self.warmup = measure and job.spec.warmup_wait and not result.get("ready")

    def guarded(self, make_step):
        """Run the step ``make_step()``; a RecheckPose thrown into it runs the restart check and
        then the step again from its start."""
        while True:
            try:
                return (yield from make_step())
            except RecheckPose as exc:
                yield from self.recheck(str(exc) or "device restarted")

    def recheck(self, reason: str):
        while True:
            ref = reference_point(self.points, self.stored)
            if ref is None:  # nothing measured yet: nothing to compare; the search windows stay wide
                self.tracker.reset(self.tracker.entered)
                self.checks.append({"reason": reason, "measured": False, "agrees": None, "re_registered": True,
                                    "detail": "no point measured yet"})
                yield m.UpdateResult({"reboot_checks": self.checks})
                return
            try:
                return (yield from reboot_check(ref, self.stored[ref.index], self.tracker, self.spec, self.cfg,
                                                self.checks, reason, tuple(self.stored.values())))
            except RecheckPose as exc:  # restarted again during the check
                reason = str(exc) or reason

    def point(self, p: PointPublic):
        yield m.AskOperator(p.index, p.x_mm, p.y_mm,
                            f"Place the detector at {p.label or p.index + 1} (x {p.x_mm:.0f} mm, y {p.y_mm:.0f} mm)")
        yield m.Checkpoint()
        out = yield from point_procedure(p, self.tracker, self.spec, self.cfg, self.measure, self.warmup)
        return out

    def record(self, p: PointPublic, out):
        result = {k: v for k, v in out.values.items() if v is not None and k != "stats"}
        if out.status != "measured":
            result["failure_reason"] = out.failure_reason
        docs = trace_documents(out.log, p, out.t0_s, out.status,
                               {**result, "reason": out.detail, "searches": out.searches,
                                "beam_waits_s": out.beam_waits_s})
        yield m.RecordPoint(p.index, out.status, result, out.readings, docs, out.attempts)
        if out.status == "measured" and out.values.get("stats"):  # the budget's inputs (backend/jobs/results.py)
            self.point_stats[str(p.index)] = out.values["stats"]
            yield m.UpdateResult({"point_stats": self.point_stats})
        self.sequence += 1
        if out.status == "measured":
            self.warmup = False
            self.stored[p.index] = {**p.model_dump(), **result, "state": "measured"}
            self.tracker.add(p.x_mm, p.y_mm, out.values["distance_m"], out.values["bearing_rad"])
        else:
            self.failed += 1
        yield m.Checkpoint()


def flatness_grid(job: JobPublic, points: list[PointPublic], measure: bool = True):
    j = _Job(job, points, measure)
    spec = j.spec
    first = points[0] if points else None
    t_revisit, since_revisit = (yield m.Now()), 0
    for p in points:
        if p.state == "measured":
            continue
        out = yield from j.guarded(lambda p=p: j.point(p))
        yield from j.record(p, out)
        first_ok = first is not None and first.index in j.stored
        since_revisit += out.status == "measured"
        t_now = yield m.Now()
        if measure and first_ok and out.status == "measured" and p is not points[-1] and revisit_due(
                since_revisit, t_now - t_revisit, spec.drift_check_every, spec.drift_check_every_s):
            seq = j.sequence + 0.5
            yield from j.guarded(lambda seq=seq: drift_revisit(first, j.tracker, spec, j.cfg, j.revisits, seq))
            t_revisit, since_revisit = (yield m.Now()), 0
    first_ok = first is not None and first.index in j.stored
    if measure and first_ok and spec.drift_check and job.kind == "flatness_grid" and len(points) >= 2 and (
            not j.revisits or j.revisits[-1][0] < j.sequence):
        seq = j.sequence + 0.5
        yield from j.guarded(lambda: drift_revisit(first, j.tracker, spec, j.cfg, j.revisits, seq))
    pose = j.tracker.pose
    return {"points_failed": j.failed,
            "pose": {"x_mm": pose.x_mm, "y_mm": pose.y_mm, "heading_rad": pose.heading_rad}}


def single_point(job: JobPublic, points: list[PointPublic]):
    """``localize`` and ``align`` find the detector and centre the beam on it (bearing, distance,
    centring residual); ``measure`` also takes the reading."""
    return (yield from flatness_grid(job, points, measure=job.kind == "measure"))


PLANS = {"flatness_grid": flatness_grid, "localize": single_point, "align": single_point, "measure": single_point}


def job_plan(job: JobPublic, points: list[PointPublic]):
    if job.kind == "live":  # backend/plans/live.py builds on this module's pose tracker
        from backend.plans.live import live_plan

        return live_plan(job, points)
    return PLANS[job.kind](job, points)
