"""Robustness report: margins of the linear loops and a Monte Carlo over plant spread.

Monte Carlo plants (ours; the thesis gives no tolerances): the reference rig (sim/rig.py) with
R_a, K_T (= K_omega), J and b each scaled by an independent U(1 - s, 1 + s) and the friction's
breakaway, kinetic level and Stribeck velocity each by another U(1 - s, 1 + s), s = 0.2 by
default, every plant with its own noise seed. Draws come from numpy's default_rng(seed): the
same seed gives the same plants. The controllers keep using the *nominal* model and the
thesis's friction estimates, so the spread is model error they must tolerate.

The pass criterion of the issue is judged against each plant's own physical limit: its
minimum-time bound (the analytic bang-bang bound of its reduced model, sim/control/bound.py,
times the nominal ratio of the 3-state LP bound to it, which is 1.000-1.006 over 1 mrad-pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from sim.control.bound import bang_bang_reduced, min_time_bound_s
from sim.control.identify import DriveIdentification, identify_drive
from sim.control.loop import run_closed_loop
from sim.control.metrics import step_metrics
from sim.control.registry import make_controller
from sim.effects import Rig, StribeckFriction
from sim.linear import discrete_model
from sim.params import CONTROL_PERIOD_S, NOMINAL, DriveParams
from sim.plant import Plant
from sim.rig import reference_rig

TARGET_TIME_FACTOR = 1.3
TARGET_TIME_SLACK_S = 0.05
TARGET_OVERSHOOT_PCT = 0.5
TARGET_SSE_MM_PER_M = 0.025
# Monte Carlo seeds whose plants were looked at while the ``best`` controller was designed and tuned
# (docs/controllers.md): seed 0 (the first 200 plants; 12 and 40 of them for the 2026-12 landing
# law). Figures are reported on other seeds.
TUNING_SEEDS = (0,)
WILSON_Z_95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = WILSON_Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (default 95 %): centre
    (k + z^2/2)/(n + z^2), half-width z sqrt(k(n - k)/n + z^2/4)/(n + z^2). Unlike the normal
    approximation it stays inside [0, 1] and is not zero-width at k = 0 or k = n."""
    if n <= 0:
        raise ValueError(f"need n >= 1 trials, got {n}")
    if not 0 <= k <= n:
        raise ValueError(f"successes k = {k} outside 0..{n}")
    z2 = z * z
    centre = (k + 0.5 * z2) / (n + z2)
    half = z * math.sqrt(k * (n - k) / n + 0.25 * z2) / (n + z2)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class McPlant:
    rig: Rig
    seed: int
    scales: dict


def monte_carlo_plants(n: int, seed: int = 0, spread: float = 0.2) -> list[McPlant]:
    rng = np.random.default_rng(seed)
    base = reference_rig()
    fr0 = base.effect("stribeck_friction")
    plants = []
    for k in range(n):
        s = rng.uniform(1.0 - spread, 1.0 + spread, size=7)
        drive = NOMINAL.with_changes(
            resistance_ohm=NOMINAL.resistance_ohm * s[0],
            torque_constant_nm_per_a=NOMINAL.torque_constant_nm_per_a * s[1],
            back_emf_constant_v_s_per_rad=NOMINAL.back_emf_constant_v_s_per_rad * s[1],
            inertia_kg_m2=NOMINAL.inertia_kg_m2 * s[2],
            viscous_damping_nm_s_per_rad=NOMINAL.viscous_damping_nm_s_per_rad * s[3],
        )
        fr = StribeckFriction(static_nm=fr0.static_nm * s[4], coulomb_nm=fr0.coulomb_nm * s[5],
                              stribeck_velocity_rad_s=fr0.stribeck_velocity_rad_s * s[6])
        rig = reference_rig(drive).with_effects(fr)
        names = ("R", "K_T", "J", "b", "breakaway", "kinetic", "stribeck_velocity")
        plants.append(McPlant(rig=rig, seed=10_000 + seed * 1000 + k,
                              scales={nm: float(v) for nm, v in zip(names, s, strict=True)}))
    return plants


