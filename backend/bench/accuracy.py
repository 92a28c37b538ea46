"""``laseralign bench accuracy``: does the reported flatness uncertainty tell the truth?

Each job is an unattended ``flatness_grid`` job: the service's plan (backend/plans/jobs.py) run in
lockstep on a simulated world (``world_executor.execute``) with a floor preset (sim/floor.py), the
simulated operator placing the detector as in the service (backend/jobs/devices.py), and the
service's result code (backend/jobs/results.py: drift correction, budget, Monte Carlo).

Cases are generated independently of the code judged: a seeded ``random_surface`` ("mixed": tilted
plane, bow, twist, bump, waviness), the transmitter 1-2 m outside the middle of one edge, its heading
random within +-0.3 rad of the floor's direction, the floor's disturbances from their physical models. The truth is the
minimum zone of the *surface's* heights at the planned points, found by brute force over every
plane orientation a minimum zone can have (3-1 and 2-2 contact, ISO 12781) - not by the LP the
service uses. A job is covered when |reported - true| <= U (the reported expanded uncertainty).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from itertools import combinations

import numpy as np

from api_schema.jobs import Instrument, JobCreate, JobPublic, PointPublic, QualityGate, RectangularGrid, SimOperator
from backend.analysis.uncertainty import neighbour_slopes
from backend.bench.accuracy_truth import job_breakdown, summarize_breakdown
from backend.bench.parallel import map_cases
from backend.jobs.devices import simulated_placement
from backend.jobs.grids import grid_points
from backend.jobs.results import job_results, run_inputs
from backend.plans import messages as m
from backend.plans.jobs import job_plan
from backend.plans.world_executor import execute
from sim.floor import FLOOR_NAMES, Floor, floor_preset
from sim.optics import Detector, LaserParams
from sim.surfaces import random_surface
from sim.world import World, make_world

SETUPS = {  # floor size (square), grid, surface amplitude per preset
    "clean": {"size_mm": 10_000.0, "rows": 3, "columns": 3, "amplitude_mm": 0.5, "max_window_s": 12.0},
    "workshop": {"size_mm": 10_000.0, "rows": 3, "columns": 3, "amplitude_mm": 0.5, "max_window_s": 12.0},
    "factory": {"size_mm": 12_000.0, "rows": 3, "columns": 3, "amplitude_mm": 0.5, "max_window_s": 20.0},
}
WARM_FOR_S = 900.0  # the transmitter was switched on 15 min before the job (past its warm-up)
DRIFT_REVISIT_EVERY_S = 120.0


def true_minimum_zone_mm(x_mm, y_mm, h_mm) -> float:
    """Brute-force minimum zone: min over candidate orientations (a, b) of ptp(h - a x - b y). The
    optimum has 4 contacts: 3 points on one plane (orientation of their plane) or 2 + 2 (the plane
    containing both point-pair directions); every such orientation is tried."""
    x, y, h = (np.asarray(v, float) for v in (x_mm, y_mm, h_mm))
    p = np.column_stack([x, y, h])
    normals = []
    for i, j, k in combinations(range(x.size), 3):
        normals.append(np.cross(p[j] - p[i], p[k] - p[i]))
    pairs = [p[j] - p[i] for i, j in combinations(range(x.size), 2)]
    for d1, d2 in combinations(pairs, 2):
        normals.append(np.cross(d1, d2))
    n = np.array(normals)
    n = n[np.abs(n[:, 2]) > 1e-9 * np.linalg.norm(n, axis=1)]
    a, b = -n[:, 0] / n[:, 2], -n[:, 1] / n[:, 2]
    dev = h[None, :] - a[:, None] * x[None, :] - b[:, None] * y[None, :]
    return float(np.min(np.ptp(dev, axis=1)))


def _world(seed: int, floor_name: str, size_mm: float, amplitude_mm: float) -> tuple[World, tuple]:
    rng = np.random.default_rng([seed, 1])
    # 1-2 m outside the middle of one edge, heading into the floor: every bearing within +-90 deg
    tx = (float(rng.uniform(-500, 500)), -size_mm / 2 - float(rng.uniform(1000, 2000)),
          math.pi / 2 + float(rng.uniform(-0.3, 0.3)))
    surface = random_surface(seed, "mixed", size_mm=size_mm, amplitude_mm=amplitude_mm)
    floor = floor_preset(floor_name, switched_on_s=-WARM_FOR_S)
    world = make_world(seed=seed, controller="best", surface=surface, laser=LaserParams(heading_rad=tx[2]),
                       tx_x_mm=tx[0], tx_y_mm=tx[1], floor=floor,
                       detector_template=Detector(distance_m=10.0, bearing_rad=0.0, latency_jitter_s=0.010))
    world.tx.telemetry_on = True
    return world, tx


def run_grid_job(world: World, spec: JobCreate, placed: dict | None = None) -> tuple[list[PointPublic], dict]:
    """An unattended grid job on the world in lockstep: device messages to the world, job messages
    handled as the job runner would (operator placement, point records, result updates). ``placed``
    (if given) gets, per recorded point, where the detector really stood and its floor disturbance."""
    pts = [PointPublic(index=i, x_mm=g.x_mm, y_mm=g.y_mm, label=g.label) for i, g in enumerate(grid_points(spec.grid))]
    job = JobPublic(id=1, kind="flatness_grid", state="running", device="default", created_at="", updated_at="",
                    points_total=len(pts), points_done=0, spec=spec)
    result: dict = {}
    plan = job_plan(job, pts)
    answer, sequence = None, 0
    try:
        while True:
            msg = plan.send(answer)
            answer = None
            if isinstance(msg, m.AskOperator):
                world.place_detector(simulated_placement(msg.x_mm, msg.y_mm, spec.operator, msg.point_index))
            elif isinstance(msg, m.RecordPoint):
                if placed is not None and world.placement is not None:
                    dist = getattr(world._detsim, "disturbance", None)  # noqa: SLF001 - the bench reads the truth
                    placed[msg.index] = (world.placement, dist)
                sequence += 1
                known = set(PointPublic.model_fields)
                vals = {k: v for k, v in msg.values.items() if k in known}
                pts[msg.index] = pts[msg.index].model_copy(update={**vals, "state": msg.state, "attempts": msg.attempts,
                                                                   "n_readings": len(msg.readings),
                                                                   "sequence": sequence})
            elif isinstance(msg, m.UpdateResult):
                result.update(msg.values)
            elif not isinstance(msg, m.Emit | m.Checkpoint):
                answer = execute(world, msg)
    except StopIteration as stop:
        result.update(stop.value or {})
    finally:
        plan.close()
        world.tx.set_laser(False)
        world.tx.stop()
    return pts, result


PILOT_SEEDS = range(100_000, 100_020)  # the pilot survey's floors: the tuning seeds (--seed 1), never judged
PILOT_SPACING_MM = 100.0


def pilot_subgrid_slope_mm_per_m(floor_name: str) -> float:
    """The floor class's rms slope between the grid points (``pilot_survey``)."""
    return pilot_survey(floor_name)[0]


