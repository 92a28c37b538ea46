"""The live levelling job (issue 13, docs/levelling.md "The live cycle"): one detector per foot,
the transmitter cycling between them, every foot's height, deviation and shim refreshed.

1. Place and locate: foot i gets detector i (the operator is asked to put it there; the simulated
   operator does it when unattended). Each detector is located with the grid job's procedure
   (backend/plans/point.py: the rough-setup tolerance window first, then narrow windows as the
   pose registers), seeing only its own detector's events (backend/plans/detector_view.py).
2. Cycle: the feet in order of bearing, each revisited by the known-detector fast path
   (backend/plans/revisit.py ``visit``: move, settle, dwell, no search). The readings of a visit
   arrive ~latency later, while the head is on its way to the next foot: they are collected when
   they have arrived and the foot updated then (its height, and its bearing corrected from h).
   After every foot update the LiveState document (backend/analysis/live.py: shims from
   backend/analysis/shims.py with the job's reference and shim set) is emitted to the stream.
3. A foot whose readings do not come (the detector knocked or taken away, the beam blocked) is
   "lost": the cycle goes on with the others, and each cycle retries it by a window search
   (backend/plans/localize.py, the placement tolerance around its last bearing).
4. The operator's requests (``m.TakeRequests``) are taken between feet: ``stop`` ends the job;
   ``soft_foot`` runs the guided soft-foot check on one foot (read, "loosen the bolt", read,
   "tighten it", read; soft_foot_mm = loosened - before). ``duration_s`` ends the job by itself,
   counted from the start of the cycle.
5. The end (stop or duration): the final state is recorded as a measurement, one point per foot
   (label = foot label) with its last reading; a foot that is lost or was never read is recorded
   failed with the reason, so the job ends completed only if every foot was read.
"""

from __future__ import annotations

import math

import numpy as np

from api_schema.jobs import JobPublic, PointPublic
from backend.analysis.live import FootTrack, live_state
from backend.localization.steps import THESIS_DETECTOR, DetectorSpec
from backend.plans import messages as m
from backend.plans.detector_view import for_detector
from backend.plans.jobs import tracker_for
from backend.plans.localize import LocalizeConfig, Prior, localize
from backend.plans.point import point_procedure
from backend.plans.revisit import (
    KnownDetector,
    RevisitConfig,
    detector_bearing_rad,
    readings_in,
    revisit,
    visit,
)

SOFT_FOOT_SETTLE_S = 0.5  # after the operator confirms a soft-foot step, before the reading
LOST = "detector lost"
NEVER_READ = "never read"
KEEP_READINGS_S = 2.0  # readings older than this (sample time) are dropped from the cycle's buffer