def plant_bound_s(step_rad: float, drive: DriveParams, nominal_ratio: float) -> float:
    return sum(bang_bang_reduced(step_rad, drive)) * nominal_ratio


def meets_targets(m: dict, bound_s: float) -> bool:
    limit = max(TARGET_TIME_FACTOR * bound_s, bound_s + TARGET_TIME_SLACK_S)
    t = m["settling_50urad_s"]
    return (math.isfinite(t) and t <= limit and m["overshoot_pct"] <= TARGET_OVERSHOOT_PCT
            and m["sse_mm_per_m"] <= TARGET_SSE_MM_PER_M)


def step_duration_s(step_rad: float) -> float:
    """Long enough to settle and keep the 0.5 s steady-state window after the time target."""
    return max(TARGET_TIME_FACTOR * min_time_bound_s(step_rad), 0.1) + 0.7


def run_step(rig: Rig, seed: int, controller_name: str, step_rad: float, duration_s: float,
             theta0_rad: float = 0.0, **options) -> tuple[dict, dict]:
    n = int(round(duration_s / CONTROL_PERIOD_S))
    plant = Plant(rig, seed=seed, theta0_head_rad=theta0_rad)
    tr = run_closed_loop(plant, make_controller(controller_name, **options), np.full(n, theta0_rad + step_rad))
    m = step_metrics(tr["t_s"], tr["theta_true_rad"], theta0_rad + step_rad, theta0_rad, tr["voltage_v"])
    return m, tr


def identify_plant(p: McPlant) -> DriveIdentification:
    """The start-up experiment (sim/control/identify.py) on its own power-up of this plant."""
    return identify_drive(Plant(p.rig, seed=p.seed + 500_000))


def monte_carlo(controller_name: str, steps_rad, n_plants: int = 200, seed: int | tuple[int, ...] = 0,
                spread: float = 0.2, identify: bool = False, progress=lambda s: None, **options) -> dict:
    """Run every plant on every step; returns per-step pass rates with their Wilson 95 % intervals
    and the worst cases. ``seed`` may be several seeds: ``n_plants`` plants of each, pooled. With
    ``identify`` each plant is first identified at power-up and the controller gets the result as
    ``model=``; the experiment's plant time is reported in ``identification_s``."""
    seeds = (seed,) if isinstance(seed, int) else tuple(seed)
    plants = [p for sd in seeds for p in monte_carlo_plants(n_plants, sd, spread)]
    n_plants = len(plants)
    out = {"controller": controller_name, "n_plants": n_plants, "seeds": list(seeds),
           "tuning_seeds": list(TUNING_SEEDS), "fresh": not set(seeds) & set(TUNING_SEEDS),
           "spread": spread, "identify": identify, "steps": []}
    models = [identify_plant(p) for p in plants] if identify else [None] * n_plants
    if identify:
        dur = np.array([m.duration_s for m in models])
        out["identification_s"] = {"median": float(np.median(dur)), "max": float(dur.max())}
    all_pass = np.ones(n_plants, dtype=bool)
    for step in steps_rad:
        nominal_ratio = min_time_bound_s(step) / sum(bang_bang_reduced(step))
        dur = step_duration_s(step)
        rows = []
        for k, p in enumerate(plants):
            opts = dict(options, model=models[k]) if identify else options
            m, _ = run_step(p.rig, p.seed, controller_name, step, dur, **opts)
            b = plant_bound_s(step, p.rig.drive, nominal_ratio)
            ok = meets_targets(m, b)
            all_pass[k] &= ok
            rows.append((ok, m["settling_50urad_s"] / b if math.isfinite(m["settling_50urad_s"]) else math.inf,
                         m["overshoot_pct"], m["sse_mm_per_m"]))
        passed = np.array([r[0] for r in rows])
        ratio = np.array([r[1] for r in rows])
        ratio = np.where(np.isfinite(ratio), ratio, 1e9)  # never settled: counted as 1e9 x bound
        out["steps"].append({
            "step_rad": float(step),
            "pass_rate": float(passed.mean()),
            "pass_count": int(passed.sum()),
            "pass_rate_ci95": list(wilson_interval(int(passed.sum()), n_plants)),
            "settling_over_bound_median": float(np.median(ratio)),
            "settling_over_bound_p95": float(np.percentile(ratio, 95)),
            "overshoot_pct_max": float(max(r[2] for r in rows)),
            "sse_mm_per_m_max": float(max(r[3] for r in rows)),
        })
        progress(f"  {controller_name} step {step:g} rad: pass {passed.mean() * 100:.1f} %")
    out["pass_rate_all_steps"] = float(all_pass.mean())
    out["pass_count_all_steps"] = int(all_pass.sum())
    out["pass_rate_all_steps_ci95"] = list(wilson_interval(int(all_pass.sum()), n_plants))
    return out


