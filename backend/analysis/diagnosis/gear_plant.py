"""A second, independent log source for ``diagnose-benchmark --generator gear`` (issue 12): a
drive written apart from both the fitter (sim.kernel) and ``bench_plant``, with another plant
structure and another integrator, so that "the same on independent logs" is checked on logs
that neither the fitter's simulator nor the main benchmark generator made.

Structure: a motor with its electrical state (L di/dt = v - R i - K_e w_m) drives the head
through a **compliant gear** (a torsional spring and damper across the gear, resonance 150-300 Hz
at a random damping ratio 0.2-0.4; head share of the inertia 0.2-0.4 of the total, damping
shared in proportion): the fitter's model has a rigid gear. The head angle is read at the
output side. Integrator: fixed substeps of 0.1 ms (20 per 2 ms sample): the current by its
exact exponential over a substep at frozen speed, the mechanics by semi-implicit (symplectic)
Euler; no ODE solver, no ZOH matrices.

Effects, in this module's own forms: dry friction w / sqrt(w^2 + eps^2) at the motor shaft;
Stribeck with an exponential (not Gaussian) decay and its own viscous part; viscous and inertia
errors scale the damping and both inertias; backlash a dead band in the gear spring; a
soft-knee dead zone (softplus); a hard terminal-voltage limit; a delay in 0.1 ms substeps;
cogging with a third harmonic; a head encoder with floor quantization; a current sensor offset.
Sensor noise: white current noise and a 0.5 mA ADC step; white angle noise on continuous sensors.
``external_torque`` (a disturbance torque at two incommensurate frequencies, unrelated to angle,
speed or command) is outside the catalog on purpose.

No import of sim.* and none of bench_plant.
"""

from __future__ import annotations

import math

import numpy as np

DATASHEET = {"resistance_ohm": 2.6, "inductance_h": 3.4e-5, "torque_constant_nm_per_a": 1.96e-3,
             "back_emf_constant_v_s_per_rad": 1.96e-3, "inertia_kg_m2": 4.15e-8,
             "viscous_damping_nm_s_per_rad": 6.1e-7, "gear_ratio": 297.0, "supply_voltage_v": 6.0}
DT_S = 0.002
N_SUB = 20
EPS_W_RAD_S = 1.0  # regularisation of sign(w) at the motor shaft
ADC_A = 5e-4


def model_doc() -> dict:
    return {"kind": "dc_motor_gear", **DATASHEET}


def true_drive(rng: np.random.Generator, spread: float = 0.10) -> dict[str, float]:
    d = dict(DATASHEET)
    kt = float(rng.uniform(1 - spread, 1 + spread))
    d["torque_constant_nm_per_a"] *= kt
    d["back_emf_constant_v_s_per_rad"] *= kt
    for k in ("viscous_damping_nm_s_per_rad", "inertia_kg_m2", "resistance_ohm"):
        d[k] *= float(rng.uniform(1 - spread, 1 + spread))
    d["head_share"] = float(rng.uniform(0.2, 0.4))
    d["gear_hz"] = float(rng.uniform(150.0, 300.0))
    d["gear_zeta"] = float(rng.uniform(0.2, 0.4))
    return d