@lru_cache(maxsize=8)
def pilot_survey(floor_name: str) -> tuple[float, tuple[float, ...]]:
    """The floor class's slope between the grid points, as a pilot survey finds it: on floors of
    the class that the bench never judges (``PILOT_SEEDS``), per floor the mean square slope of a
    dense survey (heights every 0.1 m, central differences) minus the mean square slope the job's
    grid sees with its neighbours (``neighbour_slopes`` at the planned points). Returns (rms over
    the floors in mm/m, each floor's value relative to it). The budget adds this part, which no
    grid can see, to the neighbour slope of each job's own heights."""
    s = SETUPS[floor_name]
    half = s["size_mm"] / 2
    dense = np.arange(-half + PILOT_SPACING_MM, half, PILOT_SPACING_MM)
    gx_, gy_ = np.meshgrid(dense, dense)
    gx_, gy_ = gx_.ravel(), gy_.ravel()
    step = PILOT_SPACING_MM / 2
    total, seen = [], []
    for seed in PILOT_SEEDS:
        surf = random_surface(seed, "mixed", size_mm=s["size_mm"], amplitude_mm=s["amplitude_mm"])
        dx = (surf.height_mm(gx_ + step, gy_) - surf.height_mm(gx_ - step, gy_)) / (2 * step)
        dy = (surf.height_mm(gx_, gy_ + step) - surf.height_mm(gx_, gy_ - step)) / (2 * step)
        total.append(np.mean(dx**2 + dy**2))
        pts = grid_points(job_spec(floor_name, seed, (0.0, -half - 1500.0, math.pi / 2)).grid)
        x, y = np.array([p.x_mm for p in pts]), np.array([p.y_mm for p in pts])
        seen.append(np.mean(neighbour_slopes(x, y, surf.height_mm(x, y)) ** 2))
    sub2 = np.maximum(np.array(total) - np.array(seen), 0.0)
    rms = math.sqrt(float(np.mean(sub2)))
    return 1000.0 * rms, (tuple(float(v) for v in np.sqrt(sub2) / rms) if rms > 0 else ())


