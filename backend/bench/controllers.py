"""``laseralign bench controllers``: the thesis's step-response tables on the reference rig.

For each controller and step (from rest at 0 rad) the metrics of sim/control/metrics.py are
computed on the *true* head angle (the beam; the encoder reads up to one 5.17 urad count
lower), next to the minimum-time bound of the nominal model (sim/control/bound.py). A Monte
Carlo over ``mc`` perturbed plants (sim/control/robustness.py) checks the ``best`` targets.
``best`` is run as deployed: the start-up identification (sim/control/identify.py) on its own
power-up of the rig first, its plant time reported separately; the Monte Carlo does the same per
plant. A PNG of the step responses (like the thesis's Fig 4.12 and 4.25) is written to ``png``.

The small-step table (issue 13, sim/control/small_steps.py) times 0.1 mrad-0.1 rad steps of
``best`` against the discrete-time (500 Hz ZOH) minimum-time bound of each plant, on the
reference rig and on ``small_plants`` perturbed plants; ``small_steps_twin`` does the same through
the firmware twin (sim/firmware.py: ``move_to``, the drive's commissioning identification).
The Monte Carlo runs on ``mc_seeds``, which should not be the tuning seeds
(robustness.TUNING_SEEDS); it reports each pass rate with a Wilson 95 % interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from sim.control import make_controller, min_time_bound_s, run_closed_loop, step_metrics
from sim.control.identify import identify_drive
from sim.control.lqi import THESIS_EQ_4_32_K, lqi_gains
from sim.control.pid import TABLE_4_2_ITAE
from sim.control.robustness import (
    TUNING_SEEDS,
    identify_plant,
    lqi_loop_margins,
    meets_targets,
    monte_carlo,
    monte_carlo_plants,
    pid_loop_margins,
)
from sim.control.small_steps import SLACK_S, SMALL_STEPS_RAD, small_step_table, twin_small_step_table
from sim.params import CONTROL_PERIOD_S
from sim.plant import Plant
from sim.rig import reference_rig

STEPS_RAD = (1e-3, 0.1, 1.0, math.pi)
BENCH_CONTROLLERS = ("pid_itae", "pid_itae_ff", "lqi", "lqi_ff", "best")
EXTRA_CONTROLLERS = ("pid_zn", "pid_optimal_itae")
THESIS_TABLES = {
    "table_4_6_with_compensator": {"overshoot_pct": 2.7687, "settling_s": 1.39, "rise_s": 0.1209,
                                   "sse_mm_per_m": 0.075},
    "table_4_6_without_compensator": {"overshoot_pct": 1.7908, "settling_s": 5.81, "rise_s": 0.1302,
                                      "sse_mm_per_m": 0.309},
    "table_6_2_pid": {"overshoot_pct": 2.77, "settling_s": 1.39, "rise_s": 0.12, "sse_mm_per_m": 0.075},
    "table_6_2_lqi": {"overshoot_pct": 0.19, "settling_s": 1.78, "rise_s": 0.18, "sse_mm_per_m": 0.075},
}
REPRODUCTION_STEP_RAD = 1.0


def _finite(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _clean(x):
    """JSON-safe copy: non-finite floats become None, recursively."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return _finite(x)