class _Live:
    def __init__(self, job: JobPublic, spec_detector: DetectorSpec):
        self.job, self.spec = job, job.spec
        self.feet = [FootTrack(f.label, f.x_mm, f.y_mm, i) for i, f in enumerate(self.spec.feet)]
        self.known: dict[int, KnownDetector] = {}
        self.cfg = LocalizeConfig(spec=spec_detector)
        self.rcfg = RevisitConfig(spec=spec_detector, move_controller=self.cfg.move_controller)
        self.tracker = tracker_for(self.spec)
        self.buffer: list = []  # every detector's readings still wanted
        self.pending: list = []  # (foot index, Visit) whose readings are in flight
        self.cycles = 0
        self.soft_foot: dict | None = None
        self.soft_checks: list = []
        self.stopped_by = ""

    def state(self, t_s: float, job_state: str = "running"):
        s = self.spec
        return live_state(self.job.id, job_state, self.feet, s.reference, s.tolerance_mm, s.shim_set_mm, t_s,
                          self.cycles, self.soft_foot)

    def emit(self, t_s: float):
        yield m.Emit({"type": "live", **self.state(t_s).model_dump(mode="json")})

    # ---- locating -------------------------------------------------------------------------------
    def locate(self, i: int):
        f = self.feet[i]
        point = PointPublic(index=i, x_mm=f.x_mm, y_mm=f.y_mm, label=f.label)
        out = yield from for_detector(point_procedure(point, self.tracker, self.spec, self.cfg, measure=False), i,
                                      self.buffer)
        if out.status == "measured":
            d, b = out.values["distance_m"], out.values["bearing_rad"]
            self.known[i] = KnownDetector(b, d, i)
            self.tracker.add(f.x_mm, f.y_mm, d, b)
            f.reason = ""
        else:
            f.lose(f"{out.failure_reason}: {out.detail}")

    def search_again(self, i: int):
        """A lost foot: a window search around its last bearing (or the pose's prediction)."""
        f = self.feet[i]
        k = self.known.get(i)
        if k is None:
            yield from self.locate(i)
            return
        half = math.atan(max(self.spec.operator.placement_error_mm, 50.0) / 1000.0 / k.distance_m)
        res = yield from for_detector(localize(Prior(bearing_rad=k.bearing_rad, distance_m=k.distance_m,
                                                     half_width_rad=half), self.cfg), i, self.buffer)
        yield m.Laser(True)
        if not res.found:
            f.lose(f"{LOST}: {res.reason} (searched again)")
            return
        self.known[i] = KnownDetector(res.bearing_rad, res.distance_m, i)
        t = yield m.Now()
        f.update(-res.v_mm, math.nan, t, [], abs(res.h_mm))
        f.spread_mm = None
        yield from self.emit(t)

    # ---- the cycle ----------------------------------------------------------------------------
    def collect(self, t_now: float, everything: bool = False):
        """Update the feet whose visits' readings have all arrived by ``t_now``."""
        still = []
        for i, v in self.pending:
            if v.ready_at_s > t_now + 1e-9 and not everything:
                still.append((i, v))
                continue
            rows = readings_in(self.buffer, i, v.t0_s, v.t1_s)
            f = self.feet[i]
            if len(rows) < self.rcfg.min_readings:
                f.lose(f"{LOST}: no reading on the PSD at the known bearing ({len(rows)} in the dwell)")
            else:
                arr = np.asarray(rows, float)
                h, vv = float(np.mean(arr[:, 1])), float(np.mean(arr[:, 2]))
                spread = float(np.std(arr[:, 2], ddof=1)) if len(rows) > 1 else 0.0
                f.update(-vv, spread, v.t1_s, rows, abs(h))
                k = self.known[i]  # re-centre from h at the next visit (revisit.py, eq 5.2 geometry)
                self.known[i] = KnownDetector(detector_bearing_rad(v, rows), k.distance_m, i)
            yield from self.emit(t_now)
        self.pending = still
        t_keep = t_now - KEEP_READINGS_S
        if self.pending:
            t_keep = min(t_keep, min(v.t0_s for _, v in self.pending))
        self.buffer = [r for r in self.buffer if r.t_sample_s >= t_keep]

    def flush(self):
        """Wait until every visit's readings have arrived and take them."""
        if self.pending:
            t = yield m.Now()
            ready = max(v.ready_at_s for _, v in self.pending)
            if ready > t:
                got = yield m.Wait(ready - t)
                self.buffer.extend(got.readings)
        t = yield m.Now()
        yield from self.collect(t, everything=True)

    def step(self, i: int):
        """One foot of the cycle: the fast path, or a window search when it is lost."""
        if self.feet[i].state == "lost" or i not in self.known:
            yield from self.flush()
            yield from self.search_again(i)
            return
        if any(j == i for j, _ in self.pending):  # its previous readings first (a cycle of one live foot)
            yield from self.flush()
        v, got = yield from visit(self.known[i], self.rcfg)
        self.buffer.extend(got.readings)
        if not v.settled:
            self.feet[i].lose(f"{LOST}: the head did not settle on its bearing")
        else:
            self.pending.append((i, v))
        yield from self.collect(got.t_s)

    # ---- soft foot ----------------------------------------------------------------------------
    def soft_foot_check(self, label: str):
        """Guided soft-foot check (module docstring 4); the result goes into the foot's
        soft_foot_mm and the job result's ``soft_foot_checks``."""
        i = next((k for k, f in enumerate(self.feet) if f.label == label), None)
        if i is None:  # the route checks labels; a stale request is only noted
            self.soft_checks.append({"label": label, "ok": False, "reason": "no such foot"})
            yield m.UpdateResult({"soft_foot_checks": self.soft_checks})
            return
        f = self.feet[i]
        yield from self.flush()
        check = {"label": label, "ok": False}
        steps = [("loosen", f"Soft-foot check of foot {label}: loosen its hold-down bolt, then confirm"),
                 ("tighten", f"Soft-foot check of foot {label}: tighten the bolt again, then confirm")]
        heights = []
        try:
            for n in range(3):
                t = yield m.Now()
                self.soft_foot = {"label": label, "step": "reading", "text": f"Reading foot {label}"}
                yield from self.emit(t)
                if i not in self.known or f.state == "lost":
                    check["reason"] = f"foot {label} is lost: {f.reason}"
                    break
                res = yield from revisit(self.known[i], self.rcfg)
                if not res.found:
                    f.lose(f"{LOST}: {res.reason}")
                    check["reason"] = res.reason
                    break
                self.known[i] = res.known
                f.update(res.height_mm, res.spread_mm, res.t_end_s, res.readings, abs(res.h_mm))
                heights.append(res.height_mm)
                if n == 2:
                    break
                step, text = steps[n]
                self.soft_foot = {"label": label, "step": step, "text": text}
                t = yield m.Now()
                yield from self.emit(t)
                yield m.AskOperator(i, f.x_mm, f.y_mm, text, detector=i, place=False)
                yield m.Checkpoint()
                # a loosened (or re-tightened) foot springs and settles; and the readings of the dwell
                # must all be sampled after the change, not partly before the operator's pause
                yield m.Wait(SOFT_FOOT_SETTLE_S)
            if len(heights) >= 2:
                f.soft_foot_mm = heights[1] - heights[0]
                check.update(ok=True, soft_foot_mm=f.soft_foot_mm, heights_mm=heights)
        finally:
            self.soft_foot = None
        self.soft_checks.append(check)
        yield m.UpdateResult({"soft_foot_checks": self.soft_checks})
        yield m.Laser(True)
        t = yield m.Now()
        yield from self.emit(t)

    # ---- requests and the end -----------------------------------------------------------------
    def requests(self):
        """Handle the operator's requests; True when the job is to stop."""
        reqs = yield m.TakeRequests()
        for r in reqs or []:
            if r.get("kind") == "stop":
                self.stopped_by = "stop"
                return True
            if r.get("kind") == "soft_foot":
                yield from self.soft_foot_check(r.get("label", ""))
        return False

    def record(self):
        for i, f in enumerate(self.feet):
            ok = f.state == "live" and f.height_mm is not None
            values = {"distance_m": self.known[i].distance_m if i in self.known else None,
                      "bearing_rad": self.known[i].bearing_rad if i in self.known else None}
            if ok:
                values.update(height_mm=f.height_mm, spread_mm=f.spread_mm,
                              centring_residual_mm=f.centring_residual_mm)
            else:
                values["failure_reason"] = LOST if f.state == "lost" else NEVER_READ
            values = {k: v for k, v in values.items() if v is not None and not (isinstance(v, float) and math.isnan(v))}
            docs = [("start", {"point_index": i, "label": f.label, "x_mm": f.x_mm, "y_mm": f.y_mm,
                               "detector": f.detector}),
                    ("descriptor", {"data_keys": {"psd": {"t_sample_s": "s", "h_mm": "mm", "v_mm": "mm"}}}),
                    ("event", {"stream": "psd", "t_sample_s": [r[0] for r in f.readings],
                               "h_mm": [r[1] for r in f.readings], "v_mm": [r[2] for r in f.readings]}),
                    ("stop", {"exit_status": "measured" if ok else "failed", "reason": f.reason,
                              "updated_at_s": f.updated_at_s, "soft_foot_mm": f.soft_foot_mm})]
            yield m.RecordPoint(i, "measured" if ok else "failed", values, [tuple(r) for r in f.readings], docs,
                                max(1, len(f.updates_s)))