def instrument_for(floor: Floor, subgrid_slope_mm_per_m: float,
                   slope_factors: tuple[float, ...] = ()) -> Instrument:
    """The job's ``instrument`` block for the simulated instrument: the data sheet's spreads the
    floor draws its PSD scale error and mast tilt from (their values in a given world stay unknown
    to the budget), and the floor class's slope between grid points from the pilot survey. The
    bench passes it in the JobCreate, as a served job would."""
    psd, tilt = floor.psd, floor.tilt
    return Instrument(psd_scale_u=psd.scale_sigma if psd else 0.0,
                      psd_nonlinearity_at_edge_mm=psd.nonlinearity_at_edge_mm if psd else 0.0,
                      mast_mm=tilt.mast_mm if tilt else 1000.0, tilt_sigma_rad=tilt.tilt_sigma_rad if tilt else 0.0,
                      subgrid_slope_rms_mm_per_m=subgrid_slope_mm_per_m, subgrid_slope_factors=list(slope_factors))


def job_spec(floor_name: str, seed: int, tx: tuple, placement_error_mm: float = 5.0,
             instrument: Instrument | None = None) -> JobCreate:
    s = SETUPS[floor_name]
    spacing_x = s["size_mm"] / (s["columns"] - 1)
    spacing_y = s["size_mm"] / (s["rows"] - 1)
    operator = SimOperator(placement_error_mm=placement_error_mm, seed=seed)
    return JobCreate(kind="flatness_grid", unattended=True, operator=operator,
                     grid=RectangularGrid(rows=s["rows"], columns=s["columns"], spacing_x_mm=spacing_x,
                                          spacing_y_mm=spacing_y, origin_x_mm=-s["size_mm"] / 2,
                                          origin_y_mm=-s["size_mm"] / 2),
                     quality=QualityGate(max_spread_mm=0.5, max_window_s=s["max_window_s"]), drift_check=True,
                     drift_check_every_s=DRIFT_REVISIT_EVERY_S, drift_correct=True,
                     transmitter_x_mm=tx[0], transmitter_y_mm=tx[1], transmitter_heading_rad=tx[2],
                     instrument=instrument or Instrument())


def run_job(args) -> dict:
    """One job; a plain dict so that it crosses process boundaries."""
    floor_name, seed, n_samples, placement_error_mm, breakdown, stored_u = (tuple(args) + (False, False))[:6]
    s = SETUPS[floor_name]
    world, tx = _world(seed, floor_name, s["size_mm"], s["amplitude_mm"])
    floor = world.floor_sim.floor if world.floor_sim else Floor()
    spec = job_spec(floor_name, seed, tx, placement_error_mm, instrument_for(floor, *pilot_survey(floor_name)))
    placed: dict = {}
    pts, result = run_grid_job(world, spec, placed)
    ok = [p for p in pts if p.state == "measured"]
    out = {"seed": seed, "placement_error_mm": placement_error_mm, "points": len(pts), "measured": len(ok),
           "sim_time_s": world.tx.t_s}
    if len(ok) < len(pts):
        return out | {"failed": True}
    # the result as the service computes it for a stored job (GET /jobs/{id}/results)
    inputs = run_inputs(spec, result)
    res = job_results(pts, None, n_samples=n_samples, seed=seed, **inputs)
    mz = res["references"]["minimum-zone"]
    x, y = np.array([p.x_mm for p in ok]), np.array([p.y_mm for p in ok])
    truth = true_minimum_zone_mm(x, y, world.surface.height_mm(x, y))
    err = mz["flatness_mm"] - truth
    if stored_u:  # the same readings without the job's final wander evidence (docs/measurement.md 4.5)
        old = job_results(pts, None, n_samples=n_samples, seed=seed,
                          **(inputs | {"wander_evidence": None}))["references"]["minimum-zone"]
        out["stored_u"] = {"error_mm": old["flatness_mm"] - truth, "expanded_mm": old["expanded_uncertainty_mm"]}
    if breakdown:
        stats = result.get("point_stats") or {}
        pu = res["point_uncertainty"]
        dc = np.array([r["drift_correction_mm"] for r in pu])
        h_corr = np.array([p.height_mm for p in ok]) - dc
        out["breakdown"] = job_breakdown(world, ok, placed, stats, float(stats[str(pts[0].index)]["t_s"]), dc, h_corr,
                                         [r["budget"] for r in pu], true_minimum_zone_mm, truth)
    return out | {"failed": False, "true_mm": truth, "reported_mm": mz["flatness_mm"], "error_mm": err,
                  "expanded_mm": mz["expanded_uncertainty_mm"], "u_mm": mz["u_flatness_mm"],
                  "interval_mm": mz["coverage_interval_mm"], "bias_mm": mz["bias_mm"],
                  "covered": bool(abs(err) <= mz["expanded_uncertainty_mm"]),
                  "in_interval": bool(mz["coverage_interval_mm"][0] <= truth <= mz["coverage_interval_mm"][1]),
                  "budget": {r["term"]: r["u_mm"] for r in mz["budget"]},
                  "revisits": len(result.get("drift_revisits", []))}


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(c - h, 0.0), min(c + h, 1.0))