def draw_effect(name: str, rng: np.random.Generator, v_max: float) -> dict:
    """Parameters of one withheld effect in this module's parameterisation."""
    def logu(a, b):
        return float(np.exp(rng.uniform(np.log(a), np.log(b))))

    stall = DATASHEET["torque_constant_nm_per_a"] * v_max / DATASHEET["resistance_ohm"]
    table = {
        "coulomb_friction": lambda: {"level_nm": stall * logu(0.03, 0.15)},
        "stribeck_friction": lambda: {"kinetic_nm": stall * logu(0.02, 0.08), "breakaway_ratio": rng.uniform(2.0, 4.0),
                                      "decay_rad_s": logu(15.0, 80.0), "extra_viscous": rng.uniform(0.0, 0.3)},
        "viscous_mismatch": lambda: {"factor": rng.choice([rng.uniform(0.45, 0.7), rng.uniform(1.5, 2.3)])},
        "inertia_mismatch": lambda: {"factor": rng.choice([rng.uniform(0.45, 0.7), rng.uniform(1.5, 2.3)])},
        "backlash": lambda: {"band_head_rad": logu(4e-3, 2e-2)},
        "input_deadzone": lambda: {"band_v": logu(0.15, 0.6)},
        "input_saturation": lambda: {"limit_v": v_max * rng.uniform(0.5, 0.8)},
        "input_delay": lambda: {"substeps": int(rng.integers(25, 120))},
        "encoder_quantization": lambda: {"counts": int(rng.choice([64, 256, 720, 2048]))},
        "cogging_torque": lambda: {"torque_nm": stall * logu(0.04, 0.12), "per_rev": int(rng.integers(2, 15)),
                                   "phase": rng.uniform(0, 2 * math.pi), "third": rng.uniform(0.05, 0.2)},
        "current_sensor_offset": lambda: {"offset_a": rng.choice([-1.0, 1.0]) * rng.uniform(0.01, 0.05)},
        "external_torque": lambda: {"torque_nm": stall * rng.uniform(0.15, 0.3), "hz": (rng.uniform(5, 9),
                                                                                        rng.uniform(13, 21))},
    }
    if name not in table:
        raise ValueError(f"unknown effect {name!r}")
    return {k: (float(v) if isinstance(v, float | np.floating) else v) for k, v in table[name]().items()}


def excitation(rng: np.random.Generator, n: int, dt_s: float = DT_S) -> tuple[np.ndarray, str]:
    """Random binary levels, chirps, slow sines through zero (one always) and dwells."""
    v_max = float(rng.uniform(2.5, 5.0))
    out, used, k = [], [], 0
    while sum(len(p) for p in out) < n:
        kind = ("prbs", "slow_sine")[k] if k < 2 else str(rng.choice(["prbs", "chirp", "slow_sine", "dwell"]))
        m = int(rng.uniform(0.8, 1.6) / dt_s)
        t = np.arange(m) * dt_s
        if kind == "prbs":
            holds = rng.integers(10, 100, 64)
            lv = rng.choice([-1.0, 1.0], 64) * rng.uniform(0.3, 1.0, 64) * v_max
            seg = np.resize(np.repeat(lv, holds), m)
        elif kind == "chirp":
            f0, f1 = 0.5, float(rng.uniform(15.0, 30.0))
            seg = 0.7 * v_max * np.sin(2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / t[-1] * t**2))
        elif kind == "slow_sine":
            seg = float(rng.uniform(0.8, 1.8)) * np.sin(2 * np.pi * float(rng.uniform(0.4, 0.9)) * t)
        else:
            seg = np.zeros(m)
        out.append(seg)
        used.append(kind)
        k += 1
    return np.concatenate(out)[:n], "+".join(used)


