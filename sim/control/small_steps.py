"""Small moves get the same care as big ones (issue 13, item 2): settle time of 0.1 mrad-0.1 rad
steps against the discrete-time minimum-time bound (500 Hz zero-order hold,
``bound.min_time_bound_discrete_s``) of the plant that is moved.

Settled means inside +-``settle_band_rad(step)`` from then on: the usual 50 urad band
(metrics.BAND_50URAD_RAD, +-2 mm at 40 m) but at most 20 % of the step, so a 0.1 mrad step has to
come within 20 urad (4 encoder counts), not merely cross half its way. The target is
settling <= bound + ``SLACK_S``. Each run lasts bound + slack + ``HOLD_S``, so a head that creeps
out of the band after the target time is caught (the settling time is the last exit).
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.bound import min_time_bound_discrete_s
from sim.control.loop import run_closed_loop
from sim.control.metrics import BAND_50URAD_RAD, step_metrics
from sim.control.registry import make_controller
from sim.effects import Rig
from sim.params import CONTROL_PERIOD_S
from sim.plant import Plant

SMALL_STEPS_RAD = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 0.1)
SLACK_S = 0.020
HOLD_S = 0.3
BAND_FRACTION = 0.2


def settle_band_rad(step_rad: float) -> float:
    return min(BAND_50URAD_RAD, BAND_FRACTION * abs(step_rad))


def small_step(rig: Rig, seed: int, step_rad: float, controller_name: str = "best", bound_s: float | None = None,
               **options) -> dict:
    """One step from rest at 0 on a fresh Plant(rig, seed): settling into the band, the bound of
    this rig's drive, and whether settling <= bound + SLACK_S."""
    b = min_time_bound_discrete_s(step_rad, rig.drive) if bound_s is None else bound_s
    n = int(round((b + SLACK_S + HOLD_S) / CONTROL_PERIOD_S))
    tr = run_closed_loop(Plant(rig, seed=seed), make_controller(controller_name, **options), np.full(n, step_rad))
    band = settle_band_rad(step_rad)
    m = step_metrics(tr["t_s"], tr["theta_true_rad"], step_rad, 0.0, tr["voltage_v"], band_abs_rad=band)
    settle = m["settling_50urad_s"]  # settling into ``band`` (the metric's absolute band)
    return {"step_rad": step_rad, "band_rad": band, "settling_s": settle, "bound_s": b,
            "settling_over_bound": settle / b if math.isfinite(settle) else math.inf,
            "excess_s": settle - b if math.isfinite(settle) else math.inf,
            "overshoot_pct": m["overshoot_pct"],
            "final_error_rad": float(step_rad - tr["theta_true_rad"][-1]),
            "meets": bool(math.isfinite(settle) and settle <= b + SLACK_S + 1e-9)}


def small_step_table(cases, steps_rad=SMALL_STEPS_RAD, controller_name: str = "best",
                     progress=lambda s: None) -> list[dict]:
    """Per step: the nominal case (the first) and the spread over the others (perturbed plants).
    ``cases`` is a list of (rig, seed, model) with model the plant's start-up identification (or
    None); each case's bound is its own drive's."""
    rows = []
    for step in steps_rad:
        runs = []
        for rig, seed, model in cases:
            opts = {"model": model} if model is not None else {}
            runs.append(small_step(rig, seed, step, controller_name, **opts))
        nominal, spread = runs[0], runs[1:]
        row = {"step_rad": step, "band_rad": nominal["band_rad"], "bound_s": nominal["bound_s"],
               "settling_s": nominal["settling_s"], "excess_s": nominal["excess_s"],
               "settling_over_bound": nominal["settling_over_bound"], "meets": nominal["meets"],
               "overshoot_pct": nominal["overshoot_pct"]}
        if spread:
            ex = np.array([r["excess_s"] for r in spread])
            row.update({"perturbed_plants": len(spread),
                        "perturbed_meets_rate": float(np.mean([r["meets"] for r in spread])),
                        "perturbed_excess_median_s": float(np.median(ex)),
                        "perturbed_excess_max_s": float(ex.max()),
                        "perturbed_overshoot_pct_max": float(max(r["overshoot_pct"] for r in spread))})
        rows.append(row)
        progress(f"  small step {step:g} rad: settle {nominal['settling_s'] * 1e3:.1f} ms, bound "
                 f"{nominal['bound_s'] * 1e3:.1f} ms" + (f", perturbed meet {row['perturbed_meets_rate']:.0%}"
                                                         if spread else ""))
    return rows


def twin_small_step(rig: Rig, seed: int, step_rad: float, bound_s: float | None = None) -> dict:
    """The same step through the transmitter's firmware twin (sim/firmware.py): ``move_to`` on a
    twin that holds its drive's commissioning identification (``commissioning_model``) and hands it
    to ``best``, as the served simulator and the emulator run it. Settling on the true head angle."""
    from sim.firmware import TransmitterTwin

    b = min_time_bound_discrete_s(step_rad, rig.drive) if bound_s is None else bound_s
    n = int(round((b + SLACK_S + HOLD_S) / CONTROL_PERIOD_S))
    plant = Plant(rig, seed=seed)
    twin = TransmitterTwin(plant=plant, controllers={"best": lambda **g: make_controller("best", **g)},
                           controller_name="best")
    twin.move_to(step_rad)
    t, th, v = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        t[k], th[k] = plant.t_s, plant.theta_head_rad
        twin.tick()
        v[k] = twin._voltage_v
    band = settle_band_rad(step_rad)
    m = step_metrics(t - t[0], th, step_rad, 0.0, v, band_abs_rad=band)
    settle = m["settling_50urad_s"]
    return {"step_rad": step_rad, "band_rad": band, "settling_s": settle, "bound_s": b,
            "excess_s": settle - b if math.isfinite(settle) else math.inf, "overshoot_pct": m["overshoot_pct"],
            "meets": bool(math.isfinite(settle) and settle <= b + SLACK_S + 1e-9)}


def twin_small_step_table(rigs_seeds, steps_rad=SMALL_STEPS_RAD, progress=lambda s: None) -> list[dict]:
    """Per step over (rig, seed) cases (the first: the reference rig): meets rate, excess median/max."""
    rows = []
    for step in steps_rad:
        runs = [twin_small_step(rig, seed, step) for rig, seed in rigs_seeds]
        ex = np.array([r["excess_s"] for r in runs])
        rows.append({"step_rad": step, "bound_s": runs[0]["bound_s"], "settling_s": runs[0]["settling_s"],
                     "meets": runs[0]["meets"], "plants": len(runs),
                     "meets_rate": float(np.mean([r["meets"] for r in runs])),
                     "excess_median_s": float(np.median(ex)), "excess_max_s": float(ex.max()),
                     "overshoot_pct_max": float(max(r["overshoot_pct"] for r in runs))})
        progress(f"  twin step {step:g} rad: meets {rows[-1]['meets_rate']:.0%} of {len(runs)}, "
                 f"excess max {1e3 * rows[-1]['excess_max_s']:.0f} ms")
    return rows
