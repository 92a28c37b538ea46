"""Flatness results of a job's measured points, for every reference method."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from api_schema.jobs import Instrument, JobCreate, PointPublic
from backend.analysis.flatness import correct_drift, estimate_drift, evaluate_flatness
from backend.analysis.flatness_result import result_document
from backend.analysis.uncertainty import InstrumentSpec, drift_terms_mm, point_budget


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


def point_inputs(measured: list[PointPublic], point_stats: dict | None, wander_evidence: dict | None = None) -> dict:
    """Per-point measuring statistics (time, u of the mean from n_eff, mean v) recorded by the plan
    in the job result under ``point_stats``; without them (older jobs): s / sqrt(n) and the
    measuring sequence as the time axis.

    With the job's wander evidence at its end (``wander_evidence``: C = sigma_c^2 / L^3 pooled over
    every long window of the job, also those after the point, backend/analysis/wander.py) each
    window's u is redone as u^2 = sigma_w^2 / n + E[C] L^3 f (its ``white_var_mm2``, ``ou_factor``),
    unless its spread exceeded the white noise (``white_only`` false) by more than that: then the
    window's own figure stays (a floor that changed there). ``wander`` = (g = L^3 f per point, 0
    where the own figure stays; C's confidence values) lets the Monte Carlo draw the job's C
    (backend/analysis/uncertainty.py ``PointBudget.wander_mix``)."""
    stats = point_stats or {}
    rows = [stats.get(str(p.index)) or stats.get(p.index) for p in measured]
    have = all(r is not None for r in rows)
    t = [float(r["t_s"]) if have else float(p.sequence or i) for i, (p, r) in enumerate(zip(measured, rows,
                                                                                             strict=True))]
    u = [float(r["u_repeat_mm"]) if have else (p.spread_mm or 0.0) / np.sqrt(max(p.n_readings, 1))
         for p, r in zip(measured, rows, strict=True)]
    n_eff = [float(r.get("n_eff", max(p.n_readings, 1))) if have else float(max(p.n_readings, 1))
             for p, r in zip(measured, rows, strict=True)]
    wander = None
    levels = np.asarray((wander_evidence or {}).get("c_levels_mm2_per_m3") or [], float)
    if have and levels.size:
        g = np.array([float(r["distance_m"]) ** 3 * float(r["ou_factor"]) if r.get("white_var_mm2") is not None
                      else 0.0 for r in rows])
        pooled2 = np.array([float(r.get("white_var_mm2") or 0.0) for r in rows]) + float(levels.mean()) * g
        own = np.array([r.get("white_only") is False for r in rows]) & (np.square(u) > pooled2)
        g = np.where(own, 0.0, g)
        if np.any(g > 0):
            u = np.where(g > 0, np.sqrt(pooled2), u)
            wander = (g, levels)
    return {"t_s": np.array(t), "u_repeat_mm": np.array(u), "n_eff": np.array(n_eff), "timed": have,
            "wander": wander}


def _drift_inputs(points: list[PointPublic], revisits: list, point_stats: dict | None, timed: bool):
    """(times, heights, u) of the first point's reading and its revisits, on the time axis in use."""
    first = points[0] if points else None
    if not revisits or first is None or first.state != "measured":
        return None
    st = (point_stats or {}).get(str(first.index)) if timed else None
    if timed and (st is None or any(len(r) < 4 for r in revisits)):
        return None
    if timed:
        return ([float(st["t_s"])] + [float(r[2]) for r in revisits],
                [first.height_mm] + [float(r[1]) for r in revisits],
                [float(st["u_repeat_mm"])] + [float(r[3]) for r in revisits])
    u0 = (first.spread_mm or 0.0) / np.sqrt(max(first.n_readings, 1))
    return ([float(first.sequence or 0)] + [float(r[0]) for r in revisits],
            [first.height_mm] + [float(r[1]) for r in revisits], [u0] * (len(revisits) + 1))


