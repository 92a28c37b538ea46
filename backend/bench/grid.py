"""``laseralign bench grid``: machine time of a 40-point grid job and where it goes (issue 13).

Each case (one seed) is the case of ``bench setup`` (backend/bench/setup.py, drawn there with numpy
from the seed, not by the code judged): a 20 m x 20 m floor with a mild random surface, 40 points
(8 x 5 at the cell centres), the thesis detector (50 ms dwell, 150 ms latency), the transmitter in
the central 4 m x 4 m with a random heading, and the operator's rough entry of issue 10 (heading
+-15 deg, position in a 300 mm disc; the job's tolerances are JobCreate's defaults). The simulated
operator places the detector within 20 mm (SimOperator's default). The floor preset
(sim/floor.py) adds its disturbances; the transmitter was switched on 15 min before the job.

Every case runs twice on the same world (same surface, placements, seeds): the **baseline**, the
procedure before issue 13 (window search at every point, the quality gate's fixed 3 s shortest
window: ``GridOptions(fast_path=False, adaptive_window=False)``), and **ours** (the service's
defaults: the known-detector fast path once the pose is registered, backend/plans/fastpath.py, and
the shortest window from the wander the job has seen, backend/analysis/wander.py). Reported per
run: machine time (the simulated clock: laser, motor, waiting), the time by phase (search: window
searches with their crossing and centring; moves and settle: the fast path's moves and probe
readings; averaging: the measuring windows with their latency wait; drift revisits: the whole
revisit of the first point; other: the rest), fast-path hits and misses, and the flatness error:
the job's minimum zone (the service's result code) against the brute-force minimum zone of the
surface's heights at the planned points (backend/bench/accuracy.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from api_schema.jobs import JobCreate, SimOperator
from backend.analysis.uncertainty import InstrumentSpec
from backend.bench.accuracy import WARM_FOR_S, instrument_for, true_minimum_zone_mm
from backend.bench.jobsim import run_job
from backend.bench.localize import detector_template
from backend.bench.parallel import map_cases
from backend.bench.setup import draw_case, grid
from backend.jobs.results import job_results, run_inputs
from backend.plans.jobs import BASELINE, GridOptions
from sim.floor import FLOOR_NAMES, Floor, floor_preset
from sim.optics import LaserParams
from sim.surfaces import random_surface
from sim.world import make_world

TUNING_SEEDS = (*range(0, 5), *range(2000, 2004))  # looked at while tuning the fast path and the window rule
TARGET_S = 80.0
PHASE_KEYS = ("search", "moves", "settle", "averaging", "beam_waits", "drift_revisits")


def _world(seed: int, case: dict, floor_mm: float, floor_name: str):
    surface = random_surface(seed, kind="mixed", size_mm=floor_mm, amplitude_mm=1.0)
    world = make_world(seed=seed, controller="best", detector_template=detector_template("thesis"), surface=surface,
                       laser=LaserParams(heading_rad=case["heading_rad"]), tx_x_mm=case["tx_x_mm"] - floor_mm / 2,
                       tx_y_mm=case["tx_y_mm"] - floor_mm / 2,
                       floor=floor_preset(floor_name, switched_on_s=-WARM_FOR_S))
    world.tx.telemetry_on = True
    return world


def _one(world, spec: JobCreate, options: GridOptions, seed: int) -> dict:
    run = run_job(world, spec, options=options)
    ok = [p for p in run.points if p.state == "measured"]
    phases = {k: float(run.result.get("phases_s", {}).get(k, 0.0)) for k in PHASE_KEYS}
    phases["other"] = run.machine_time_s - sum(phases.values())
    out = {"machine_time_s": run.machine_time_s, "measured": len(ok), "points": len(run.points),
           "phases_s": phases, "fast_path": run.result.get("fast_path", {}),
           "failures": sorted({p.failure_reason for p in run.points if p.state != "measured"} - {None})}
    if len(ok) < 3:
        return out | {"flatness_error_mm": math.nan}
    floor = world.floor_sim.floor if world.floor_sim else Floor()
    judged = spec.model_copy(update={"instrument": instrument_for(floor, InstrumentSpec.local_slope_rms_mm_per_m)})
    res = job_results(run.points, None, n_samples=200, seed=seed, **run_inputs(judged, run.result))
    mz = res["references"]["minimum-zone"]
    x, y = np.array([p.x_mm for p in ok]), np.array([p.y_mm for p in ok])
    truth = true_minimum_zone_mm(x, y, world.surface.height_mm(x, y))
    return out | {"flatness_mm": mz["flatness_mm"], "true_flatness_mm": truth,
                  "flatness_error_mm": mz["flatness_mm"] - truth,
                  "expanded_uncertainty_mm": mz["expanded_uncertainty_mm"]}


def run_case(args) -> dict:
    seed, floor_name, rows, columns, floor_mm = args
    g = grid(rows, columns, floor_mm)
    case = draw_case(seed, g, floor_mm, math.radians(15.0), 300.0)
    shift = floor_mm / 2
    g_world = g.model_copy(update={"origin_x_mm": g.origin_x_mm - shift, "origin_y_mm": g.origin_y_mm - shift})
    spec = JobCreate(kind="flatness_grid", unattended=True, grid=g_world, operator=SimOperator(seed=seed),
                     transmitter_x_mm=case["entered_x_mm"] - shift, transmitter_y_mm=case["entered_y_mm"] - shift,
                     transmitter_heading_rad=case["entered_heading_rad"])
    out = {"seed": seed, "floor": floor_name}
    for name, options in (("baseline", BASELINE), ("ours", GridOptions())):
        out[name] = _one(_world(seed, case, floor_mm, floor_name), spec, options, seed)
    out["ratio"] = out["ours"]["machine_time_s"] / out["baseline"]["machine_time_s"]
    return out


def _summary(rows: list[dict], which: str) -> dict:
    t = np.array([r[which]["machine_time_s"] for r in rows])
    err = np.array([r[which]["flatness_error_mm"] for r in rows])
    ph = {k: float(np.mean([r[which]["phases_s"][k] for r in rows])) for k in (*PHASE_KEYS, "other")}
    fast = {k: int(sum(r[which]["fast_path"].get(k, 0) for r in rows)) for k in ("hit", "swept", "miss", "searches")}
    return {"machine_time_mean_s": float(t.mean()), "machine_time_median_s": float(np.median(t)),
            "machine_time_max_s": float(t.max()), "machine_time_s": [float(v) for v in t],
            "mean_phases_s": ph, "fast_path_totals": fast,
            "all_measured_jobs": int(sum(r[which]["measured"] == r[which]["points"] for r in rows)),
            "flatness_error_max_abs_mm": float(np.nanmax(np.abs(err))),
            "flatness_error_rms_mm": float(np.sqrt(np.nanmean(err ** 2))),
            "flatness_errors_mm": [float(v) for v in err],
            "failures": sorted({f for r in rows for f in r[which]["failures"]})}


def run(floors: tuple[str, ...] = ("clean", "workshop"), seeds: int = 6, first_seed: int = 3000, rows: int = 8,
        columns: int = 5, floor_mm: float = 20_000.0, workers: int = 1,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    bad = [f for f in floors if f not in FLOOR_NAMES]
    if bad or not floors:
        raise ValueError(f"unknown floor preset(s) {bad}: use some of {', '.join(FLOOR_NAMES)}")
    if seeds < 1 or rows * columns < 4:
        raise ValueError("bench grid needs --seeds >= 1 and a grid of at least 4 points")
    out = {"points": rows * columns, "floor_m": floor_mm / 1000.0, "detector": "thesis",
           "seeds": f"{first_seed}..{first_seed + seeds - 1}", "tuning_seeds": list(TUNING_SEEDS),
           "fresh_seeds": not set(range(first_seed, first_seed + seeds)) & set(TUNING_SEEDS),
           "target_machine_time_s": TARGET_S, "target_flatness_error_mm": 0.02, "presets": {}}
    for f in floors:
        args = [(first_seed + i, f, rows, columns, floor_mm) for i in range(seeds)]
        rows_out = map_cases(run_case, args, workers, lambda k, r, f=f: progress(
            f"  {f} case {k}/{seeds}: seed {r['seed']} baseline {r['baseline']['machine_time_s']:.1f} s, "
            f"ours {r['ours']['machine_time_s']:.1f} s, error {r['ours']['flatness_error_mm']:+.4f} mm"))
        ours, base = _summary(rows_out, "ours"), _summary(rows_out, "baseline")
        ratio = np.array([r["ratio"] for r in rows_out])
        out["presets"][f] = {
            "machine_time_s": ours["machine_time_mean_s"], "baseline_machine_time_s": base["machine_time_mean_s"],
            "ratio_mean": float(ratio.mean()), "ratio_max": float(ratio.max()),
            "meets_time_target": bool(ours["machine_time_max_s"] <= TARGET_S),
            "meets_flatness_target": bool(ours["flatness_error_max_abs_mm"] <= 0.02),
            "ours": ours, "baseline": base}
    return out
