"""Re-evaluation of a stored job (issue 14, item 2): the flatness of the job's points again, from the
readings kept in storage, with points excluded, an outlier rule, another reference or tolerance.
Nothing is measured and nothing stored is changed: the caller keeps the document as an evaluation.

Heights come from the stored PSD readings exactly as the plan made them (backend/plans/jobs.py:
height = height_from_v_mm(mean v), spread = std v with ddof 1, over the point's kept readings), so an
evaluation reproduces the job's own result when nothing is excluded. The flatness itself is
backend/jobs/results.job_results (every reference, uncertainty, drift), called on the points left."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from api_schema.jobs import PointPublic
from api_schema.workbench import EvaluateRequest, Outlier
from backend.analysis.flatness import fit_least_squares_plane
from backend.analysis.uncertainty import InstrumentSpec
from backend.jobs.results import job_results
from backend.plans.jobs import height_from_v_mm


class EvaluationError(ValueError):
    """The request cannot be evaluated on this job (names what is wrong)."""


def points_from_readings(points: list[PointPublic], readings: list[dict]) -> list[PointPublic]:
    """The points with height and spread recomputed from their stored readings (measured points only)."""
    by_point: dict[int, list[float]] = defaultdict(list)
    for r in readings:
        by_point[r["point_index"]].append(r["v_mm"])
    out = []
    for p in points:
        v = by_point.get(p.index)
        if p.state == "measured" and v:
            spread = float(np.std(v, ddof=1)) if len(v) > 1 else p.spread_mm
            p = p.model_copy(update={"height_mm": height_from_v_mm(float(np.mean(v))), "spread_mm": spread,
                                     "n_readings": len(v)})
        out.append(p)
    return out


def sigma_outliers(points: list[PointPublic], sigma: float) -> list[Outlier]:
    """Points whose deviation from the least-squares plane exceeds ``sigma`` standard deviations of
    the residuals (one pass; the residual standard deviation with n - 3 degrees of freedom, the plane
    having three parameters). Needs at least 5 points to say anything."""
    if len(points) < 5:
        return []
    x = np.array([p.x_mm for p in points])
    y = np.array([p.y_mm for p in points])
    h = np.array([p.height_mm for p in points])
    plane = fit_least_squares_plane(x, y, h)
    d = h - (plane.a * x + plane.b * y + plane.c_mm)
    s = float(np.sqrt(np.sum(d**2) / (len(d) - 3)))
    if s <= 0:
        return []
    return [Outlier(index=p.index, label=p.label, deviation_mm=float(di), z=float(di / s))
            for p, di in zip(points, d, strict=True) if abs(di) > sigma * s]


def evaluate_job(points: list[PointPublic], readings: list[dict], req: EvaluateRequest,
                 tolerance_mm: float | None, revisits: list | None, correct: bool, point_stats: dict | None = None,
                 placement_radius_mm: float | None = None, instrument: InstrumentSpec | None = None,
                 wander_evidence: dict | None = None) -> dict:
    """The result document (as GET /jobs/{id}/results) of the request, with ``flatness_mm`` of the
    chosen reference at the top level, the exclusions and the outliers found."""
    known = {p.index for p in points}
    unknown = sorted(set(req.exclude) - known)
    if unknown:
        raise EvaluationError(f"exclude names points the job does not have: {unknown}")
    pts = points_from_readings(points, readings)
    measured = [p for p in pts if p.state == "measured" and p.height_mm is not None]
    excluded = set(req.exclude)
    kept = [p for p in measured if p.index not in excluded]
    if not kept:
        raise EvaluationError("exclude leaves no measured point to evaluate")
    outliers = sigma_outliers(kept, req.outlier_sigma) if req.outlier_sigma is not None else []
    dropped = excluded | {o.index for o in outliers}
    kept = [p for p in kept if p.index not in dropped]
    if len(kept) < 3:
        raise EvaluationError(f"only {len(kept)} measured point(s) left after the exclusions and outliers: "
                              "flatness needs at least 3")
    rows = [p.index for p in kept]
    ref_rows = None
    if req.ref_points is not None:
        bad = [i for i in req.ref_points if i not in rows]
        if bad:
            raise EvaluationError(f"ref_points {bad} are not among the evaluated points")
        if len(set(req.ref_points)) != 3:
            raise EvaluationError("ref_points must be three different points")
        ref_rows = tuple(rows.index(i) for i in req.ref_points)
    # excluded and outlying points take no part: shown to job_results as skipped
    view = [p.model_copy(update={"state": "skipped"}) if p.index in dropped else p for p in pts]
    res = job_results(view, tolerance_mm, ref_points=ref_rows, revisits=revisits, correct=correct,
                      point_stats=point_stats, placement_radius_mm=placement_radius_mm, instrument=instrument,
                      wander_evidence=wander_evidence)
    refs = res.get("references", {})
    if req.reference not in refs:
        raise EvaluationError(res.get("note") or f"the {req.reference} reference cannot be evaluated on these points")
    chosen = refs[req.reference]
    return {"tolerance_mm": tolerance_mm, **res, "reference": req.reference, "flatness_mm": chosen["flatness_mm"],
            "expanded_uncertainty_mm": chosen.get("expanded_uncertainty_mm"), "passed": chosen.get("passed"),
            "exclude": sorted(excluded), "outlier_sigma": req.outlier_sigma,
            "outliers": [o.model_dump() for o in outliers], "ref_points": req.ref_points,
            "points_used": rows, "source": "stored readings"}
