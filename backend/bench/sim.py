"""``laseralign bench sim``: speed of the reference-rig simulator against python-control.

Workload: 10 s of the reference rig (sim/rig.py, every effect on) under a 500 Hz PI
position loop on a fixed step-and-ramp reference. Baseline, measured in the same run:
python-control's ``forced_response`` of the linear nominal model alone (sim/linear.py,
continuous, ZOH-exact) on the voltage sequence the closed loop produced. Both are timed as
the best of ``repeats`` calls after a warm-up call (numba compiles on first use).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import control as ct
import numpy as np

from sim.batch import run_pi_batch
from sim.linear import continuous_model
from sim.params import CONTROL_PERIOD_S, KI_V_PER_RAD_S, KP_V_PER_RAD
from sim.plant import Plant
from sim.rig import reference_rig


def bench_reference(seconds: float, dt_s: float = CONTROL_PERIOD_S) -> np.ndarray:
    """Steps of 0.5 rad, 50 mrad and 1 mrad, a reversal, then a slow ramp (stick-slip)."""
    t = np.arange(int(round(seconds / dt_s))) * dt_s
    ref = np.zeros_like(t)
    for t0, value in ((0.2, 0.5), (2.0, 0.55), (3.5, 0.551), (4.5, -0.4)):
        ref[t >= t0] = value
    ramp = t >= 6.5
    ref[ramp] = -0.4 + 0.02 * (t[ramp] - 6.5)
    return ref


def _best_time(fn: Callable[[], object], repeats: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run(seconds: float = 10.0, repeats: int = 5, batch_runs: int = 64,
        progress: Callable[[str], None] = lambda s: None) -> dict:
    rig = reference_rig()
    ref = bench_reference(seconds)
    n = ref.shape[0]

    def ours():
        return Plant(rig, seed=1).run_pi(ref, KP_V_PER_RAD, KI_V_PER_RAD_S)

    progress("compiling and timing the reference rig under PI ...")
    trace = ours()
    t_ours = _best_time(ours, repeats)
    progress(f"  ours: {t_ours * 1e3:.2f} ms for {seconds:g} s")

    sys_c = continuous_model()
    t_axis = np.arange(n) * CONTROL_PERIOD_S
    u = trace["voltage_v"]
    progress("timing python-control forced_response (linear nominal model) ...")
    t_base = _best_time(lambda: ct.forced_response(sys_c, t_axis, u), repeats)
    progress(f"  baseline: {t_base * 1e3:.2f} ms")

    rigs = [rig] * batch_runs
    seeds = list(range(batch_runs))
    progress(f"timing a batch of {batch_runs} runs ...")
    t_batch = _best_time(lambda: run_pi_batch(rigs, seeds, ref, KP_V_PER_RAD, KI_V_PER_RAD_S), max(1, repeats // 2))
    progress(f"  batch: {t_batch * 1e3:.1f} ms")

    rf = seconds / t_ours
    rf_base = seconds / t_base
    return {
        "realtime_factor": rf,
        "baseline_realtime_factor": rf_base,
        "ratio": rf / rf_base,
        "simulated_s": seconds,
        "wall_s": t_ours,
        "baseline_wall_s": t_base,
        "integrator": f"numba, exact ZOH linear part + implicit dry friction, {rig.substeps} substeps/2 ms",
        "effects": list(rig.effect_names),
        "batch_runs": batch_runs,
        "batch_realtime_factor": batch_runs * seconds / t_batch,
        "batch_speedup_vs_serial": (batch_runs * t_ours) / t_batch,
        "final_theta_error_rad": float(ref[-1] - trace["theta_rad"][-1]),
    }
