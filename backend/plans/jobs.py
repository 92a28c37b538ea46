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

from dataclasses import dataclass

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.analysis.averaging import AveragingRule, revisit_due
from backend.analysis.wander import WanderEvidence
from backend.localization.setup import EnteredPose, PoseTracker
from backend.localization.steps import THESIS_DETECTOR
from backend.plans import messages as m
from backend.plans.detector_view import for_detector
from backend.plans.localize import LocalizeConfig
from backend.plans.point import (  # noqa: F401 - re-exported for the runner and older callers
    PHASES,
    TraceLog,
    height_from_v_mm,
    point_procedure,
    recording,
    trace_documents,
)
from backend.plans.recheck import RecheckPose, reboot_check, reference_point

__all__ = ["GridOptions", "RecheckPose", "job_plan", "flatness_grid", "single_point", "tracker_for"]


@dataclass(frozen=True)
class GridOptions:
    """How a grid job spends its machine time (issue 13). ``fast_path``: once the pose is
    registered, try each point at its predicted bearing before searching (backend/plans/fastpath.py).
    ``adaptive_window``: the shortest measuring window follows the wander the job has seen
    (backend/analysis/wander.py) instead of the quality gate's fixed ``window_s``. Both off is the
    procedure before issue 13 (the baseline of ``laseralign bench grid``)."""

    fast_path: bool = True
    adaptive_window: bool = True


BASELINE = GridOptions(fast_path=False, adaptive_window=False)
EVIDENCE_WINDOW_FACTOR = 2.0  # a window that gathers wander evidence is twice the gate's window_s


def _localize_config(spec: JobCreate) -> LocalizeConfig:
    return LocalizeConfig(spec=THESIS_DETECTOR)


def tracker_for(spec: JobCreate) -> PoseTracker:
    entered = EnteredPose(spec.transmitter_x_mm, spec.transmitter_y_mm, spec.transmitter_heading_rad,
                          spec.transmitter_position_tolerance_mm, spec.transmitter_heading_tolerance_rad)
    return PoseTracker(entered, placement_mm=max(spec.operator.placement_error_mm, 50.0))


def drift_revisit(first: PointPublic, tracker: PoseTracker, spec: JobCreate, cfg: LocalizeConfig, revisits: list,
                  sequence_index: float, options: GridOptions = GridOptions(), rule_for=None):
    """Measure the first point again; the (sequence index, height) pair is stored at once."""
    label = first.label or first.index + 1
    t0 = yield m.Now()
    yield m.AskOperator(first.index, first.x_mm, first.y_mm,
                        f"Drift check: place the detector back at {label} "
                        f"(x {first.x_mm:.0f} mm, y {first.y_mm:.0f} mm)")
    yield m.Checkpoint()
    out = yield from point_procedure(first, tracker, spec, cfg, fast_path=options.fast_path, rule_for=rule_for)
    out.elapsed_s = (yield m.Now()) - t0
    if out.status == "measured":
        st = out.values.get("stats") or {}
        # [sequence, height, time, standard uncertainty]: the budget's drift term (backend/jobs/results.py)
        revisits.append([sequence_index, out.values["height_mm"], st.get("t_s"), st.get("u_repeat_mm")])
        yield m.UpdateResult({"drift_revisits": revisits})
    else:
        yield m.UpdateResult({"drift_check_failed": f"{out.failure_reason}: {out.detail}"})
    return out