def loop_margins(loop) -> dict:
    """Gain and phase margins of a loop transfer function L (continuous or discrete), negative
    feedback 1 + L, from *all* crossings (``control.stability_margins(returnall=True)``).

    * ``gain_margin_db``: the smallest factor > 1 by which the loop gain may grow before a
      phase crossover (angle L = -180 deg) reaches -1, in dB, with its frequency; inf if none;
    * ``gain_reduction_margin_db``: for a conditionally stable loop (|L| > 1 at a phase crossover,
      e.g. a double integrator under PID), the factor < 1 by which the gain may *fall*, in dB
      (negative); None if the loop has none. ``control.margin`` alone returns whichever crossing
      is nearest, which is why the previous report mixed the two;
    * ``phase_margin_deg``: the smallest 180 + angle L over the gain crossovers (|L| = 1), with
      its frequency;
    * ``closed_loop_stable``: roots of 1 + L inside the stability region (discrete: |z| < 1 + 1e-6,
      with the largest radius reported).
    Frequencies in rad/s (for a discrete loop, up to the Nyquist frequency pi/T_s)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, wpc, wgc, _ws = ct.stability_margins(loop, returnall=True)
        num, den = (np.atleast_1d(np.squeeze(v)) for v in ct.tfdata(ct.tf(loop)))
        n = max(len(num), len(den))
        cl_poles = np.roots(np.pad(den, (n - len(den), 0)) + np.pad(num, (n - len(num), 0)))
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (gm, pm, wpc, wgc))
    ok = np.isfinite(gm) & (gm > 0)
    up = ok & (gm > 1.0)
    down = ok & (gm < 1.0)
    out: dict = {"gain_margin_db": math.inf, "gain_margin_rad_s": None, "gain_reduction_margin_db": None,
                 "gain_reduction_margin_rad_s": None, "phase_margin_deg": math.inf, "phase_crossover_rad_s": None}
    if up.any():
        j = int(np.argmin(np.where(up, gm, np.inf)))
        out["gain_margin_db"], out["gain_margin_rad_s"] = float(20 * np.log10(gm[j])), float(wpc[j])
    if down.any():
        j = int(np.argmax(np.where(down, gm, -np.inf)))
        out["gain_reduction_margin_db"] = float(20 * np.log10(gm[j]))
        out["gain_reduction_margin_rad_s"] = float(wpc[j])
    pm_ok = np.isfinite(pm)
    if pm_ok.any():
        j = int(np.argmin(np.where(pm_ok, np.abs(pm), np.inf)))
        out["phase_margin_deg"], out["phase_crossover_rad_s"] = float(pm[j]), float(wgc[j])
    # roots of den + num: a pole pair at z = 1 that cancels exactly comes out within ~1e-7 of it
    if ct.isdtime(loop, strict=True):
        r = float(np.max(np.abs(cl_poles)))
        out["closed_loop_pole_radius_max"] = r
        out["closed_loop_stable"] = bool(r < 1.0 + 1e-6)
    else:
        out["closed_loop_stable"] = bool(np.all(np.real(cl_poles) < 1e-9))
    return out


def pid_loop_transfer(gains, drive: DriveParams = NOMINAL, current_filter_sos=None):
    """Loop of the cascade PID (sim/control/pid.py) broken at the actuator (the voltage u).

    The controller computes u = C_in (C_out (r - theta) - F i) from the samples of the discrete
    plant (ZOH, sim/linear.py): C_out = THETA_P + THETA_I T_s/(z - 1) (the sum used at sample k
    holds e up to k-1) + THETA_D (z - 1)/z (per-sample difference), C_in = I_P + I_I T_s/(z - 1),
    F the current filter (Chebyshev II, if the controller uses it). Cut at u and set r = 0:
    L(z) = C_in (C_out P_theta + F P_i), the transfer from the injected u to -u."""
    from scipy import signal

    from sim.control.filters import cheby2_sos

    sysd = discrete_model(drive)
    ts = CONTROL_PERIOD_S
    p_i = ct.ss2tf(sysd[0, 0])
    p_th = ct.ss2tf(sysd[1, 0])
    z = ct.tf([1.0, 0.0], [1.0], ts)
    c_outer = gains.theta_p + gains.theta_i * ts / (z - 1) + gains.theta_d * (z - 1) / z
    c_inner = gains.i_p + (gains.i_i * ts / (z - 1) if gains.i_i else 0)
    f = 1
    if current_filter_sos is not False:
        sos = cheby2_sos() if current_filter_sos is None else current_filter_sos
        num, den = signal.sos2tf(sos)
        f = ct.tf(num, den, ts)
    return ct.minreal(c_inner * (c_outer * p_th + f * p_i), verbose=False)


def pid_loop_margins(gains, drive: DriveParams = NOMINAL, current_filter_sos=None) -> dict:
    """``loop_margins`` of ``pid_loop_transfer``."""
    return loop_margins(pid_loop_transfer(gains, drive, current_filter_sos))


def lqi_loop_transfer(k: np.ndarray, drive: DriveParams = NOMINAL, ema_alpha: float | None = 0.5):
    """Loop of the LQI (sim/control/lqi.py) broken at the actuator.

    u = K_th e - K_w w_hat - K_int x_i - K_c i with e = -theta (r = 0), x_i = T_s/(z - 1) e (the sum
    used at sample k holds e up to k-1) and w_hat the EMA speed of eq 4.33,
    H(z) = (1 - alpha)/T_s (z - 1)/(z - alpha) theta (ema_alpha None: the true speed state).
    L(z) = (K_th - K_int T_s/(z - 1) + K_w H) P_theta + K_c P_i."""
    sysd = discrete_model(drive)
    ts = CONTROL_PERIOD_S
    k_c, k_th, k_w, k_int = (float(v) for v in np.ravel(k))
    z = ct.tf([1.0, 0.0], [1.0], ts)
    p_i = ct.ss2tf(sysd[0, 0])
    p_th = ct.ss2tf(sysd[1, 0])
    if ema_alpha is None:
        from sim.control.lqi import augmented_model

        a, b = augmented_model(drive)
        return ct.ss2tf(ct.ss(a, b, np.atleast_2d(k), 0, ts))
    speed = k_w * (1.0 - ema_alpha) / ts * (z - 1) / (z - ema_alpha) * p_th
    return ct.minreal((k_th - k_int * ts / (z - 1)) * p_th + speed + k_c * p_i, verbose=False)


def lqi_loop_margins(k: np.ndarray, drive: DriveParams = NOMINAL, ema_alpha: float | None = 0.5) -> dict:
    """``loop_margins`` of ``lqi_loop_transfer``."""
    return loop_margins(lqi_loop_transfer(k, drive, ema_alpha))
