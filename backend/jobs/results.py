"""Flatness results of a job's measured points, for every reference method."""

from __future__ import annotations

import numpy as np

from api_schema.jobs import PointPublic
from backend.analysis.flatness import correct_drift, estimate_drift, evaluate_flatness, point_standard_uncertainty_mm
from backend.analysis.flatness_result import result_document


def default_ref_points(x: np.ndarray, y: np.ndarray) -> tuple[int, int, int] | None:
    """The three measured points spanning the largest triangle (a well-conditioned reference)."""
    n = len(x)
    if n < 3:
        return None
    best, best_area = None, 0.0
    idx = range(n) if n <= 40 else np.linspace(0, n - 1, 40).astype(int)
    for i in idx:
        for j in idx:
            for k in idx:
                if i < j < k:
                    area = abs((x[j] - x[i]) * (y[k] - y[i]) - (x[k] - x[i]) * (y[j] - y[i]))
                    if area > best_area:
                        best, best_area = (int(i), int(j), int(k)), area
    return best


def drift_report(points: list[PointPublic], revisits: list) -> dict | None:
    """Laser drift from the revisits of the first point, linear in the measuring sequence."""
    first = points[0] if points else None
    if not revisits or first is None or first.state != "measured" or first.sequence is None:
        return None
    d = estimate_drift(first.height_mm, [tuple(r) for r in revisits], first_index=float(first.sequence))
    return {"drift_mm": d.drift_mm, "rate_mm_per_point": d.rate_mm_per_index, "revisits": revisits,
            "estimate": d}


def job_results(points: list[PointPublic], tolerance_mm: float | None,
                ref_points: tuple[int, int, int] | None = None, revisits: list | None = None,
                correct: bool = False) -> dict:
    measured = [p for p in points if p.state == "measured" and p.height_mm is not None]
    drift = drift_report(points, revisits or [])
    if len(measured) < 3:
        return {"n_measured": len(measured), "references": {}, "note": "fewer than 3 measured points"}
    x = np.array([p.x_mm for p in measured])
    y = np.array([p.y_mm for p in measured])
    h = np.array([p.height_mm for p in measured])
    if drift is not None and correct:
        h = correct_drift(h, drift["estimate"], np.array([float(p.sequence) for p in measured]))
    u = np.array([point_standard_uncertainty_mm(p.spread_mm or 0.0, p.centring_residual_mm or 0.0,
                                                max(p.n_readings, 1)) for p in measured])
    rows = [p.index for p in measured]
    if np.linalg.matrix_rank(np.column_stack([x - x.mean(), y - y.mean()])) < 2:
        return {"n_measured": len(measured), "references": {},
                "note": "the measured points lie on a line: flatness needs points spread in x and y"}
    out = {}
    refs = ref_points if ref_points is not None else default_ref_points(x, y)
    for reference in ("least-squares", "minimum-zone", "three-point"):
        rp = None
        if reference == "three-point":
            if refs is None:
                continue
            rp = refs
        rep = evaluate_flatness(x, y, h, reference=reference, ref_points=rp, tolerance_mm=tolerance_mm,
                                u_mm=u, uncertainty_method="linear")
        out[reference] = result_document(rep, rows).model_dump()
    drift_out = None if drift is None else {k: v for k, v in drift.items() if k != "estimate"} | {
        "corrected": bool(correct)}
    return {"n_measured": len(measured), "references": out, "drift": drift_out}
