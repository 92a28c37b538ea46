"""``laseralign bench feasibility``: the fast feasibility model (backend/localization/feasibility.py)
against the full simulation (the plan on the simulated world, backend/bench/localize.py) on every
cell of the map the simulator can run: the map's 7 distances x both priors at the two detectors
the simulated bench defines (thesis: dwell 50 ms, latency 150 ms, jitter 10 ms; fast: 1 ms, 10 ms,
1 ms). Other (dwell, latency, jitter) cells have no simulated detector to compare with.

Per cell: the simulation's median and mean time over ``trials`` (grid prior) or ``cold_trials``
(cold search, whose time spreads uniformly with the bearing) seeded trials (detector present)
and its success rate, against the model's (``model_trials`` draws). The deviation of a cell is
model / simulation of the mean time (the median of a two-group cell, where the fast pass sees
the detector about half the time, jumps between the groups and is reported beside it). Cells
where the simulation did not succeed in every trial are listed and left out of the time ratios.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from backend.bench.localize import run_trial
from backend.localization.feasibility import DISTANCES_M, SIM_DETECTOR_CELLS, MapSettings, simulate_cell


def _sim_cell(distance_m: float, prior: str, detector: str, trials: int, seed: int) -> dict:
    rows = [run_trial((distance_m, prior, detector, seed * 1_000_003 + i, False)) for i in range(trials)]
    ok = [r["found"] and r["align_error_mm"] <= 2.0 and r["distance_error_pct"] <= 2.0 for r in rows]
    t = np.array([r["duration_s"] for r in rows])
    return {"median_s": float(np.median(t)), "mean_s": float(np.mean(t)), "success_rate": float(np.mean(ok))}


def run(trials: int = 5, cold_trials: int = 16, seed: int = 5, model_trials: int = 2000, distances_m=DISTANCES_M,
        priors=("grid", "none"), detectors=("thesis", "fast"),
        progress: Callable[[str], None] = lambda s: None) -> dict:
    settings = MapSettings(trials=model_trials)
    rows = []
    for det in detectors:
        dwell, latency, jitter = SIM_DETECTOR_CELLS[det]
        for prior in priors:
            for d in distances_m:
                sim = _sim_cell(d, prior, det, trials if prior == "grid" else cold_trials, seed)
                model = simulate_cell(d, dwell, latency, jitter, prior, settings)["ours"]
                row = {"detector": det, "prior": prior, "distance_m": d,
                       "sim_median_s": sim["median_s"], "sim_mean_s": sim["mean_s"],
                       "sim_success_rate": sim["success_rate"],
                       "model_median_s": model["median_s"], "model_mean_s": model["mean_s"],
                       "model_success_rate": model["success_rate"],
                       "ratio_mean": model["mean_s"] / sim["mean_s"],
                       "ratio_median": model["median_s"] / sim["median_s"]}
                rows.append(row)
                progress(f"  {det:>6} {prior:>4} {d:5.1f} m: sim mean {sim['mean_s']:.2f} s (success "
                         f"{sim['success_rate']:.0%}), model {model['mean_s']:.2f} s, ratio {row['ratio_mean']:.2f}")
    timed = [r for r in rows if r["sim_success_rate"] == 1.0]

    def worst(key):
        if not timed:
            return None
        r = max(timed, key=lambda r: abs(math.log(r[key])))
        return {k: r[k] for k in ("detector", "prior", "distance_m", key)}

    return {"cells": len(rows), "trials_per_cell": {"grid": trials, "none": cold_trials}, "seed": seed,
            "model_trials": model_trials,
            "rows": rows, "largest_deviation_mean": worst("ratio_mean"),
            "largest_deviation_median": worst("ratio_median"),
            "sim_failures": [{k: r[k] for k in ("detector", "prior", "distance_m", "sim_success_rate")}
                             for r in rows if r["sim_success_rate"] < 1.0],
            "success_disagreements": [{k: r[k] for k in ("detector", "prior", "distance_m", "sim_success_rate",
                                                         "model_success_rate")}
                                      for r in rows if abs(r["sim_success_rate"] - r["model_success_rate"]) > 0.5]}
