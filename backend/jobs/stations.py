"""Several transmitter stations merged into one height map (issue 14, item 1), for floors beyond one
station's reach. Each station (a job) measures heights relative to its own laser plane; the points
are in one floor frame (the operator lays out the points, the transmitter's pose is registered per
job). Station s's heights are brought into the first station's frame by a plane
p_s(x, y) = a_s x + b_s y + c_s, found by least squares over all stations at once from the points they
share (by label): for every shared point and pair of stations (s, t)

    (h_s + p_s(x, y)) - (h_t + p_t(x, y)) = 0,   p_0 = 0,

a linear least-squares problem in 3 (S - 1) unknowns. Each station needs at least three shared points
not on a line, reaching the others (the design matrix has full rank). A merged point's height is the
mean of its corrected heights; the merge residuals are the corrected heights minus that mean."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from api_schema.jobs import PointPublic
from backend.analysis.flatness import evaluate_flatness


class MergeError(ValueError):
    """The stations cannot be merged (names what is wrong)."""


def merge_stations(stations: list[tuple[int, list[PointPublic]]]) -> dict:
    """``stations``: (job id, points) in order, the first is the reference frame."""
    if len(stations) < 2:
        raise MergeError("merging needs at least two stations (jobs)")
    obs: dict[str, list[tuple[int, float, float, float]]] = defaultdict(list)  # label -> (station, x, y, h)
    for s, (job_id, pts) in enumerate(stations):
        labels = [p.label for p in pts if p.label]
        dup = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dup:
            raise MergeError(f"job {job_id} has repeated labels {dup}: points are matched by label")
        for p in pts:
            if p.state == "measured" and p.height_mm is not None and p.label:
                obs[p.label].append((s, p.x_mm, p.y_mm, p.height_mm))
    shared = {lab: o for lab, o in obs.items() if len(o) >= 2}
    n_unknown = 3 * (len(stations) - 1)
    rows, rhs = [], []
    for o in shared.values():
        for i in range(len(o)):
            for j in range(i + 1, len(o)):
                (s, x, y, hs), (t, _, _, ht) = o[i], o[j]
                row = np.zeros(n_unknown)
                if s > 0:
                    row[3 * (s - 1):3 * s] += (x, y, 1.0)
                if t > 0:
                    row[3 * (t - 1):3 * t] -= (x, y, 1.0)
                rows.append(row)
                rhs.append(ht - hs)
    for s, (job_id, _) in enumerate(stations):
        n = sum(1 for o in shared.values() if any(st == s for st, *_ in o))
        if n < 3:
            raise MergeError(f"job {job_id} shares {n} measured point(s) with the other stations: at least 3 "
                             "(not on a line) are needed")
    A = np.array(rows)
    # scale x, y to metres for conditioning; the plane coefficients are scaled back
    scale = np.tile([1e-3, 1e-3, 1.0], len(stations) - 1)
    if np.linalg.matrix_rank(A * scale, tol=1e-9) < n_unknown:
        raise MergeError("the shared points do not fix every station's tilt and offset (too few, or on a line)")
    sol = np.linalg.lstsq(A * scale, np.array(rhs), rcond=None)[0] * scale
    planes = [(0.0, 0.0, 0.0)] + [tuple(sol[3 * k:3 * k + 3]) for k in range(len(stations) - 1)]
    merged, residuals = [], []
    for lab, o in obs.items():
        corr = [(s, h + planes[s][0] * x + planes[s][1] * y + planes[s][2]) for s, x, y, h in o]
        mean = float(np.mean([c for _, c in corr]))
        merged.append({"label": lab, "x_mm": o[0][1], "y_mm": o[0][2], "height_mm": mean,
                       "jobs": [stations[s][0] for s, _ in corr]})
        if len(corr) > 1:
            residuals += [{"label": lab, "job_id": stations[s][0], "residual_mm": c - mean} for s, c in corr]
    res = np.array([r["residual_mm"] for r in residuals])
    x = np.array([m["x_mm"] for m in merged])
    y = np.array([m["y_mm"] for m in merged])
    h = np.array([m["height_mm"] for m in merged])
    flat = evaluate_flatness(x, y, h, reference="minimum-zone").flatness_mm if len(merged) >= 3 else None
    return {
        "stations": [{"job_id": job_id, "n_shared": sum(1 for o in shared.values() if any(st == s for st, *_ in o)),
                      "plane": {"slope_x_mm_per_m": 1000 * planes[s][0], "slope_y_mm_per_m": 1000 * planes[s][1],
                                "offset_mm": planes[s][2]}} for s, (job_id, _) in enumerate(stations)],
        "points": merged, "residuals": residuals,
        "residual_rms_mm": float(np.sqrt(np.mean(res**2))), "residual_max_mm": float(np.max(np.abs(res))),
        "flatness_mm": flat,
    }
