"""What each budget term should have been: the simulated truth of one accuracy-bench job, split
by the budget's terms (``laseralign bench accuracy --breakdown``).

The world knows what the job cannot: where the operator really put the detector, the laser
plane's drift at every moment, the PSD's drawn scale error and each placement's mast tilt. Per
measured point i the reported (drift-corrected) height minus the surface at the planned point is

    e_i = placement_i + drift_i + detector_tilt_i + psd_scale_i + psd_linearity_i + repeatability_i + c

with placement_i = S(placed_i) - S(planned_i) (S the simulated surface), drift_i the true laser
drift since the first point's reading left after the job's own correction, detector_tilt_i the
mast's drop M (1 - cos beta) (and its cosine error) of that placement, psd_scale_i = s S(placed_i)
and psd_linearity_i = k S(placed_i)^3 (the floor's drawn s and cubic coefficient), c the common
offset (the laser's height at the first reading, no effect on flatness), and repeatability_i the
rest (wander, vibration and PSD noise averaged over the window).

For each term the bench compares (a) the per-point z = real / budget u (an honest term has
rms z about 1; terms with a common part, tilt and PSD scale, are compared after removing the
job's mean, and the scale error, one draw per job, by rms real / rms u over the job's points) and
(b) the term's effect on the minimum zone, MZ(S_planned + e_term) - MZ(S_planned), against the
budget's contribution of that term to u(flatness). This module reads the world; the uncertainty
code never does (the budget only sees the job's data and the data sheet, ``instrument_for``).
"""

from __future__ import annotations

import math

import numpy as np

TRUTH_TERMS = ("repeatability", "drift", "placement", "psd_linearity", "detector_tilt", "psd_scale")


def point_truth(world, ok: list, placed: dict, point_stats: dict, t0_s: float, drift_at_mm: np.ndarray,
                h_corrected_mm: np.ndarray) -> dict[str, np.ndarray]:
    """Per-point real error of each term (mm, height axis) for the measured points ``ok``."""
    x = np.array([p.x_mm for p in ok])
    y = np.array([p.y_mm for p in ok])
    px = np.array([placed[p.index][0].x_mm for p in ok])
    py = np.array([placed[p.index][0].y_mm for p in ok])
    s_plan, s_put = world.surface.height_mm(x, y), world.surface.height_mm(px, py)
    fs = world.floor_sim
    zeros = np.zeros(len(ok))
    out = {"placement": s_put - s_plan, "drift": zeros.copy(), "detector_tilt": zeros.copy(),
           "psd_scale": zeros.copy(), "psd_linearity": zeros.copy()}
    common = 0.0
    # the spot rises by D: h = -v falls by D; the job subtracted its estimate drift_at (h axis)
    out["drift"] = -np.asarray(drift_at_mm, float)
    if fs is not None:
        if fs.drift is not None:
            t = np.array([float(point_stats[str(p.index)]["t_s"]) for p in ok])
            d0 = float(fs.drift.height_mm(np.array([t0_s]))[0])
            out["drift"] = out["drift"] - (fs.drift.height_mm(t) - d0)
            common -= d0
        if fs.floor.tilt is not None:
            m_mm = fs.floor.tilt.mast_mm
            tilt = np.array([placed[p.index][1].tilt_rad if placed[p.index][1] is not None else np.zeros(2)
                             for p in ok])
            beta = np.hypot(tilt[:, 0], tilt[:, 1])
            out["detector_tilt"] = -m_mm * (1.0 - np.cos(beta)) + s_put * (1.0 / np.cos(tilt[:, 1]) - 1.0)
        if fs.floor.psd is not None:
            psd = fs.floor.psd
            out["psd_scale"] = fs.scale_error * s_put
            out["psd_linearity"] = psd.nonlinearity_at_edge_mm / psd.half_height_mm**3 * s_put**3
    known = sum(out.values())
    out["repeatability"] = (h_corrected_mm - s_plan) - known - common
    return out


def job_breakdown(world, ok: list, placed: dict, point_stats: dict, t0_s: float, drift_at_mm: np.ndarray,
                  h_corrected_mm: np.ndarray, point_budget_rows: list[dict], mz, truth_mz_mm: float) -> dict:
    """Per-term z-scores (real / budget u per point) and each term's effect on the minimum zone."""
    real = point_truth(world, ok, placed, point_stats, t0_s, drift_at_mm, h_corrected_mm)
    x = np.array([p.x_mm for p in ok])
    y = np.array([p.y_mm for p in ok])
    s_plan = world.surface.height_mm(x, y)
    out: dict[str, dict] = {}
    for term in TRUTH_TERMS:
        e = real[term]
        u = np.array([float(r.get(term, 0.0)) for r in point_budget_rows])
        common_part = term in ("detector_tilt", "psd_scale")  # their job-wide mean does not touch flatness
        e_c = e - e.mean() if common_part else e
        if term in ("psd_scale", "psd_linearity"):  # one error for the job / a smooth function: sizes
            z2, zn = (float(np.sum(e_c**2) / np.sum(u**2)), 1) if np.sum(u**2) > 0 else (0.0, 0)
        else:
            z = [float(ei / ui) for ei, ui in zip(e_c, u, strict=True) if ui > 0]
            z2, zn = float(np.sum(np.square(z))), len(z)
        out[term] = {"real_rms_mm": float(np.sqrt(np.mean(e_c**2))), "budget_rms_mm": float(np.sqrt(np.mean(u**2))),
                     "z2_sum": z2, "z_n": zn, "mz_effect_mm": float(mz(x, y, s_plan + e) - truth_mz_mm)}
    u_rep = np.array([float(r.get("repeatability", 0.0)) for r in point_budget_rows])
    windows = [float(point_stats.get(str(p.index), {}).get("window_s", math.nan)) for p in ok]
    out["repeatability"]["by_window"] = [[w, float(ei / ui)] for w, ei, ui in
                                         zip(windows, real["repeatability"], u_rep, strict=True) if ui > 0]
    return out


def summarize_breakdown(rows: list[dict]) -> dict:
    """Across jobs: per term rms z, the rms real and budget per-point sizes, the rms of the term's
    minimum-zone effect and the median budget contribution to u(flatness)."""
    done = [r for r in rows if not r.get("failed") and r.get("breakdown")]
    out = {}
    for term in TRUTH_TERMS:
        b = [r["breakdown"][term] for r in done]
        n = sum(v["z_n"] for v in b)
        out[term] = {
            "rms_z": math.sqrt(sum(v["z2_sum"] for v in b) / n) if n else None,
            "real_point_rms_mm": float(np.sqrt(np.mean([v["real_rms_mm"] ** 2 for v in b]))) if b else None,
            "budget_point_rms_mm": float(np.sqrt(np.mean([v["budget_rms_mm"] ** 2 for v in b]))) if b else None,
            "real_mz_effect_rms_mm": float(np.sqrt(np.mean([v["mz_effect_mm"] ** 2 for v in b]))) if b else None,
            "median_budget_u_flatness_mm": float(np.median([r["budget"].get(term, 0.0) for r in done])) if b else None,
        }
    by: dict[float, list[float]] = {}
    for r in done:
        for w, z in r["breakdown"]["repeatability"].get("by_window", []):
            by.setdefault(w, []).append(z)
    # the repeatability's per-point z by the window's shortest length (s): which windows are honest
    out["repeatability"]["by_window_s"] = {f"{w:g}": {"points": len(z), "rms_z": float(np.sqrt(np.mean(np.square(z))))}
                                           for w, z in sorted(by.items()) if math.isfinite(w)}
    return out