def live_plan(job: JobPublic, points: list[PointPublic], detector_spec: DetectorSpec = THESIS_DETECTOR):
    """The live job's plan (module docstring). Returns the job result: the final LiveState
    (``live``), the number of cycles and how the job ended."""
    lv = _Live(job, detector_spec)
    spec = lv.spec
    t = yield m.Now()
    yield from lv.emit(t)
    stop = False
    for i, f in enumerate(lv.feet):
        yield m.AskOperator(i, f.x_mm, f.y_mm, f"Place detector {i + 1} on foot {f.label} "
                            f"(x {f.x_mm:.0f} mm, y {f.y_mm:.0f} mm)", detector=i)
        yield m.Checkpoint()
        yield from lv.locate(i)
        t = yield m.Now()
        yield from lv.emit(t)
        stop = yield from lv.requests()
        if stop:
            break
    order = sorted(range(len(lv.feet)), key=lambda k: lv.known[k].bearing_rad if k in lv.known else math.inf)
    t_cycle0 = yield m.Now()
    yield m.Laser(True)
    try:
        while not stop:
            for i in order:
                yield m.Checkpoint()
                stop = yield from lv.requests()
                t = yield m.Now()
                if not stop and spec.duration_s is not None and t - t_cycle0 >= spec.duration_s:
                    lv.stopped_by, stop = "duration", True
                if stop:
                    break
                yield from lv.step(i)
            else:
                lv.cycles += 1
        yield from lv.flush()
    finally:
        yield m.Laser(False)
    yield from lv.record()
    t = yield m.Now()
    final = lv.state(t, "stopping").model_dump(mode="json")
    yield m.Emit({"type": "live", **final})
    return {"live": final, "cycles": lv.cycles, "ended_by": lv.stopped_by,
            "soft_foot_checks": lv.soft_checks, "live_s": t - t_cycle0}