def ratio_interval(err_mm: np.ndarray, big_u_mm: np.ndarray, resamples: int = 4000, seed: int = 0) -> list[float]:
    """95 % percentile-bootstrap interval of median U / rms error, resampling the jobs (seeded)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, err_mm.size, (resamples, err_mm.size))
    rms = np.sqrt(np.mean(err_mm[idx] ** 2, axis=1))
    ratios = np.median(big_u_mm[idx], axis=1) / np.maximum(rms, 1e-15)
    return [float(v) for v in np.percentile(ratios, [2.5, 97.5])]


def coverage_figures(err_mm: np.ndarray, big_u_mm: np.ndarray) -> dict:
    """Coverage (|error| <= U) with its Wilson interval, rms error, median U and their ratio."""
    n = err_mm.size
    k = int(np.sum(np.abs(err_mm) <= big_u_mm))
    rms = float(np.sqrt(np.mean(err_mm**2))) if n else math.nan
    med_u = float(np.median(big_u_mm)) if n else math.nan
    return {"coverage": k / n if n else math.nan, "coverage_ci95": list(wilson_interval(k, n)),
            "rms_error_mm": rms, "median_expanded_uncertainty_mm": med_u,
            "ratio_u_to_rms": med_u / rms if rms > 0 else math.inf}


def summarize(rows: list[dict], floor_name: str, seed: int) -> dict:
    done = [r for r in rows if not r["failed"]]
    err = np.array([r["error_mm"] for r in done])
    big_u = np.array([r["expanded_mm"] for r in done])
    terms = sorted({t for r in done for t in r["budget"]})
    s = SETUPS[floor_name]
    return {
        **coverage_figures(err, big_u),
        "ratio_u_to_rms_ci95": ratio_interval(err, big_u) if done else [math.nan, math.nan],
        "interval_coverage": float(np.mean([r["in_interval"] for r in done])) if done else math.nan,
        "mean_error_mm": float(np.mean(err)) if done else math.nan,
        "median_bias_estimate_mm": float(np.median([r["bias_mm"] for r in done])) if done else math.nan,
        "median_true_flatness_mm": float(np.median([r["true_mm"] for r in done])) if done else math.nan,
        "median_budget_mm": {t: float(np.median([r["budget"].get(t, 0.0) for r in done])) for t in terms},
        "median_sim_time_s": float(np.median([r["sim_time_s"] for r in rows])),
        "placement_error_mm": rows[0].get("placement_error_mm") if rows else None,
        "jobs": len(rows), "jobs_failed": len(rows) - len(done), "floor": floor_name, "seed": seed,
        "grid": f"{s['rows']} x {s['columns']} on {s['size_mm'] / 1000:g} m x {s['size_mm'] / 1000:g} m",
        "seeds": [r["seed"] for r in rows],
    }


def run(floor: str = "factory", jobs: int = 50, seed: int = 1, workers: int = 1, n_samples: int = 1000,
        placement_error_mm: float = 5.0, progress: Callable[[str], None] = lambda s: None,
        breakdown: bool = False, stored_u: bool = False) -> dict:
    if floor not in FLOOR_NAMES:
        raise ValueError(f"unknown floor preset {floor!r}: use one of {', '.join(FLOOR_NAMES)}")
    if jobs < 1:
        raise ValueError("--jobs must be >= 1")
    args = [(floor, seed * 100_000 + i, n_samples, placement_error_mm, breakdown, stored_u) for i in range(jobs)]
    rows = map_cases(run_job, args, workers, lambda k, r: progress(
        f"  job {k}/{jobs}: error {r.get('error_mm', math.nan):+.4f} mm, U {r.get('expanded_mm', math.nan):.4f} mm"))
    out = summarize(rows, floor, seed)
    out["subgrid_slope_mm_per_m"] = pilot_subgrid_slope_mm_per_m(floor)
    if breakdown:
        out["truth_vs_budget"] = summarize_breakdown(rows)
    if stored_u:
        out["stored_u"] = summarize_stored_u(rows)
    return out


def summarize_stored_u(rows: list[dict]) -> dict:
    """Coverage and U / rms of the same jobs without their final wander evidence (``--stored-u``)."""
    done = [r["stored_u"] for r in rows if not r["failed"]]
    figs = coverage_figures(np.array([r["error_mm"] for r in done]), np.array([r["expanded_mm"] for r in done]))
    return {k: v for k, v in figs.items() if k != "rms_error_mm"}  # the same errors as the main figure
