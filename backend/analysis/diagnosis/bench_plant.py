"""An independent DC-motor-and-gear plant for ``diagnose-benchmark`` (issue 12): the benchmark
must not be an inverse crime, so its logs come from code that shares nothing with the fitter.

* Its own datasheet (``DATASHEET``, the model file the diagnosis is given) and a true drive off
  it by a random +-10 % in R, K_T = K_e, J and b.
* Another integrator: ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-7) per sample interval on
  the mechanical state, the current quasi-static (L/R ~ 13 us is 150 times shorter than a
  sample: i = (V - K_e w) / R), instead of the fitter's 8-substep exact discretisation.
* Effect parameterisations the fitter does not share: smooth friction (tanh, no stick state),
  a Lorentzian Stribeck curve with its own viscous part, backlash as two inertias with a stiff
  damped contact spring across the gap (a random load share), a soft-knee saturation, a delay
  that is not a multiple of any substep, two-harmonic cogging, a rounding encoder with a random
  zero, at the head or at the motor. ``gravity_load`` (a torque T sin(head angle) on the head) is
  outside the catalog on purpose: a gap that no catalog effect explains.
* Coloured sensor noise: AR(1) current noise, AR(1) angle noise on continuous sensors.

No import of sim.plant, sim.kernel, sim.effects or sim.params.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

DATASHEET = {"resistance_ohm": 2.6, "inductance_h": 3.4e-5, "torque_constant_nm_per_a": 1.96e-3,
             "back_emf_constant_v_s_per_rad": 1.96e-3, "inertia_kg_m2": 4.15e-8,
             "viscous_damping_nm_s_per_rad": 6.1e-7, "gear_ratio": 297.0, "supply_voltage_v": 6.0}
SMOOTH_W_RAD_S = 0.3  # tanh width of dry friction at the motor shaft
DT_S = 0.002
KINDS = ("steps", "ramp", "multisine", "rest", "steps")


def model_doc() -> dict:
    return {"kind": "dc_motor_gear", **DATASHEET}


def true_drive(rng: np.random.Generator, spread: float = 0.10) -> dict[str, float]:
    d = dict(DATASHEET)
    for k in ("resistance_ohm", "inertia_kg_m2", "viscous_damping_nm_s_per_rad"):
        d[k] *= float(rng.uniform(1 - spread, 1 + spread))
    kt = float(rng.uniform(1 - spread, 1 + spread))
    d["torque_constant_nm_per_a"] *= kt
    d["back_emf_constant_v_s_per_rad"] *= kt
    return d


def draw_effect(name: str, rng: np.random.Generator, v_max: float) -> dict:
    """Parameters of one withheld effect, in this module's own parameterisation."""
    lu = lambda a, b: float(math.exp(rng.uniform(math.log(a), math.log(b))))  # noqa: E731
    if name == "coulomb_friction":
        return {"torque_nm": lu(1e-4, 6e-4)}
    if name == "stribeck_friction":
        fc = lu(5e-5, 3e-4)
        return {"coulomb_nm": fc, "static_nm": fc * rng.uniform(2.5, 5.0), "velocity_rad_s": lu(20.0, 120.0),
                "viscous_nm_s_per_rad": float(rng.uniform(0.0, 2e-7))}
    if name in ("viscous_mismatch", "inertia_mismatch"):
        return {"scale": float(rng.uniform(1.4, 2.2) if rng.random() < 0.5 else rng.uniform(0.45, 0.72))}
    if name == "backlash":
        return {"width_head_rad": lu(5e-3, 2e-2), "load_share": float(rng.uniform(0.2, 0.45))}
    if name == "input_deadzone":
        return {"voltage_v": lu(0.15, 0.6)}
    if name == "input_saturation":
        return {"limit_v": v_max * float(rng.uniform(0.5, 0.8))}
    if name == "input_delay":
        return {"delay_s": lu(0.0025, 0.012)}
    if name == "encoder_quantization":
        return {"counts_per_rev": int(rng.choice([24, 100, 360, 500, 1000])), "location": "head"}
    if name == "cogging_torque":
        return {"amplitude_nm": lu(1.5e-4, 5e-4), "periods_per_rev": int(rng.integers(2, 13)),
                "phase_rad": float(rng.uniform(0, 2 * np.pi)), "second_harmonic": float(rng.uniform(0.1, 0.3))}
    if name == "current_sensor_offset":
        return {"offset_a": float(rng.choice([-1, 1]) * rng.uniform(0.01, 0.05))}
    raise ValueError(f"unknown effect {name!r}")


