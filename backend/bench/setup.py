"""``laseralign bench setup``: grid jobs from a rough transmitter setup (issue 10 item 1).

Each case (one seed) is a floor of ``floor_mm`` x ``floor_mm`` with a mild random surface and a
rectangular grid of ``rows x columns`` points at the cell centres (40 = 8 x 5 by default), the
transmitter standing in the central 4 m x 4 m of the floor (not within 1 m of a grid point: the
operator does not set it down on a mark), heading uniform over the full turn. The operator's
entry is that truth plus an error: heading uniform in +-``heading_error_rad`` (15 deg), position
uniform in a disc of ``position_error_mm`` (300 mm). The job uses the defaults of JobCreate:
no tolerance field is given. The truth and the errors are drawn here with numpy from the seed,
not by the code judged (backend/localization/setup.py, backend/plans/*); the world is sim/.

Every case runs twice on the same world (same surface, same detector placements, simulated
operator seeded by the case): the rough job, and the baseline with the pose known (entered =
truth, tolerances 0). The figures:

* ``all_measured_rate``: share of rough jobs with every point measured (Clopper-Pearson 95 %);
* ``extra_time_ratio``: (machine time of the rough job - the baseline's) / the dwell-limited time
  of the first wide search, i.e. the full tolerance window of the first point,
  2 (psi_tol + asin(p_tol / d) + atan(placement / d)), at the dwell-limited speed at d + p_tol
  (eq 5.1, safety 1): the least a search as wide as the tolerance can take.

Machine time is the simulated clock (laser, motor and waiting), not the host's.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.stats import beta

from api_schema.jobs import JobCreate, RectangularGrid, SimOperator
from backend.bench.jobsim import run_job
from backend.bench.localize import detector_template
from backend.bench.parallel import map_cases
from backend.jobs.grids import grid_points
from backend.localization.geometry import dwell_limited_speed_rad_s
from backend.localization.steps import THESIS_DETECTOR
from sim.optics import LaserParams
from sim.surfaces import random_surface
from sim.world import make_world

TUNING_SEEDS = tuple(range(0, 42))  # 0-9: the windows; 0-41: the fast path's scan (issue 10); report on others
PLACEMENT_MM = 50.0  # the plan's placement tolerance (max of the operator's error and 50 mm)


def grid(rows: int, columns: int, floor_mm: float) -> RectangularGrid:
    sx, sy = floor_mm / columns, floor_mm / rows
    return RectangularGrid(rows=rows, columns=columns, spacing_x_mm=sx, spacing_y_mm=sy,
                           origin_x_mm=sx / 2, origin_y_mm=sy / 2)


def draw_case(seed: int, g: RectangularGrid, floor_mm: float, heading_error_rad: float,
              position_error_mm: float) -> dict:
    """Truth and entry of one case, from the seed alone (module docstring)."""
    rng = np.random.default_rng([seed, 10])
    xs = g.origin_x_mm + g.spacing_x_mm * np.arange(g.columns)
    ys = g.origin_y_mm + g.spacing_y_mm * np.arange(g.rows)
    pts = np.array([(x, y) for x in xs for y in ys])
    while True:
        tx = floor_mm / 2 + rng.uniform(-2000.0, 2000.0, 2)
        if np.min(np.hypot(*(pts - tx).T)) >= 1000.0:
            break
    heading = rng.uniform(-math.pi, math.pi)
    r, a = position_error_mm * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
    return {"tx_x_mm": float(tx[0]), "tx_y_mm": float(tx[1]), "heading_rad": heading,
            "entered_x_mm": float(tx[0] + r * math.cos(a)), "entered_y_mm": float(tx[1] + r * math.sin(a)),
            "entered_heading_rad": float(heading + rng.uniform(-heading_error_rad, heading_error_rad))}


def _world(seed: int, case: dict, floor_mm: float):
    surface = random_surface(seed, kind="mixed", size_mm=floor_mm, amplitude_mm=1.0)
    world = make_world(seed=seed, controller="best", detector_template=detector_template("thesis"), surface=surface,
                       laser=LaserParams(heading_rad=case["heading_rad"]), tx_x_mm=case["tx_x_mm"] - floor_mm / 2,
                       tx_y_mm=case["tx_y_mm"] - floor_mm / 2)
    world.tx.telemetry_on = True
    return world


def wide_search_lower_bound_s(spec: JobCreate, x_mm: float, y_mm: float) -> float:
    """Dwell-limited time of the first point's full tolerance window (module docstring)."""
    d_m = math.hypot(x_mm - spec.transmitter_x_mm, y_mm - spec.transmitter_y_mm) / 1000.0
    p_m = spec.transmitter_position_tolerance_mm / 1000.0
    if spec.transmitter_heading_rad is None:
        width = 2 * math.pi
    else:
        width = 2 * (spec.transmitter_heading_tolerance_rad + math.asin(min(1.0, p_m / d_m))
                     + math.atan(PLACEMENT_MM / 1000.0 / d_m))
    return width / float(dwell_limited_speed_rad_s(d_m + p_m, THESIS_DETECTOR.min_on_s))


