"""The state of a live levelling job (issue 13, docs/levelling.md): each foot's latest height and
when it was read, and the deviation and shim of every foot from ``backend.analysis.shims`` — the
same function, reference and shim set as ``laseralign shims``, so both print the same numbers.

Pure: the live plan (backend/plans/live.py) keeps a ``FootTrack`` per foot and calls
``live_state`` after every update; the route recomputes the ages at its own "now".

* Which feet enter the plane: every foot with a height whose detector is not lost. A lost foot's
  last height may no longer be true (the detector was knocked or taken away), so it gets no
  deviation or shim until it is found again; with fewer than three such feet there is no plane.
* ``deviation_mm`` = h_i - P(x_i, y_i) (<= 0: the reference plane lies on or above every foot);
  ``shim_mm`` = the shim under the foot (the shim-set stack's total with a shim set);
  ``in_tolerance``: |shim_mm| <= tolerance_mm (the foot needs no more shim than the tolerance).
* ``cycle_s``: the median time between two refreshes of the same foot, over the last
  ``INTERVALS_KEPT`` refreshes of every foot.
* ``three-point``: the plane through the first three feet in the plane (the job has no ref_points
  field; with every foot live, feet 0, 1 and 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from api_schema.live import LiveFootState, LiveState
from backend.analysis.shims import compute_shims

INTERVALS_KEPT = 20
DEFAULT_TOLERANCE_MM = 0.05  # a live job without tolerance_mm: a foot within 0.05 mm needs no shim


@dataclass
class FootTrack:
    label: str
    x_mm: float
    y_mm: float
    detector: int
    state: str = "waiting"  # waiting | live | lost
    height_mm: float | None = None
    spread_mm: float | None = None
    centring_residual_mm: float | None = None
    n_readings: int = 0
    updated_at_s: float | None = None
    updates_s: list[float] = field(default_factory=list)
    readings: list = field(default_factory=list)  # the latest reading's [(t_sample_s, h_mm, v_mm)]
    soft_foot_mm: float | None = None
    reason: str = ""  # why lost

    def update(self, height_mm: float, spread_mm: float, t_s: float, readings: list, residual_mm: float) -> None:
        self.state, self.height_mm, self.spread_mm, self.updated_at_s = "live", height_mm, spread_mm, t_s
        self.centring_residual_mm = residual_mm
        self.readings = list(readings)
        self.n_readings += len(readings)
        self.updates_s = (self.updates_s + [t_s])[-(INTERVALS_KEPT + 1):]
        self.reason = ""

    def lose(self, reason: str) -> None:
        self.state, self.reason = "lost", reason


def cycle_s(feet: list[FootTrack]) -> float | None:
    """Median refresh interval of the same foot over the recent refreshes of every foot."""
    intervals = [b - a for f in feet for a, b in zip(f.updates_s[:-1], f.updates_s[1:], strict=True)]
    return float(np.median(intervals)) if intervals else None


def live_state(job_id: int, state: str, feet: list[FootTrack], reference: str, tolerance_mm: float | None,
               shim_set_mm: list[float] | None, t_s: float, cycles: int = 0,
               soft_foot: dict | None = None) -> LiveState:
    """The LiveState document at job time ``t_s`` (module docstring)."""
    tol = tolerance_mm if tolerance_mm is not None else DEFAULT_TOLERANCE_MM
    use = [i for i, f in enumerate(feet) if f.height_mm is not None and f.state == "live"]
    plan, plane = None, None
    if len(use) >= 3:
        x = [feet[i].x_mm for i in use]
        y = [feet[i].y_mm for i in use]
        h = [feet[i].height_mm for i in use]
        refs = (0, 1, 2) if reference == "three-point" else None
        try:
            plan = compute_shims(x, y, h, reference, ref_points=refs, shim_set_mm=shim_set_mm)
        except ValueError:  # three live feet on one line: no plane
            plan = None
    if plan is not None:
        p = plan.plane
        plane = {"a": p.a, "b": p.b, "c_mm": p.c_mm, "slope_x_mm_per_m": 1000.0 * p.a,
                 "slope_y_mm_per_m": 1000.0 * p.b}
    out = []
    for i, f in enumerate(feet):
        row = LiveFootState(label=f.label, x_mm=f.x_mm, y_mm=f.y_mm, detector=f.detector, height_mm=f.height_mm,
                            updated_at_s=f.updated_at_s, spread_mm=f.spread_mm, n_readings=f.n_readings,
                            soft_foot_mm=f.soft_foot_mm, state=f.state,
                            age_s=None if f.updated_at_s is None else max(0.0, t_s - f.updated_at_s))
        if plan is not None and i in use:
            k = use.index(i)
            row.deviation_mm = -float(plan.ideal_shims_mm[k])
            row.shim_mm = float(plan.shims_mm[k])
            row.in_tolerance = bool(abs(row.shim_mm) <= tol)
        out.append(row)
    in_tol = [r.in_tolerance for r in out]
    return LiveState(job_id=job_id, state=state, reference=reference, tolerance_mm=tol, cycle_s=cycle_s(feet),
                     cycles=cycles, t_s=t_s, plane=plane,
                     total_shim_mm=None if plan is None else plan.total_mm,
                     all_in_tolerance=bool(in_tol) and all(v is True for v in in_tol),
                     feet=out, soft_foot=soft_foot)


def with_ages(doc: dict, t_s: float, state: str | None = None) -> dict:
    """A stored LiveState document with its ages recomputed at job time ``t_s`` (the route)."""
    out = dict(doc)
    if state is not None:
        out["state"] = state
    if t_s is not None and math.isfinite(t_s):
        out["t_s"] = max(float(doc.get("t_s", t_s)), t_s)
        out["feet"] = [{**f, "age_s": None if f.get("updated_at_s") is None
                        else max(0.0, out["t_s"] - f["updated_at_s"])} for f in doc.get("feet", [])]
    return out