def excitation(rng: np.random.Generator, n: int, dt_s: float = DT_S) -> tuple[np.ndarray, str]:
    """Steps, slow triangle ramps through zero (cogging and breakaway need slow motion: one
    always), multisines and rests."""
    v_max = float(rng.uniform(2.5, 5.0))
    parts, used = [], []
    k = 0
    while sum(len(p) for p in parts) < n:
        kind = "steps" if k == 0 else ("ramp" if k == 1 else str(rng.choice(KINDS)))
        m = int(rng.uniform(1.0, 2.0) / dt_s)
        t = np.arange(m) * dt_s
        if kind == "steps":
            seg = np.repeat(rng.uniform(-v_max, v_max, 16), int(rng.uniform(0.1, 0.35) / dt_s))
            seg = np.resize(seg, m)
        elif kind == "ramp":
            a = float(rng.uniform(0.8, 1.8))
            seg = a * (2 * np.abs(2 * (t / t[-1] - np.floor(t / t[-1] + 0.5))) - 1)
        elif kind == "multisine":
            fr = rng.uniform(0.3, 25.0, 5)
            ph = rng.uniform(0, 2 * np.pi, 5)
            seg = np.sum(np.sin(2 * np.pi * fr[:, None] * t[None, :] + ph[:, None]), axis=0)
            seg *= rng.uniform(0.5, 1.0) * v_max / max(float(np.max(np.abs(seg))), 1e-9)
        else:
            seg = np.zeros(m)
        parts.append(seg)
        used.append(kind)
        k += 1
    return np.concatenate(parts)[:n], "+".join(used)


def _ar1(rng: np.random.Generator, n: int, std: float, phi: float) -> np.ndarray:
    e = rng.normal(0.0, std * math.sqrt(1 - phi**2), n)
    x = np.empty(n)
    acc = rng.normal(0.0, std)
    for k in range(n):
        acc = phi * acc + e[k]
        x[k] = acc
    return x