def _plot(traces: dict, png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = sorted({s for _, s in traces})
    names = sorted({c for c, _ in traces}, key=lambda c: (c != "best", c))
    fig, axes = plt.subplots(2, len(steps), figsize=(4.2 * len(steps), 6.5), squeeze=False)
    for j, step in enumerate(steps):
        for name in names:
            tr = traces.get((name, step))
            if tr is None:
                continue
            t = tr["t_s"]
            axes[0, j].plot(t, tr["theta_true_rad"] / step, label=name, lw=1.2)
            axes[1, j].plot(t, tr["voltage_v"], lw=0.8, label=name)
        axes[0, j].set_title(f"step {step:g} rad")
        axes[0, j].set_xlim(0, 2.0)
        axes[0, j].axhline(1.0, color="k", lw=0.5)
        axes[0, j].set_ylabel("theta / step")
        axes[1, j].set_xlim(0, 2.0)
        axes[1, j].set_ylabel("voltage [V]")
        axes[1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Reference rig step responses (cf. thesis Fig 4.12, 4.25)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


DEFAULT_MC_SEEDS = (101,)


def run(mc: int = 200, quick: bool = False, png: str | None = "bench-controllers.png", seed: int = 1,
        mc_seeds: tuple[int, ...] = DEFAULT_MC_SEEDS, small_plants: int = 20,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    rig = reference_rig()
    duration_s = 3.0 if quick else 8.0
    n = int(round(duration_s / CONTROL_PERIOD_S))
    names = BENCH_CONTROLLERS if quick else BENCH_CONTROLLERS + EXTRA_CONTROLLERS
    bounds = {s: min_time_bound_s(s) for s in STEPS_RAD}
    rows, traces = [], {}
    ident = identify_drive(Plant(rig, seed=seed + 500_000))
    for name in names:
        opts = {"model": ident} if name == "best" else {}
        for step in STEPS_RAD:
            tr = run_closed_loop(Plant(rig, seed=seed), make_controller(name, **opts), np.full(n, step))
            m = step_metrics(tr["t_s"], tr["theta_true_rad"], step, 0.0, tr["voltage_v"])
            row = {"controller": name, "step_rad": step, **m, "min_time_bound_s": bounds[step]}
            if name == "best":
                row["meets_targets"] = meets_targets(m, bounds[step])
            rows.append({k: _finite(v) for k, v in row.items()})
            traces[(name, step)] = tr
            progress(f"{name:>18} {step:8.4g} rad: settle(50urad) {m['settling_50urad_s']:.3f} s, "
                     f"overshoot {m['overshoot_pct']:.2f} %")
    result: dict = {"rig": "reference_rig", "duration_s": duration_s, "metrics_on": "true head angle",
                    "rows": rows}
    rep = {r["controller"]: r for r in rows if r["step_rad"] == REPRODUCTION_STEP_RAD}
    keys = ("overshoot_pct", "settling_s", "rise_s", "sse_mm_per_m")
    result["reproduction"] = {
        "step_rad": REPRODUCTION_STEP_RAD,
        "thesis": THESIS_TABLES,
        "sim": {c: {k: rep[c][k] for k in keys} for c in ("pid_itae_ff", "pid_itae", "lqi_ff", "lqi") if c in rep},
    }
    k, _, poles = lqi_gains()
    result["lqi_gains"] = {"dlqr_K": [float(v) for v in k], "thesis_eq_4_32_K": [float(v) for v in THESIS_EQ_4_32_K],
                           "closed_loop_pole_radius_max": float(np.max(np.abs(poles)))}
    result["identification"] = {
        "plant_time_s": ident.duration_s, "k_head_rad_s_per_v": ident.k_head_rad_s_per_v, "tau_s": ident.tau_s,
        "breakaway_pos_v": ident.breakaway_pos_v, "breakaway_neg_v": ident.breakaway_neg_v,
        "kinetic_v": ident.friction.kinetic_v,
        "stribeck_velocity_head_rad_s": ident.friction.stribeck_velocity_head_rad_s}
    result["margins"] = {"loop": "broken at the actuator (voltage), discrete 500 Hz",
                         "pid_itae": pid_loop_margins(TABLE_4_2_ITAE),
                         "pid_itae_no_current_filter": pid_loop_margins(TABLE_4_2_ITAE, current_filter_sos=False),
                         "lqi_ema_speed": lqi_loop_margins(k), "lqi_true_state": lqi_loop_margins(k, ema_alpha=None)}
    n_small = min(small_plants, 5) if quick else small_plants
    progress(f"small steps: best on the reference rig and {n_small} perturbed plants (seed {mc_seeds[0]}) ...")
    cases = [(rig, seed, ident)] + [(p.rig, p.seed, identify_plant(p))
                                    for p in monte_carlo_plants(n_small, seed=mc_seeds[0])]
    result["small_steps"] = {
        "criterion": f"settling into +-min(50 urad, 20 % of the step) <= discrete-time bound + {SLACK_S * 1e3:g} ms",
        "bound": "minimum time at 500 Hz ZOH, |V| <= 6 V, 3-state model (sim/control/bound.py)",
        "perturbed_seed": mc_seeds[0],
        "rows": [{k: _finite(v) for k, v in r.items()} for r in small_step_table(cases, SMALL_STEPS_RAD,
                                                                                  progress=progress)]}
    progress(f"small steps through the firmware twin (its commissioning identification): reference rig and "
             f"{n_small} perturbed plants (seed {mc_seeds[0]}) ...")
    twin_cases = [(rig, seed)] + [(p.rig, p.seed) for p in monte_carlo_plants(n_small, seed=mc_seeds[0])]
    result["small_steps_twin"] = {
        "criterion": result["small_steps"]["criterion"],
        "how": "move_to on sim.firmware.TransmitterTwin, which hands best the drive's commissioning identification",
        "perturbed_seed": mc_seeds[0],
        "rows": [{k: _finite(v) for k, v in r.items()} for r in twin_small_step_table(twin_cases, SMALL_STEPS_RAD,
                                                                                       progress=progress)]}
    if mc > 0:
        n_mc = min(mc, 20) if quick else mc
        if set(mc_seeds) & set(TUNING_SEEDS):
            progress(f"warning: Monte Carlo seeds {mc_seeds} include the tuning seeds {TUNING_SEEDS}")
        progress(f"Monte Carlo: best on {n_mc} plants x {len(mc_seeds)} seeds x {len(STEPS_RAD)} steps ...")
        result["monte_carlo"] = _clean(monte_carlo("best", STEPS_RAD, n_plants=n_mc, seed=tuple(mc_seeds),
                                                    identify=True, progress=progress))
    if png:
        _plot(traces, png)
        result["png"] = png
    return result


def _ms(v) -> str:
    return "-" if v is None else f"{1e3 * v:.1f}"


def text_summary(result: dict) -> str:
    """The step table, the small-step table and the Monte Carlo, for a person."""
    out = ["controller           step rad  overshoot %  settle(50urad) s  bound s"]
    for r in result["rows"]:
        t = r["settling_50urad_s"]
        out.append(f"{r['controller']:<18} {r['step_rad']:>10.4g} {r['overshoot_pct']:>12.2f} "
                   f"{'-' if t is None else f'{t:.3f}':>17} {r['min_time_bound_s']:>8.4f}")
    ss = result["small_steps"]
    out += ["", f"small steps of best: {ss['criterion']}",
            "step mrad  band urad  bound ms  settle ms  excess ms  meets  perturbed: meets  excess median/max ms"]
    for r in ss["rows"]:
        line = (f"{1e3 * r['step_rad']:>9.4g} {1e6 * r['band_rad']:>10.0f} {_ms(r['bound_s']):>9} "
                f"{_ms(r['settling_s']):>10} {_ms(r['excess_s']):>10} {str(r['meets']):>6}")
        if "perturbed_plants" in r:
            line += (f"  {r['perturbed_meets_rate']:>14.0%} of {r['perturbed_plants']}  "
                     f"{_ms(r['perturbed_excess_median_s'])}/{_ms(r['perturbed_excess_max_s'])}")
        out.append(line)
    tw = result.get("small_steps_twin")
    if tw:
        out += ["", "small steps through the firmware twin (reference rig first, then perturbed plants)",
                "step mrad  bound ms  settle ms (rig)  meets  excess median/max ms"]
        for r in tw["rows"]:
            out.append(f"{1e3 * r['step_rad']:>9.4g} {_ms(r['bound_s']):>9} {_ms(r['settling_s']):>16} "
                       f"{r['meets_rate']:>6.0%} of {r['plants']}  "
                       f"{_ms(r['excess_median_s'])}/{_ms(r['excess_max_s'])}")
    mc = result.get("monte_carlo")
    if mc:
        out += ["", f"Monte Carlo of best: {mc['n_plants']} plants, seeds {mc['seeds']} "
                    f"({'fresh: not' if mc['fresh'] else 'NOT fresh: includes'} the tuning seeds {mc['tuning_seeds']})"]
        for st in mc["steps"]:
            lo, hi = st["pass_rate_ci95"]
            out.append(f"  step {st['step_rad']:<8.4g} pass {100 * st['pass_rate']:5.1f} % "
                       f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)")
        lo, hi = mc["pass_rate_all_steps_ci95"]
        out.append(f"  all steps      pass {100 * mc['pass_rate_all_steps']:5.1f} % "
                   f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)")
    return "\n".join(out)
