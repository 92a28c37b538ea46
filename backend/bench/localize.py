"""``laseralign bench localize``: localization, alignment and measurement in the simulated world.

Each trial builds a world (reference rig, ``sim.world``) with one detector and runs the plan
``backend.plans.localize.localize`` on it through ``world_executor.run_plan``; figures are the
plan's own clock (simulated seconds, laser on to measured) and the simulator's truth.

* ``--prior grid``: the detector stands within 50 mm (uniform in a disc) of its planned point at
  ``distance_m``, bearing uniform in +-0.5 rad from the head's start; the transmitter pose is
  registered from three earlier points (each placed with the same tolerance, located with
  sigma 5 urad and 0.3 %) by ``backend.localization.pose.register_pose``; the search window is
  the placement tolerance plus 3 sigma of the predicted bearing.
* ``--prior none``: cold search of a quarter turn, bearing uniform inside it, distances up to
  40 m assumed; ``lower_bound_s`` is the quarter turn at the dwell-limited speed at 40 m.
* detectors: ``thesis`` (dwell 50 ms, latency 150 ms, jitter +-10 ms uniform, §6.2) and ``fast``
  (dwell 1 ms, latency 10 ms, jitter +-1 ms); 100 Hz readings, 0.01 mm noise; PSD yaw +-2 deg.
* Every tenth trial (at least two) has no detector at all: a "found" there is a false detection,
  as is a found point with the beam more than 2 mm off the PSD centre or the distance off by > 2 %.

Success: found, beam within 2 mm of the PSD centre (thesis RQ1) and distance within 2 %.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from backend.localization.geometry import dwell_limited_speed_rad_s, search_lower_bound_s, window_half_width_rad
from backend.localization.pose import register_pose
from backend.localization.steps import FAST_DETECTOR, THESIS_DETECTOR, DetectorSpec
from backend.plans.localize import LocalizeConfig, Prior, localize
from backend.plans.world_executor import run_plan
from sim.optics import Detector, LaserParams, spot_on_psd
from sim.world import Placement, World, make_world

PLACEMENT_TOL_MM = 50.0
CENTRE_DEADBAND_RAD = 4e-6  # best's default 12 urad is 0.48 mm at 40 m; centring needs < 1 count (5.17 urad)
SPECS = {"thesis": THESIS_DETECTOR, "fast": FAST_DETECTOR}


def detector_template(kind: str) -> Detector:
    s: DetectorSpec = SPECS[kind]
    return Detector(distance_m=10.0, bearing_rad=0.0, min_dwell_s=s.min_dwell_s, detection_latency_s=s.latency_s / 3,
                    communication_latency_s=2 * s.latency_s / 3, latency_jitter_s=s.jitter_s, jitter_kind="uniform",
                    reading_rate_hz=s.reading_rate_hz, noise_h_mm=s.noise_h_mm, noise_v_mm=s.noise_h_mm)


def controller_names() -> tuple[str | None, str | None, str | None, dict | None]:
    """(move, sweep, slow sweep, controllers): ``best`` for moves and sweeps, ``velocity`` for
    sweeps <= 0.015 rad/s (it holds 0.002-0.01 rad/s within +-10 %, but stick-slips above
    0.03 rad/s, where ``best`` tracks within 2 %); the bench's own servo until sim.control
    exports ``make_controller``."""
    try:
        from sim.control import CONTROLLER_NAMES, make_controller  # noqa: F401
    except ImportError:
        return None, None, None, {"dev_servo": DevServo}
    return "best", "best", ("velocity" if "velocity" in CONTROLLER_NAMES else None), None


class DevServo:
    """Stand-in until sim.control lands: position PD + breakaway pulse outside one encoder count;
    velocity mode feeds forward the near-static friction level (the Stribeck curve is flat
    below 1 rad/s at the motor) and the model gain, with a stiff P+I on the moving reference."""

    name = "dev_servo"

    def __init__(self, band_rad: float = 4e-6):
        self.band, self.prev, self.i, self.w = band_rad, None, 0.0, 0.0

    def reset(self, theta_rad):
        self.prev, self.i, self.w = theta_rad, 0.0, 0.0

    def update(self, inp):
        e = inp.theta_ref_rad - inp.theta_rad
        w = (inp.theta_rad - self.prev) / 0.002
        self.prev = inp.theta_rad
        if inp.mode == "velocity":
            self.i += e * 0.002
            v = 1.9 * math.copysign(1.0, inp.omega_ref_rad_s) + inp.omega_ref_rad_s / 1.2159 + 3000 * e + 5e4 * self.i
        else:
            self.i = 0.0
            v = 40.0 * e - 1.5 * w + (math.copysign(2.0, e) if abs(e) > self.band else 0.0)
        return max(-6.0, min(6.0, v))


def build_world(seed: int, kind: str, tx_x_mm=0.0, tx_y_mm=0.0, heading_rad=0.0) -> tuple[World, LocalizeConfig]:
    move_c, sweep_c, slow_c, controllers = controller_names()
    name = move_c or "dev_servo"
    world = make_world(seed=seed, controllers=controllers, controller=name, detector_template=detector_template(kind),
                       laser=LaserParams(heading_rad=heading_rad), tx_x_mm=tx_x_mm, tx_y_mm=tx_y_mm)
    world.tx.telemetry_on = True
    return world, LocalizeConfig(spec=SPECS[kind], move_controller=move_c, sweep_controller=sweep_c,
                                 slow_sweep_controller=slow_c,
                                 centre_gains={"deadband_rad": CENTRE_DEADBAND_RAD} if move_c == "best" else {})


def _disc(rng, radius):
    r, a = radius * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
    return r * math.cos(a), r * math.sin(a)


def registered_prior(rng, tx, target_mm, distance_m):
    """Pose registration from three earlier points around the target, as the job would do it."""
    pts, dist, bear = [], [], []
    for b in (-0.6, 0.0, 0.6):
        az = tx[2] + b
        plan = (tx[0] + 1000 * distance_m * math.cos(az), tx[1] + 1000 * distance_m * math.sin(az))
        ox, oy = _disc(rng, PLACEMENT_TOL_MM)
        dx, dy = plan[0] + ox - tx[0], plan[1] + oy - tx[1]
        pts.append(plan)
        dist.append(math.hypot(dx, dy) / 1000 * (1 + 0.003 * rng.standard_normal()))
        bear.append(math.atan2(dy, dx) - tx[2] + 5e-6 * rng.standard_normal())
    pose = register_pose(pts, dist, bear, sigma_distance_m=0.003 * distance_m, placement_sigma_mm=PLACEMENT_TOL_MM / 2)
    d, b, sb = pose.predict(*target_mm)
    return Prior(bearing_rad=b, distance_m=d, half_width_rad=window_half_width_rad(d, PLACEMENT_TOL_MM, sb))


def run_trial(args) -> dict:
    """One trial; plain dict so that it crosses process boundaries."""
    distance_m, prior_kind, kind, seed, absent = args
    rng = np.random.default_rng(seed)
    tx = (rng.uniform(-2000, 2000), rng.uniform(-2000, 2000), rng.uniform(-math.pi, math.pi))
    world, cfg = build_world(seed, kind, *tx)
    if prior_kind == "grid":
        bearing = rng.uniform(-0.5, 0.5)
    else:
        bearing = rng.uniform(0.03, math.pi / 2 - 0.03)
    az = tx[2] + bearing
    planned = (tx[0] + 1000 * distance_m * math.cos(az), tx[1] + 1000 * distance_m * math.sin(az))
    ox, oy = _disc(rng, PLACEMENT_TOL_MM) if prior_kind == "grid" else (0.0, 0.0)
    prior = registered_prior(rng, tx, planned, distance_m) if prior_kind == "grid" else Prior()
    if not absent:
        world.place_detector(Placement(planned[0] + ox, planned[1] + oy, yaw_rad=math.radians(rng.uniform(-2, 2))))
    res = run_plan(world, localize(prior, cfg))
    out = {"found": res.found, "absent": absent, "duration_s": res.duration_s, "reason": res.reason,
           "method": res.distance_method, "passes": res.passes, "centring": res.centring_iterations}
    if not absent:
        det = world.detector
        h_true, _, _ = spot_on_psd(world.tx.plant.theta_head_rad, replace(det), LaserParams())
        out["align_error_mm"] = abs(h_true) if not math.isnan(h_true) else math.inf
        out["distance_error_pct"] = 100 * abs(res.distance_m - det.distance_m) / det.distance_m
    return out


def _trial_args(distance_m, prior, detector, trials, seed):
    n_absent = max(2, trials // 10)
    return ([(distance_m, prior, detector, seed * 1_000_003 + i, False) for i in range(trials)]
            + [(distance_m, prior, detector, seed * 1_000_003 + trials + i, True) for i in range(n_absent)])


def run(distance_m: float = 40.0, prior: str = "grid", detector: str = "thesis", trials: int = 200, seed: int = 0,
        workers: int = 1, progress: Callable[[str], None] = lambda s: None) -> dict:
    if prior not in ("grid", "none") or detector not in SPECS:
        raise ValueError("prior must be grid|none and detector thesis|fast")
    args = _trial_args(distance_m, prior, detector, trials, seed)
    rows = []
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            for i, r in enumerate(pool.map(run_trial, args, chunksize=4)):
                rows.append(r)
                if (i + 1) % 20 == 0:
                    progress(f"  {i + 1}/{len(args)} trials")
    else:
        for i, a in enumerate(args):
            rows.append(run_trial(a))
            if (i + 1) % 20 == 0:
                progress(f"  {i + 1}/{len(args)} trials")
    present = [r for r in rows if not r["absent"]]
    ok = [r["found"] and r["align_error_mm"] <= 2.0 and r["distance_error_pct"] <= 2.0 for r in present]
    wrong = sum(r["found"] and not o for r, o in zip(present, ok, strict=True))
    false_absent = sum(r["found"] for r in rows if r["absent"])
    found = [r for r in present if r["found"]]
    t = np.array([r["duration_s"] for r in present])
    spec = SPECS[detector]
    if prior == "grid":
        w = window_half_width_rad(distance_m, PLACEMENT_TOL_MM)
        lower = 2 * w / float(dwell_limited_speed_rad_s(distance_m, spec.min_dwell_s, spec.width_mm))
    else:
        lower = search_lower_bound_s(math.pi / 2, 40.0, spec.min_dwell_s, spec.width_mm)

    def med(key):
        vals = [r[key] for r in found]
        return float(np.median(vals)) if vals else math.nan

    def p95(key):
        vals = [r[key] for r in found]
        return float(np.percentile(vals, 95)) if vals else math.nan

    return {
        "median_s": float(np.median(t)), "p95_s": float(np.percentile(t, 95)),
        "success_rate": float(np.mean(ok)), "false_detections": int(wrong + false_absent),
        "median_align_error_mm": med("align_error_mm"), "median_distance_error_pct": med("distance_error_pct"),
        "lower_bound_s": lower,
        "p95_align_error_mm": p95("align_error_mm"), "p95_distance_error_pct": p95("distance_error_pct"),
        "trials": trials, "absent_trials": len(rows) - trials, "distance_m": distance_m, "prior": prior,
        "detector": detector, "seed": seed, "controller": controller_names()[0] or "dev_servo",
        "encoder_step_urad": 5.17,
        "not_found_reasons": sorted({r["reason"] for r in present if not r["found"]}),
    }