def simulate(u: np.ndarray, drive: dict[str, float], effects: dict[str, dict], rng: np.random.Generator,
             dt_s: float = DT_S, current_noise_a: float = 0.003) -> dict[str, np.ndarray]:
    """Log (t_s, voltage_v, current_a, theta_rad) of the plant driven by the commands ``u``."""
    R, kt, ke = drive["resistance_ohm"], drive["torque_constant_nm_per_a"], drive["back_emf_constant_v_s_per_rad"]
    J, b, N = drive["inertia_kg_m2"], drive["viscous_damping_nm_s_per_rad"], drive["gear_ratio"]
    if "inertia_mismatch" in effects:
        J *= effects["inertia_mismatch"]["scale"]
    if "viscous_mismatch" in effects:
        b *= effects["viscous_mismatch"]["scale"]
    bl = effects.get("backlash")
    share = bl["load_share"] if bl else 0.0
    jm, jl = J * (1 - share), J * share
    gap = bl["width_head_rad"] * N if bl else 0.0
    k_c = jl * (2 * np.pi * 250.0) ** 2 if bl else 0.0
    c_c = 2 * 0.5 * math.sqrt(k_c * jl) if bl else 0.0
    cog = effects.get("cogging_torque")
    cf = effects.get("coulomb_friction")
    grav = effects.get("gravity_load")
    sf = effects.get("stribeck_friction")

    def friction(w):
        f = 0.0
        if cf:
            f += cf["torque_nm"] * math.tanh(w / SMOOTH_W_RAD_S)
        if sf:
            lvl = sf["coulomb_nm"] + (sf["static_nm"] - sf["coulomb_nm"]) / (1 + (w / sf["velocity_rad_s"]) ** 2)
            f += lvl * math.tanh(w / SMOOTH_W_RAD_S) + sf["viscous_nm_s_per_rad"] * w
        return f

    def rhs(_t, x, v):
        th, w = x[0], x[1]
        i = (v - ke * w) / R
        tau = kt * i - b * (1 - share) * w - friction(w)
        if cog:
            p = cog["periods_per_rev"]
            tau -= cog["amplitude_nm"] * (math.sin(p * th + cog["phase_rad"])
                                          + cog["second_harmonic"] * math.sin(2 * p * th + 2 * cog["phase_rad"]))
        if grav:  # outside the catalog: a pendulum-like load on the head, a function of the head angle
            tau -= grav["torque_head_nm"] / N * math.sin(grav.get("periods_per_head_rev", 1) * (x[2] if bl else th) / N)
        if not bl:
            return [w, tau / J]
        d, dd = th - x[2], w - x[3]
        h = 0.5 * gap
        fc = 0.0
        if d > h:
            fc = k_c * (d - h) + c_c * dd
        elif d < -h:
            fc = k_c * (d + h) + c_c * dd
        return [w, (tau - fc) / jm, x[3], (fc - b * share * x[3]) / jl]

    def shape(v):
        v = float(np.clip(v, -drive["supply_voltage_v"], drive["supply_voltage_v"]))
        if "input_deadzone" in effects:
            dz = effects["input_deadzone"]["voltage_v"]
            v = math.copysign(max(abs(v) - dz, 0.0), v)
        if "input_saturation" in effects:
            lim = effects["input_saturation"]["limit_v"]
            knee = 0.9 * lim
            if abs(v) > knee:
                v = math.copysign(knee + 0.1 * lim * math.tanh((abs(v) - knee) / (0.1 * lim)), v)
        return v

    vs = np.array([shape(v) for v in u])
    delay = effects.get("input_delay", {}).get("delay_s", 0.0)
    m, frac = int(delay // dt_s), (delay % dt_s)
    n = len(u)
    x = np.zeros(4 if bl else 2)
    theta_m, omega_m, volt, theta_l = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        theta_m[k], omega_m[k] = x[0], x[1]
        theta_l[k] = x[2] if bl else x[0]
        v_old = vs[k - m - 1] if k - m - 1 >= 0 else 0.0
        v_new = vs[k - m] if k - m >= 0 else 0.0
        volt[k] = v_old  # the current read at sample k follows the voltage applied just before it
        for t0, t1, v in ((0.0, frac, v_old), (frac, dt_s, v_new)):
            if t1 - t0 > 1e-12:
                sol = solve_ivp(rhs, (t0, t1), x, method="LSODA", args=(v,), rtol=1e-7, atol=1e-10)
                x = sol.y[:, -1]
    # sensors: current from the voltage applied just before the sample, the head angle from the load side
    current = (volt - ke * omega_m) / R
    current = current + _ar1(rng, n, current_noise_a, float(rng.uniform(0.5, 0.9)))
    current += effects.get("current_sensor_offset", {}).get("offset_a", 0.0)
    theta_head = theta_l / N  # the encoder sits on the head (load) side of the gear play
    enc = effects.get("encoder_quantization")
    if enc:
        q = 2 * np.pi / enc["counts_per_rev"] * (1.0 if enc["location"] == "head" else 1.0 / N)
        zero = float(rng.uniform(0, q))
        theta = np.round((theta_head + zero) / q) * q - zero
    else:
        theta = theta_head + _ar1(rng, n, 2e-6, 0.7)
    return {"t_s": np.arange(n) * dt_s, "voltage_v": np.asarray(u, float), "current_a": current, "theta_rad": theta}