class _Job:
    """The grid plan's state across points (so that a restart check can be run between any two)."""

    def __init__(self, job: JobPublic, points: list[PointPublic], measure: bool, options: GridOptions):
        self.spec, self.points, self.measure, self.options = job.spec, points, measure, options
        self.cfg = _localize_config(job.spec)
        self.tracker = tracker_for(job.spec)
        self.stored = {p.index: p.model_dump() for p in points if p.state == "measured"}
        result = job.result or {}
        last = next((c for c in reversed(result.get("reboot_checks", [])) if c.get("re_registered")), None)
        after = last.get("after_sequence", 0) if last else -1  # re-registered at a restart: newer points only
        if last and last.get("located"):
            loc = last["located"]
            self.tracker.add(loc["x_mm"], loc["y_mm"], loc["distance_m"], loc["bearing_rad"])
        stats = result.get("point_stats", {})
        for p in points:
            if (p.state == "measured" and p.distance_m is not None and p.bearing_rad is not None
                    and (p.sequence or 0) > after):
                # a resumed job registers each point with the distance's sigma it had (a fast-path
                # point's range is a scan slope or a prediction, not a 2 mm fit)
                sigma = (stats.get(str(p.index)) or {}).get("sigma_distance_m")
                self.tracker.add(p.x_mm, p.y_mm, p.distance_m, p.bearing_rad,
                                 **({} if sigma is None else {"sigma_distance_m": float(sigma)}))
        self.revisits = list(result.get("drift_revisits", []))
        self.checks = list(result.get("reboot_checks", []))
        self.sequence = max([p.sequence or 0 for p in points], default=0)
        self.failed = 0
        self.point_stats = dict(result.get("point_stats", {}))
        self.warmup = measure and job.spec.warmup_wait and not result.get("ready")
        self.phases = dict.fromkeys((*PHASES, "drift_revisits"), 0.0)  # machine time by phase (bench grid)
        self.fast = {"hit": 0, "swept": 0, "miss": 0, "searches": 0}
        self.evidence = WanderEvidence(self.cfg.spec.noise_h_mm, self.cfg.spec.reading_rate_hz)
        self.rules = self.rule_for if options.adaptive_window else None

    def count(self, out, revisit: bool = False) -> None:
        """Add a point's (or a revisit's) machine time by phase to the job's totals, and its
        measuring window to the wander evidence."""
        if out.status == "measured" and out.readings:
            self.evidence.add_window([r[2] for r in out.readings], out.values["distance_m"])
        if revisit:
            self.phases["drift_revisits"] += out.elapsed_s
            return
        for k, v in out.phases.items():
            self.phases[k] += v
        if out.fast_path:
            self.fast[out.fast_path] += 1
        self.fast["searches"] += out.searches

    def evidence_update(self) -> dict:
        """The wander evidence for the result (``wander_evidence``, backend/jobs/results.py), once
        there is any (a resumed job keeps the stored one until its own first long window)."""
        doc = self.evidence.document()
        return {} if doc is None else {"wander_evidence": doc}

    def rule_for(self, distance_m: float) -> AveragingRule:
        """The averaging rule at ``distance_m`` from the wander seen so far (backend/analysis/wander.py):
        without evidence (or after a change) a long window that gathers it; then the shortest window
        the evidence allows, never longer than the gate's window_s, closed on the evidence's upper
        bound of the wander variance and reported with its estimate (``averaging.reported_uncertainty``)."""
        q, spec = self.spec.quality, self.cfg.spec
        longest = max(q.max_window_s, q.window_s)
        var_c = self.evidence.correlated_var_mm2(distance_m)
        if var_c is None:  # the first window gathers twice the gate's; after a change, the gate's
            first = EVIDENCE_WINDOW_FACTOR if not self.evidence.windows else 1.0
            return AveragingRule(q.target_u_mm, min(first * q.window_s, longest), longest,
                                 white_noise_mm=spec.noise_h_mm)
        t = self.evidence.window_s(distance_m, q.target_u_mm, q.window_s)
        if t >= q.window_s:  # the floor needs the full window: issue 11's rule on the window's own data
            return AveragingRule(q.target_u_mm, q.window_s, longest, white_noise_mm=spec.noise_h_mm)
        return AveragingRule(q.target_u_mm, t, longest, white_noise_mm=spec.noise_h_mm,
                             assumed_correlation_s=self.evidence.tau_s, correlated_var_mm2=var_c, min_n_eff=2.0,
                             chunk_s=min(AveragingRule.chunk_s, max(t, 0.1)),
                             correlated_estimate_mm2=self.evidence.correlated_estimate_mm2(distance_m))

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
        out = yield from point_procedure(p, self.tracker, self.spec, self.cfg, self.measure, self.warmup,
                                         fast_path=self.options.fast_path, rule_for=self.rules)
        return out

    def record(self, p: PointPublic, out):
        result = {k: v for k, v in out.values.items() if v is not None and k != "stats"}
        if out.status != "measured":
            result["failure_reason"] = out.failure_reason
        docs = trace_documents(out.log, p, out.t0_s, out.status,
                               {**result, "reason": out.detail, "searches": out.searches,
                                "beam_waits_s": out.beam_waits_s, "fast_path": out.fast_path,
                                "phases_s": out.phases, "distance_method": out.distance_method})
        yield m.RecordPoint(p.index, out.status, result, out.readings, docs, out.attempts)
        if out.status == "measured" and out.values.get("stats"):  # the budget's inputs (backend/jobs/results.py)
            self.point_stats[str(p.index)] = out.values["stats"] | (
                {} if out.sigma_distance_m is None else {"sigma_distance_m": out.sigma_distance_m})
            yield m.UpdateResult({"point_stats": self.point_stats, **self.evidence_update()})
        self.sequence += 1
        if out.status == "measured":
            self.warmup = False
            self.stored[p.index] = {**p.model_dump(), **result, "state": "measured"}
            sigma = {} if out.sigma_distance_m is None else {"sigma_distance_m": out.sigma_distance_m}
            self.tracker.add(p.x_mm, p.y_mm, out.values["distance_m"], out.values["bearing_rad"], **sigma)
        else:
            self.failed += 1
        yield m.Checkpoint()


