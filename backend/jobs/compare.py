"""Two measurements of one asset compared point by point (issue 14, item 3): this year's bed with
last year's, before shimming with after. Pure: points in, a comparison document out.

Matching: by label when at least three labels are common to both jobs (and unique in each), else by
position (one to one, nearest first, within ``match_mm``). Alignment of the differences
d_i = h_to,i - h_from,i:

- ``none``: both measurements in their own laser frames (the same setup: the laser plane is common);
- ``least-squares``: the least-squares plane of the differences is removed (tilt and offset of a new
  setup), thesis eq. for the least-squares reference plane applied to d;
- ``ref-points``: the plane through the differences at three reference points is removed (those
  three differ by zero afterwards; default the three common points spanning the largest triangle).

Flatness (minimum zone) of the common points of each job is invariant to tilt and offset, so the
change in flatness does not depend on the alignment."""

from __future__ import annotations

import numpy as np

from api_schema.jobs import PointPublic
from api_schema.workbench import CompareAlign
from backend.analysis.flatness import evaluate_flatness, fit_least_squares_plane, fit_three_point_plane
from backend.jobs.results import default_ref_points


class CompareError(ValueError):
    """The two jobs cannot be compared (names what is wrong)."""


def _measured(points: list[PointPublic]) -> list[PointPublic]:
    return [p for p in points if p.state == "measured" and p.height_mm is not None]


def match_points(a: list[PointPublic], b: list[PointPublic], match_mm: float) -> tuple[list, str]:
    """Pairs (point of a, point of b) and how they were matched ("label" or "position")."""
    def unique_labels(pts):
        seen: dict[str, list[PointPublic]] = {}
        for p in pts:
            if p.label:
                seen.setdefault(p.label, []).append(p)
        return {k: v[0] for k, v in seen.items() if len(v) == 1}

    la, lb = unique_labels(a), unique_labels(b)
    common = [k for k in la if k in lb]
    if len(common) >= 3:
        return [(la[k], lb[k]) for k in common], "label"
    cand = sorted(((float(np.hypot(p.x_mm - q.x_mm, p.y_mm - q.y_mm)), i, j) for i, p in enumerate(a)
                   for j, q in enumerate(b)), key=lambda t: t[0])
    used_a, used_b, pairs = set(), set(), []
    for dist, i, j in cand:
        if dist > match_mm:
            break
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((a[i], b[j]))
    pairs.sort(key=lambda t: t[0].index)
    return pairs, "position"


def compare_points(from_points: list[PointPublic], to_points: list[PointPublic], align: CompareAlign = "none",
                   ref_points: list[int] | None = None, match_mm: float = 50.0) -> dict:
    """The comparison document (api_schema.workbench.CompareResult without the ids)."""
    a, b = _measured(from_points), _measured(to_points)
    pairs, how = match_points(a, b, match_mm)
    if not pairs:
        raise CompareError(f"the two jobs have no common measured points (by label, or by position within "
                           f"{match_mm} mm)")
    x = np.array([p.x_mm for p, _ in pairs])
    y = np.array([p.y_mm for p, _ in pairs])
    ha = np.array([p.height_mm for p, _ in pairs])
    hb = np.array([q.height_mm for _, q in pairs])
    d = hb - ha
    spread = len(pairs) >= 3 and np.linalg.matrix_rank(np.column_stack([x - x.mean(), y - y.mean()])) == 2
    if align != "none" and not spread:
        raise CompareError(f"align={align} needs at least 3 common points spread in x and y; "
                           f"there are {len(pairs)}")
    refs_used = None
    if align == "least-squares":
        pl = fit_least_squares_plane(x, y, d)
        d = d - (pl.a * x + pl.b * y + pl.c_mm)
    elif align == "ref-points":
        if ref_points is not None:
            rows = [p.index for p, _ in pairs]
            missing = [i for i in ref_points if i not in rows]
            if missing:
                raise CompareError(f"ref_points {missing} are not common points of the two jobs")
            refs = tuple(rows.index(i) for i in ref_points)
        else:
            refs = default_ref_points(x, y)
        pl = fit_three_point_plane(x, y, d, refs)
        d = d - (pl.a * x + pl.b * y + pl.c_mm)
        refs_used = [pairs[i][0].index for i in refs]
    if spread:
        fa = evaluate_flatness(x, y, ha, reference="minimum-zone").flatness_mm
        fb = evaluate_flatness(x, y, hb, reference="minimum-zone").flatness_mm
    else:
        fa, fb = float(np.ptp(ha)), float(np.ptp(hb))
    matched_a = {p.index for p, _ in pairs}
    matched_b = {q.index for _, q in pairs}
    return {
        "align": align, "matched_by": how, "ref_points": refs_used,
        "points": [{"label": p.label or q.label, "x_mm": p.x_mm, "y_mm": p.y_mm, "from_index": p.index,
                    "to_index": q.index, "from_height_mm": p.height_mm, "to_height_mm": q.height_mm,
                    "difference_mm": float(di)} for (p, q), di in zip(pairs, d, strict=True)],
        "flatness_from_mm": float(fa), "flatness_to_mm": float(fb), "flatness_change_mm": float(fb - fa),
        "difference_pv_mm": float(np.ptp(d)), "difference_rms_mm": float(np.sqrt(np.mean(d**2))),
        "unmatched_from": [p.index for p in a if p.index not in matched_a],
        "unmatched_to": [q.index for q in b if q.index not in matched_b],
    }