def run_case(args) -> dict:
    seed, rows, columns, floor_mm, heading_error_rad, position_error_mm = args
    g = grid(rows, columns, floor_mm)
    case = draw_case(seed, g, floor_mm, heading_error_rad, position_error_mm)
    # the floor frame of the job is the grid's; the world's surface is centred on the floor
    shift = floor_mm / 2
    g_world = g.model_copy(update={"origin_x_mm": g.origin_x_mm - shift, "origin_y_mm": g.origin_y_mm - shift})
    common = {"kind": "flatness_grid", "unattended": True, "grid": g_world, "drift_check": False,
              "operator": SimOperator(seed=seed)}
    rough = JobCreate(transmitter_x_mm=case["entered_x_mm"] - shift, transmitter_y_mm=case["entered_y_mm"] - shift,
                      transmitter_heading_rad=case["entered_heading_rad"],
                      **common)
    known = JobCreate(transmitter_x_mm=case["tx_x_mm"] - shift, transmitter_y_mm=case["tx_y_mm"] - shift,
                      transmitter_heading_rad=case["heading_rad"], transmitter_position_tolerance_mm=0.0,
                      transmitter_heading_tolerance_rad=0.0, **common)
    out = {"seed": seed}
    for name, spec in (("rough", rough), ("known", known)):
        run = run_job(_world(seed, case, floor_mm), spec)
        out[name] = {"measured": sum(p.state == "measured" for p in run.points), "points": len(run.points),
                     "machine_time_s": run.machine_time_s,
                     "failures": sorted({p.failure_reason for p in run.points if p.state != "measured"} - {None})}
    first = grid_points(g_world)[0]
    out["wide_search_s"] = wide_search_lower_bound_s(rough, first.x_mm, first.y_mm)
    out["extra_time_ratio"] = (out["rough"]["machine_time_s"] - out["known"]["machine_time_s"]) / out["wide_search_s"]
    return out


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def run(seeds: int = 50, first_seed: int = 1000, rows: int = 8, columns: int = 5, floor_mm: float = 20000.0,
        heading_error_rad: float = math.radians(15.0), position_error_mm: float = 300.0, workers: int = 1,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    if seeds < 1 or rows * columns < 2:
        raise ValueError("bench setup needs --seeds >= 1 and a grid of at least 2 points")
    args = [(first_seed + i, rows, columns, floor_mm, heading_error_rad, position_error_mm) for i in range(seeds)]
    rows_out = map_cases(run_case, args, workers, lambda k, r: progress(
        f"  case {k}/{seeds}: seed {r['seed']} rough {r['rough']['measured']}/{r['rough']['points']} "
        f"ratio {r['extra_time_ratio']:.2f}"))
    all_ok = sum(r["rough"]["measured"] == r["rough"]["points"] for r in rows_out)
    known_ok = sum(r["known"]["measured"] == r["known"]["points"] for r in rows_out)
    ratio = np.array([r["extra_time_ratio"] for r in rows_out])
    seeds_used = [r["seed"] for r in rows_out]
    overlap = sorted(set(seeds_used) & set(TUNING_SEEDS))
    return {
        "cases": seeds, "seeds": f"{first_seed}..{first_seed + seeds - 1}", "tuning_seeds": list(TUNING_SEEDS),
        "fresh_seeds": not overlap, "points": rows * columns, "floor_m": floor_mm / 1000.0,
        "heading_error_deg": math.degrees(heading_error_rad), "position_error_mm": position_error_mm,
        "all_measured_rate": all_ok / seeds, "all_measured_ci95": clopper_pearson(all_ok, seeds),
        "baseline_all_measured_rate": known_ok / seeds,
        "extra_time_ratio_mean": float(ratio.mean()), "extra_time_ratio_median": float(np.median(ratio)),
        "extra_time_ratio_p95": float(np.percentile(ratio, 95)), "extra_time_ratio_max": float(ratio.max()),
        "share_ratio_le_1_2": float(np.mean(ratio <= 1.2)),
        "mean_machine_time_rough_s": float(np.mean([r["rough"]["machine_time_s"] for r in rows_out])),
        "mean_machine_time_known_s": float(np.mean([r["known"]["machine_time_s"] for r in rows_out])),
        "mean_wide_search_s": float(np.mean([r["wide_search_s"] for r in rows_out])),
        "failures": sorted({f for r in rows_out for f in r["rough"]["failures"]}),
        "target": {"all_measured_rate_min": 0.99, "extra_time_ratio_max": 1.2},
        "per_case": rows_out,
    }
