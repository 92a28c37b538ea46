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
from itertools import combinations

import numpy as np

from api_schema.jobs import JobCreate, JobPublic, PointPublic, QualityGate, RectangularGrid, SimOperator
from backend.analysis.uncertainty import InstrumentSpec
from backend.bench.parallel import map_cases
from backend.jobs.devices import simulated_placement
from backend.jobs.grids import grid_points
from backend.jobs.results import job_results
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


def run_grid_job(world: World, spec: JobCreate) -> tuple[list[PointPublic], dict]:
    """An unattended grid job on the world in lockstep: device messages to the world, job messages
    handled as the job runner would (operator placement, point records, result updates)."""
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


def instrument_for(floor: Floor) -> InstrumentSpec:
    """The data sheet of the simulated instrument: the spreads the floor draws its PSD scale error
    and mast tilt from (their values in a given world stay unknown to the budget)."""
    psd, tilt = floor.psd, floor.tilt
    return InstrumentSpec(psd_scale_u=psd.scale_sigma if psd else 0.0,
                          psd_nonlinearity_at_edge_mm=psd.nonlinearity_at_edge_mm if psd else 0.0,
                          mast_mm=tilt.mast_mm if tilt else 1000.0, tilt_sigma_rad=tilt.tilt_sigma_rad if tilt else 0.0)


def job_spec(floor_name: str, seed: int, tx: tuple, placement_error_mm: float = 5.0) -> JobCreate:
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
                     transmitter_x_mm=tx[0], transmitter_y_mm=tx[1], transmitter_heading_rad=tx[2])


def run_job(args) -> dict:
    """One job; a plain dict so that it crosses process boundaries."""
    floor_name, seed, n_samples, placement_error_mm = args
    s = SETUPS[floor_name]
    world, tx = _world(seed, floor_name, s["size_mm"], s["amplitude_mm"])
    spec = job_spec(floor_name, seed, tx, placement_error_mm)
    pts, result = run_grid_job(world, spec)
    ok = [p for p in pts if p.state == "measured"]
    out = {"seed": seed, "placement_error_mm": placement_error_mm, "points": len(pts), "measured": len(ok),
           "sim_time_s": world.tx.t_s}
    if len(ok) < len(pts):
        return out | {"failed": True}
    res = job_results(pts, None, revisits=result.get("drift_revisits"), correct=True,
                      point_stats=result.get("point_stats"), placement_radius_mm=spec.operator.placement_error_mm,
                      n_samples=n_samples, seed=seed, instrument=instrument_for(world.floor_sim.floor if
                                                                                   world.floor_sim else Floor()))
    mz = res["references"]["minimum-zone"]
    x, y = np.array([p.x_mm for p in ok]), np.array([p.y_mm for p in ok])
    truth = true_minimum_zone_mm(x, y, world.surface.height_mm(x, y))
    err = mz["flatness_mm"] - truth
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


def summarize(rows: list[dict], floor_name: str, seed: int) -> dict:
    done = [r for r in rows if not r["failed"]]
    err = np.array([r["error_mm"] for r in done])
    big_u = np.array([r["expanded_mm"] for r in done])
    k = sum(r["covered"] for r in done)
    rms = float(np.sqrt(np.mean(err**2))) if done else math.nan
    med_u = float(np.median(big_u)) if done else math.nan
    terms = sorted({t for r in done for t in r["budget"]})
    s = SETUPS[floor_name]
    return {
        "coverage": k / len(done) if done else math.nan, "coverage_ci95": list(wilson_interval(k, len(done))),
        "rms_error_mm": rms, "median_expanded_uncertainty_mm": med_u,
        "ratio_u_to_rms": med_u / rms if rms > 0 else math.inf,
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
        placement_error_mm: float = 5.0, progress: Callable[[str], None] = lambda s: None) -> dict:
    if floor not in FLOOR_NAMES:
        raise ValueError(f"unknown floor preset {floor!r}: use one of {', '.join(FLOOR_NAMES)}")
    if jobs < 1:
        raise ValueError("--jobs must be >= 1")
    args = [(floor, seed * 100_000 + i, n_samples, placement_error_mm) for i in range(jobs)]
    rows = map_cases(run_job, args, workers, lambda k, r: progress(
        f"  job {k}/{jobs}: error {r.get('error_mm', math.nan):+.4f} mm, U {r.get('expanded_mm', math.nan):.4f} mm"))
    return summarize(rows, floor, seed)