def simulate(u: np.ndarray, drive: dict[str, float], effects: dict[str, dict], rng: np.random.Generator,
             dt_s: float = DT_S, current_noise_a: float = 0.003) -> dict[str, np.ndarray]:
    """Log (t_s, voltage_v, current_a, theta_rad) of the compliant-gear drive under commands ``u``."""
    R, L, kt, ke = (drive[k] for k in ("resistance_ohm", "inductance_h", "torque_constant_nm_per_a",
                                       "back_emf_constant_v_s_per_rad"))
    N = drive["gear_ratio"]
    jf = effects.get("inertia_mismatch", {}).get("factor", 1.0)
    bf = effects.get("viscous_mismatch", {}).get("factor", 1.0)
    s = drive["head_share"]
    j_m, j_h = drive["inertia_kg_m2"] * (1 - s) * jf, drive["inertia_kg_m2"] * s * jf  # both at the motor shaft
    b_m, b_h = drive["viscous_damping_nm_s_per_rad"] * (1 - s) * bf, drive["viscous_damping_nm_s_per_rad"] * s * bf
    k_g = j_h * (2 * math.pi * drive["gear_hz"]) ** 2
    c_g = 2 * drive["gear_zeta"] * math.sqrt(k_g * j_h * j_m / (j_h + j_m))
    half = 0.5 * effects["backlash"]["band_head_rad"] * N if "backlash" in effects else 0.0
    cf, st, cg, ext = (effects.get(k) for k in ("coulomb_friction", "stribeck_friction", "cogging_torque",
                                                 "external_torque"))
    dz = effects.get("input_deadzone", {}).get("band_v", 0.0)
    lim = effects.get("input_saturation", {}).get("limit_v", drive["supply_voltage_v"])
    delay = effects.get("input_delay", {}).get("substeps", 0)
    h = dt_s / N_SUB
    decay = math.exp(-h * R / L)

    def terminal(v):
        v = min(max(v, -lim), lim)
        if dz > 0:
            a = 0.05 * dz
            x = (abs(v) - dz) / a  # softplus, without overflow and without a cap (x > 30: softplus(x) = x)
            v = math.copysign(a * (x if x > 30.0 else math.log1p(math.exp(x))), v)
        return v

    v_sub = np.repeat([terminal(float(v)) for v in u], N_SUB)
    v_sub = np.concatenate([np.zeros(delay), v_sub])[:len(v_sub)]
    i = th_m = w_m = th_h = w_h = 0.0
    n = len(u)
    cur, head = np.empty(n), np.empty(n)
    for k in range(n):
        cur[k], head[k] = i, th_h / N
        for j in range(N_SUB):
            t = (k * N_SUB + j) * h
            i_ss = (v_sub[k * N_SUB + j] - ke * w_m) / R
            i = i_ss + (i - i_ss) * decay
            sgn = w_m / math.sqrt(w_m * w_m + EPS_W_RAD_S**2)
            tau_m = kt * i - b_m * w_m
            if cf:
                tau_m -= cf["level_nm"] * sgn
            if st:
                lvl = st["kinetic_nm"] * (1 + (st["breakaway_ratio"] - 1) * math.exp(-abs(w_m) / st["decay_rad_s"]))
                tau_m -= lvl * sgn + st["extra_viscous"] * b_m * w_m
            if cg:
                a = cg["per_rev"] * th_m + cg["phase"]
                tau_m -= cg["torque_nm"] * (math.sin(a) + cg["third"] * math.sin(3 * a))
            if ext:
                tau_m -= ext["torque_nm"] * 0.5 * (math.sin(2 * math.pi * ext["hz"][0] * t)
                                                   + math.sin(2 * math.pi * ext["hz"][1] * t + 1.0))
            d = th_m - th_h
            d_eff = d - half if d > half else (d + half if d < -half else 0.0)
            tau_g = k_g * d_eff + (c_g * (w_m - w_h) if d_eff != 0.0 else 0.0)
            w_m += h * (tau_m - tau_g) / j_m
            w_h += h * (tau_g - b_h * w_h) / j_h
            th_m += h * w_m
            th_h += h * w_h
    cur = np.round((cur + rng.normal(0.0, current_noise_a, n)
                    + effects.get("current_sensor_offset", {}).get("offset_a", 0.0)) / ADC_A) * ADC_A
    enc = effects.get("encoder_quantization")
    if enc:
        q = 2 * math.pi / enc["counts"]
        zero = float(rng.uniform(0, q))
        theta = np.floor((head + zero) / q) * q - zero
    else:
        theta = head + rng.normal(0.0, 3e-6, n)
    return {"t_s": np.arange(n) * dt_s, "voltage_v": np.asarray(u, float), "current_a": cur, "theta_rad": theta}