def instrument_spec(instrument: Instrument | None) -> InstrumentSpec:
    """The budget's assumptions from a job's ``instrument`` block: each field given replaces the
    service's default (``InstrumentSpec``)."""
    spec = InstrumentSpec()
    if instrument is None:
        return spec
    given = {k: v for k, v in instrument.model_dump().items() if v is not None}
    if "subgrid_slope_rms_mm_per_m" in given:
        given["local_slope_rms_mm_per_m"] = given.pop("subgrid_slope_rms_mm_per_m")
    if "subgrid_slope_factors" in given:
        given["local_slope_factors"] = tuple(given.pop("subgrid_slope_factors"))
    return replace(spec, **given)


def job_inputs(job) -> dict:
    """What a stored job gives ``job_results`` beside its points: the drift revisits, drift
    correction, the points' averaging statistics, the placement radius and the instrument block.
    Every route that shows a job's result (results, export, report.pdf, evaluate, asset history)
    passes these, so they all show the same uncertainty."""
    return run_inputs(job.spec, job.result)


def run_inputs(spec: JobCreate, result: dict | None) -> dict:
    """``job_inputs`` from a job's spec and its plan's result document (the benches, which run
    plans without storing a job, use it to compute results as the service does)."""
    result = result or {}
    return {"revisits": result.get("drift_revisits"), "correct": spec.drift_correct,
            "point_stats": result.get("point_stats"), "placement_radius_mm": spec.operator.placement_error_mm,
            "instrument": instrument_spec(spec.instrument), "wander_evidence": result.get("wander_evidence")}


def job_results(points: list[PointPublic], tolerance_mm: float | None,
                ref_points: tuple[int, int, int] | None = None, revisits: list | None = None,
                correct: bool = False, point_stats: dict | None = None, placement_radius_mm: float | None = None,
                n_samples: int = 1000, seed: int = 0, instrument: InstrumentSpec | None = None,
                wander_evidence: dict | None = None) -> dict:
    """Flatness by every reference with its Monte Carlo uncertainty and budget
    (backend/analysis/uncertainty.py), the per-point budget and the drift."""
    measured = [p for p in points if p.state == "measured" and p.height_mm is not None]
    drift = drift_report(points, revisits or [])
    if len(measured) < 3:
        return {"n_measured": len(measured), "references": {}, "note": "fewer than 3 measured points"}
    x = np.array([p.x_mm for p in measured])
    y = np.array([p.y_mm for p in measured])
    h = np.array([p.height_mm for p in measured])
    inputs = point_inputs(measured, point_stats, wander_evidence)
    d_in = _drift_inputs(points, revisits or [], point_stats, inputs["timed"])
    u_drift = u_rate = None
    h_measured = h.copy()
    if d_in is not None:
        d_at, u_drift, u_rate = drift_terms_mm(inputs["t_s"], *d_in, corrected=correct)
        if correct:
            h = h - d_at
    elif drift is not None and correct:
        h = correct_drift(h, drift["estimate"], np.array([float(p.sequence) for p in measured]))
    spec = instrument or InstrumentSpec()
    if placement_radius_mm is not None:
        spec = replace(spec, placement_radius_mm=placement_radius_mm)
    budget = point_budget(x, y, h, inputs["u_repeat_mm"], u_drift_mm=u_drift, spec=spec, n_eff=inputs["n_eff"],
                          u_drift_rate_mm=u_rate, wander=inputs["wander"])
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
                                budget=budget, n_samples=n_samples, seed=seed)
        out[reference] = result_document(rep, rows).model_dump()
    drift_out = None if drift is None else {k: v for k, v in drift.items() if k != "estimate"} | {
        "corrected": bool(correct), "by": "time" if d_in is not None and inputs["timed"] else "sequence"}
    per_point = [{"index": i, "u_mm": float(u), "budget": b, "drift_correction_mm": float(dc)} for i, u, b, dc in
                 zip(rows, np.sqrt(budget.u_mm**2 + sum(c**2 for c in budget.correlated.values())
                                   + (np.abs(h - h.mean()) * budget.psd_scale_u) ** 2),
                     budget.rows(h), h_measured - h, strict=True)]
    return {"n_measured": len(measured), "references": out, "drift": drift_out, "point_uncertainty": per_point}