def flatness_grid(job: JobPublic, points: list[PointPublic], measure: bool = True,
                  options: GridOptions = GridOptions()):
    j = _Job(job, points, measure, options)
    spec = j.spec
    first = points[0] if points else None
    t_revisit, since_revisit = (yield m.Now()), 0
    for p in points:
        if p.state == "measured":
            continue
        out = yield from j.guarded(lambda p=p: j.point(p))
        j.count(out)
        yield from j.record(p, out)
        first_ok = first is not None and first.index in j.stored
        since_revisit += out.status == "measured"
        t_now = yield m.Now()
        if measure and first_ok and out.status == "measured" and p is not points[-1] and revisit_due(
                since_revisit, t_now - t_revisit, spec.drift_check_every, spec.drift_check_every_s):
            seq = j.sequence + 0.5
            out = yield from j.guarded(lambda seq=seq: drift_revisit(first, j.tracker, spec, j.cfg, j.revisits, seq,
                                                                     options, j.rules))
            j.count(out, revisit=True)
            if update := j.evidence_update():
                yield m.UpdateResult(update)
            t_revisit, since_revisit = (yield m.Now()), 0
    first_ok = first is not None and first.index in j.stored
    if measure and first_ok and spec.drift_check and job.kind == "flatness_grid" and len(points) >= 2 and (
            not j.revisits or j.revisits[-1][0] < j.sequence):
        seq = j.sequence + 0.5
        out = yield from j.guarded(lambda: drift_revisit(first, j.tracker, spec, j.cfg, j.revisits, seq, options,
                                                         j.rules))
        j.count(out, revisit=True)
        if update := j.evidence_update():
            yield m.UpdateResult(update)
    pose = j.tracker.pose
    return {"points_failed": j.failed,
            "pose": {"x_mm": pose.x_mm, "y_mm": pose.y_mm, "heading_rad": pose.heading_rad},
            "phases_s": j.phases, "fast_path": j.fast}


def single_point(job: JobPublic, points: list[PointPublic]):
    """``localize`` and ``align`` find the detector and centre the beam on it (bearing, distance,
    centring residual); ``measure`` also takes the reading."""
    return (yield from flatness_grid(job, points, measure=job.kind == "measure"))


PLANS = {"flatness_grid": flatness_grid, "localize": single_point, "align": single_point, "measure": single_point}


def job_plan(job: JobPublic, points: list[PointPublic], options: GridOptions | None = None):
    if job.kind == "live":  # backend/plans/live.py builds on this module's pose tracker
        from backend.plans.live import live_plan

        return live_plan(job, points)
    # the other kinds use detector 0 only: readings of other detectors still standing on the floor
    # (after a live job) must not reach them (backend/plans/detector_view.py)
    if options is not None and job.kind == "flatness_grid":
        return for_detector(flatness_grid(job, points, options=options), 0)
    return for_detector(PLANS[job.kind](job, points), 0)
