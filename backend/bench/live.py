"""``laseralign bench live``: how often a live levelling job refreshes every foot, and how long a
revisit of a known detector takes (issue 13 targets; docs/levelling.md "Figures").

Each case (one seed) is a machine standing on ``detectors`` feet, one detector each, with the
transmitter at the origin, drawn here with numpy from the seed alone (not by the code judged):

* the machine: a rectangle of length uniform 1.0-2.5 m and width 0.6-1.5 m, turned uniformly,
  its centre at ``distance_m`` x uniform(0.9, 1.1) and at a bearing uniform in +-0.6 rad of the
  transmitter's heading (itself uniform over the turn); 4 feet at the corners, other counts
  equally spaced round the perimeter, so the feet spread over the bearings the machine covers;
* the floor: a seeded ``random_surface`` ("mixed", +-0.5 mm), the ``workshop`` disturbances;
* the drive: a perturbed plant (sim.control.robustness.monte_carlo_plants, every parameter within
  +-``plant_spread`` of nominal, seeded by the case);
* the simulated operator places detector i at foot i within 10 mm (seeded by the case); the
  transmitter pose is entered roughly (position within 200 mm, heading within +-0.2 rad), the
  job's default tolerances (300 mm, 0.26 rad) apply.

The job is the service's live plan (backend/plans/live.py) in lockstep (backend/bench/livesim.py)
with the detector's data sheet (thesis: 50 ms dwell, 150 ms latency; fast: 1 ms, 10 ms), run for
``duration_s`` of cycling after every detector is located. Figures:

* ``cycle_median_s`` / ``cycle_p95_s``: the time between two refreshes of the same foot, pooled
  over every foot and case (the ``cycle_s`` the job reports is the median of these);
* ``per_foot_refresh_median_s``: each foot's median refresh interval (median over cases);
* ``revisit_median_s`` / ``revisit_p95_s``: after the job, ``revisits`` times per case the head is
  sent uniformly 0.05-1.0 rad away from detector 0 (either side) and the fast path
  (backend/plans/revisit.py ``revisit``) brings it back and reads it, from the move command to the
  reading in hand (latency included);
* ``height_error_max_mm``: the largest error of the final heights relative to foot 0 against the
  world's truth at the placements (the cycle must also measure right).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from api_schema.jobs import JobCreate, SimOperator
from backend.bench.livesim import run_live
from backend.bench.localize import SPECS, detector_template
from backend.bench.parallel import map_cases
from backend.bench.setup import clopper_pearson
from backend.plans.revisit import KnownDetector, RevisitConfig, revisit
from backend.plans.world_executor import run_plan
from sim.control.robustness import monte_carlo_plants
from sim.floor import floor_preset
from sim.optics import LaserParams
from sim.surfaces import random_surface
from sim.world import make_world

TUNING_SEEDS = (0, 1, 2)  # used while the dwell, settle band and cycle order were chosen
TARGETS = {"thesis": {"cycle_median_s": 2.0, "revisit_median_s_at_20m": 0.8}, "fast": {"cycle_median_s": 0.6}}
PLACEMENT_MM = 10.0


def draw_case(seed: int, n_feet: int, distance_m: float) -> dict:
    """The machine, transmitter heading and head start of one case, from the seed alone."""
    rng = np.random.default_rng([seed, 13])
    heading = float(rng.uniform(-math.pi, math.pi))
    length, width = float(rng.uniform(1000.0, 2500.0)), float(rng.uniform(600.0, 1500.0))
    turn = float(rng.uniform(-math.pi, math.pi))
    d_mm = 1000.0 * distance_m * float(rng.uniform(0.9, 1.1))
    az = heading + float(rng.uniform(-0.6, 0.6))
    cx, cy = d_mm * math.cos(az), d_mm * math.sin(az)
    if n_feet == 4:
        local = [(-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2), (-length / 2, width / 2)]
    else:  # equally spaced round the perimeter
        per = 2 * (length + width)
        local = []
        for k in range(n_feet):
            s = per * k / n_feet
            if s < length:
                local.append((-length / 2 + s, -width / 2))
            elif s < length + width:
                local.append((length / 2, -width / 2 + s - length))
            elif s < 2 * length + width:
                local.append((length / 2 - (s - length - width), width / 2))
            else:
                local.append((-length / 2, width / 2 - (s - 2 * length - width)))
    c, s_ = math.cos(turn), math.sin(turn)
    feet = [{"x_mm": cx + c * x - s_ * y, "y_mm": cy + s_ * x + c * y, "label": chr(ord("A") + k)}
            for k, (x, y) in enumerate(local)]
    offsets = rng.uniform(0.05, 1.0, 64) * rng.choice([-1.0, 1.0], 64)
    r, a = 200.0 * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)  # the operator's rough entry
    entered = (r * math.cos(a), r * math.sin(a), heading + float(rng.uniform(-0.2, 0.2)))
    return {"heading_rad": heading, "feet": feet, "machine_mm": (length, width), "revisit_offsets_rad": offsets,
            "entered": entered}


def run_case(args) -> dict:
    seed, n_feet, kind, distance_m, duration_s, revisits, plant_spread = args
    case = draw_case(seed, n_feet, distance_m)
    rig = monte_carlo_plants(1, seed=seed, spread=plant_spread)[0].rig if plant_spread > 0 else None
    extent = 2.5 * 1000.0 * distance_m + 3000.0
    world = make_world(seed=seed, rig=rig, controller="best", detector_template=detector_template(kind),
                       surface=random_surface(seed, "mixed", size_mm=extent, amplitude_mm=0.5),
                       laser=LaserParams(heading_rad=case["heading_rad"]), floor=floor_preset("workshop"),
                       n_detectors=n_feet)
    world.tx.telemetry_on = True
    ex, ey, eh = case["entered"]
    spec = JobCreate(kind="live", feet=case["feet"], unattended=True, duration_s=duration_s,
                     transmitter_x_mm=ex, transmitter_y_mm=ey, transmitter_heading_rad=eh,
                     operator=SimOperator(placement_error_mm=PLACEMENT_MM, seed=seed))
    run = run_live(world, spec, SPECS[kind])
    final = run.result.get("live") or {"feet": []}
    # refresh intervals of each foot, from the documents emitted (each foot's update times)
    times: dict[int, list[float]] = {}
    for doc in run.states:
        for k, f in enumerate(doc["feet"]):
            t = f.get("updated_at_s")
            if t is not None and (not times.get(k) or t > times[k][-1]):
                times.setdefault(k, []).append(t)
    intervals = {k: np.diff(v).tolist() for k, v in times.items()}
    live = [f for f in final["feet"] if f["state"] == "live"]
    out = {"seed": seed, "feet": n_feet, "cycles": run.result.get("cycles", 0), "live_feet": len(live),
           "intervals_s": [x for v in intervals.values() for x in v],
           "per_foot_median_s": [float(np.median(intervals[k])) if intervals.get(k) else None for k in range(n_feet)],
           "job_cycle_s": final.get("cycle_s")}
    # heights against the truth where the detectors really stand (relative to foot 0)
    truth = [float(world.surface_height_mm(d.placement.x_mm, d.placement.y_mm)) if d.placement else math.nan
             for d in world.detectors]
    meas = [f["height_mm"] if f["state"] == "live" else math.nan for f in final["feet"]]
    if meas and not math.isnan(meas[0]):
        errs = [abs((mm - meas[0]) - (tt - truth[0])) for mm, tt in zip(meas, truth, strict=True) if not math.isnan(mm)]
        out["height_error_max_mm"] = max(errs) if errs else None
    # revisits of detector 0 from elsewhere
    f0 = next((p for p in run.points if p.index == 0), None)
    out["revisit_s"], out["revisit_found"] = [], 0
    if f0 is not None and f0.bearing_rad is not None and f0.distance_m is not None:
        known = KnownDetector(f0.bearing_rad, f0.distance_m, 0)
        cfg = RevisitConfig(spec=SPECS[kind])
        for off in case["revisit_offsets_rad"][:revisits]:
            world.tx.move_to(known.bearing_rad + float(off))
            world.advance(1.0)
            res = run_plan(world, revisit(known, cfg))
            out["revisit_s"].append(res.duration_s)
            out["revisit_found"] += int(res.found)
            if res.found:
                known = res.known
    return out


def _pct(values, q) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def run(detectors: int = 4, detector: str = "thesis", distance_m: float = 6.0, cases: int = 20, first_seed: int = 100,
        duration_s: float = 20.0, revisits: int = 5, plant_spread: float = 0.2, workers: int = 1,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    if detector not in SPECS:
        raise ValueError(f"--detector must be one of {', '.join(SPECS)}, got {detector!r}")
    if not 3 <= detectors <= 8:
        raise ValueError(f"--detectors must be 3..8 (a live job has 3 to 8 feet), got {detectors}")
    if not 1.0 <= distance_m <= 40.0 or cases < 1 or duration_s <= 0 or not 0 <= revisits <= 64:
        raise ValueError("bench live needs 1 <= --distance-m <= 40, --cases >= 1, --duration-s > 0, "
                         "0 <= --revisits <= 64")
    args = [(first_seed + i, detectors, detector, distance_m, duration_s, revisits, plant_spread) for i in range(cases)]
    rows = map_cases(run_case, args, workers, lambda k, r: progress(
        f"  case {k}/{cases}: seed {r['seed']} {r['live_feet']}/{r['feet']} feet live, "
        f"{r['cycles']} cycles, foot medians {[round(x, 3) if x else None for x in r['per_foot_median_s']]} s"))
    intervals = [x for r in rows for x in r["intervals_s"]]
    rev = [x for r in rows for x in r["revisit_s"]]
    all_live = sum(r["live_feet"] == r["feet"] for r in rows)
    n_rev = sum(len(r["revisit_s"]) for r in rows)
    found = sum(r["revisit_found"] for r in rows)
    per_foot = [float(np.median([r["per_foot_median_s"][k] for r in rows if r["per_foot_median_s"][k] is not None]))
                if any(r["per_foot_median_s"][k] is not None for r in rows) else None for k in range(detectors)]
    errs = [r["height_error_max_mm"] for r in rows if r.get("height_error_max_mm") is not None]
    seeds = [r["seed"] for r in rows]
    return {
        "detectors": detectors, "detector": detector, "distance_m": distance_m, "cases": cases,
        "seeds": f"{first_seed}..{first_seed + cases - 1}", "tuning_seeds": list(TUNING_SEEDS),
        "fresh_seeds": not set(seeds) & set(TUNING_SEEDS), "duration_s": duration_s, "plant_spread": plant_spread,
        "cycle_median_s": _pct(intervals, 50), "cycle_p95_s": _pct(intervals, 95),
        "cycle_max_s": max(intervals) if intervals else None, "refreshes": len(intervals),
        "per_foot_refresh_median_s": per_foot,
        "all_feet_live_rate": all_live / cases, "all_feet_live_ci95": list(clopper_pearson(all_live, cases)),
        "revisit_median_s": _pct(rev, 50), "revisit_p95_s": _pct(rev, 95), "revisits": n_rev,
        "revisit_found_rate": found / n_rev if n_rev else None,
        "revisit_found_ci95": list(clopper_pearson(found, n_rev)) if n_rev else None,
        "height_error_max_mm": max(errs) if errs else None,
        "height_error_median_mm": float(np.median(errs)) if errs else None,
        "targets": TARGETS.get(detector, {}),
        "per_case": [{k: v for k, v in r.items() if k != "intervals_s"} for r in rows],
    }
