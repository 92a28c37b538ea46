"""Feasibility of localization (thesis §6.2, Tables 6.3 and 6.4), regenerated from the model and
extended by a Monte Carlo map over distance x dwell x latency x jitter.

Tables 6.3/6.4 are evaluated exactly as the thesis defines them (eq 5.1, eq 6.1 with e_PSD the
2 mm alignment requirement) and, next to them, with the corrections of docs/thesis-errata.md
(row 19: the angle error of an uncompensated trigger is omega times the *total* latency).

The Monte Carlo map is a fast path: it does not run the simulator but evaluates, vectorised, the
time and error budget of each plan step of ``backend.plans.localize.localize`` (ours) and of
the trigger-only S1 strategy (thesis ch. 7), with the random parts drawn per trial: where the
detector is in its window, the latency jitter, the encoder's quantisation phase and the PSD noise.
Time constants of the moves come from the reference rig under sim.control's ``best`` controller
(``MOVE_*`` below). ``laseralign bench feasibility`` (backend/bench/feasibility.py) checks the
model against the full simulation on every cell the simulator can run (the map's distances x both
priors at the two simulated detectors, ``SIM_DETECTOR_CELLS``); docs/localization.md states the
largest deviation. The cold search's fast first pass sees a detector beyond ``near_distance_m``
with the probability the simulator's 2 ms beam sampling gives it (see ``simulate_cell``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.localization.geometry import PSD_WIDTH_MM, dwell_limited_speed_rad_s, half_angle_rad

ALIGN_REQUIREMENT_MM = 2.0  # thesis RQ1: +-2 mm at the detector
SEARCH_RANGE_RAD = math.pi / 2  # a quarter turn (§6.2: "within a 90 deg range ... under 30 s")
ENCODER_STEP_RAD = 5.17e-6
MOVE_FIXED_S = 0.03  # small move of the best controller: ramp to breakaway and settle (sim, 10-50 urad)
MOVE_ACCEL_RAD_S2 = 40.0  # large moves: bang-bang at ~40 rad/s^2 (6 V, reference rig)
SAMPLE_PERIOD_S = 0.002  # the simulator looks at the beam every 2 ms (steps.DetectorSpec.min_on_s)

DISTANCES_M = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0)
DWELLS_S = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05)
LATENCIES_S = (0.0, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2)
JITTERS_S = (0.0, 0.001, 0.002, 0.005, 0.01, 0.02)


def table_6_3(distances_m=(0.5, 1.0, 5.0, 10.0, 20.0, 30.0, 40.0), dwell_s: float = 0.05,
              comm_latency_s: float = 0.1, detection_latency_s: float = 0.05) -> list[dict]:
    """Table 6.3 (thesis columns) plus the corrected angle error (errata row 19) and the beam
    offset it causes at the detector."""
    rows = []
    for d in distances_m:
        w_thesis = PSD_WIDTH_MM / 1000.0 / (dwell_s * d)  # eq 5.1 small-angle, as printed
        w = float(dwell_limited_speed_rad_s(d, dwell_s))
        err = w * (comm_latency_s + detection_latency_s)
        rows.append({"distance_m": d, "max_velocity_rad_s": w_thesis,
                     "angle_error_thesis_rad": w_thesis * comm_latency_s, "full_turn_s": 2 * math.pi / w_thesis,
                     "max_velocity_exact_rad_s": w,
                     "angle_error_rad": err, "beam_offset_mm": 1000.0 * d * math.tan(err)})
    return rows


def table_6_4(search_times_s=(2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0), distance_m: float = 40.0,
              e_psd_mm: float = ALIGN_REQUIREMENT_MM) -> list[dict]:
    """Table 6.4: for a 90 deg search in T, the head speed, the spot speed, the longest dwell the
    detector may need (b / v) and the longest uncompensated delay (eq 6.1, t_c = e_PSD / (L omega))."""
    rows = []
    for t in search_times_s:
        w = SEARCH_RANGE_RAD / t
        v = w * distance_m
        rows.append({"search_time_s": t, "omega_rad_s": w, "spot_speed_m_s": v,
                     "max_detection_ms": 1000.0 * PSD_WIDTH_MM / 1000.0 / v,
                     "max_comm_delay_ms": 1000.0 * e_psd_mm / 1000.0 / v})
    return rows


def _move_s(delta_rad):
    d = np.abs(delta_rad)
    return MOVE_FIXED_S + 2.0 * np.sqrt(d / MOVE_ACCEL_RAD_S2)


@dataclass(frozen=True)
class MapSettings:
    trials: int = 200
    seed: int = 0
    placement_tol_mm: float = 50.0
    safety: float = 0.8
    cold_safety: float = 0.95
    near_distance_m: float = 2.5
    reading_rate_hz: float = 100.0
    noise_h_mm: float = 0.01
    crossing_readings: int = 24
    centre_iterations: float = 1.5  # mean of the sim (1-3)
    measure_readings: int = 20


def simulate_cell(distance_m: float, dwell_s: float, latency_s: float, jitter_s: float, prior: str,
                  s: MapSettings = MapSettings(), rng: np.random.Generator | None = None) -> dict:
    """One cell of the map: vectorised trials of ours and of S1 (trigger only, open loop)."""
    rng = rng or np.random.default_rng(s.seed)
    n = s.trials
    half = float(half_angle_rad(distance_m))
    on_s = max(dwell_s, SAMPLE_PERIOD_S)
    lat_max = latency_s + 4 * jitter_s + 1 / s.reading_rate_hz
    jit = jitter_s * rng.uniform(-1, 1, (n, 4))
    near = np.zeros(n, dtype=bool)  # cold search: seen by the fast first pass
    if prior == "grid":
        w = math.atan(s.placement_tol_mm / 1000 / distance_m) + half
        omega = float(dwell_limited_speed_rad_s(distance_m * 1.02 + 0.05, on_s, safety=s.safety))
        offset = w + np.sqrt(rng.random(n)) * math.atan(s.placement_tol_mm / 1000 / distance_m) * rng.choice([-1, 1], n)
        t_search = _move_s(rng.uniform(0, 0.5, n)) + (offset - half) / omega
    else:
        omega = float(dwell_limited_speed_rad_s(40.0, on_s, safety=s.cold_safety))
        fast = float(dwell_limited_speed_rad_s(s.near_distance_m, on_s, safety=s.cold_safety))
        pos = rng.uniform(0.03, SEARCH_RANGE_RAD - 0.03, n)
        # the fast pass sees the detector when the spot stays on the PSD for the dwell AND one of
        # the simulator's 2 ms beam samples falls inside that on-time (sim/optics.py DetectorSim):
        # certain up to near_distance_m, and with probability t_on / 2 ms beyond it while
        # t_on >= dwell (a 1 ms detector is seen by the fast pass at 5 m about half the time; the
        # first model took it as never, 1.6-3x too slow there)
        t_on = 2 * half / fast
        p_fast = min(1.0, t_on / SAMPLE_PERIOD_S) if t_on >= dwell_s * (1 - 1e-9) else 0.0
        near = rng.random(n) < p_fast
        t_search = np.where(near, pos / fast, SEARCH_RANGE_RAD / fast + (SEARCH_RANGE_RAD - pos) / omega)
        omega = np.where(near, fast, omega)
    t_detect = t_search + on_s + latency_s + jit[:, 0]
    # ours: exit and readings, crossing, centring, measure
    a = 0.85 * half
    omega_d = min(2 * a * s.reading_rate_hz / s.crossing_readings, float(dwell_limited_speed_rad_s(distance_m, on_s,
                                                                                                  safety=s.safety)))
    omega = np.broadcast_to(omega, (n,))
    n_cross = max(int(2 * a / omega_d * s.reading_rate_hz), 3)
    t_ours = (t_detect + 2 * half / omega + 1 / s.reading_rate_hz + 4 * jitter_s
              + _move_s(omega * lat_max + a) + 2 * a / omega_d + lat_max + 1 / s.reading_rate_hz + 4 * jitter_s
              + s.centre_iterations * (_move_s(a) + 0.01 + lat_max + 4 / s.reading_rate_hz)
              + lat_max + s.measure_readings / s.reading_rate_hz)
    q = ENCODER_STEP_RAD
    ang_ours = np.abs(rng.uniform(-q / 2, q / 2, n) + s.noise_h_mm / 1000 / distance_m
                      / math.sqrt(s.measure_readings) * rng.standard_normal(n))
    from backend.localization.estimators import slope_relative_sigma

    rel = slope_relative_sigma(distance_m, n_cross, 2 * a, s.noise_h_mm, q / math.sqrt(12))
    dist_ours = 100 * np.abs(rel * rng.standard_normal(n))
    # S1 (trigger only): angle error omega * (jitter_entry - jitter_exit) / 2, plus quantisation
    ang_s1 = np.abs(omega * (jit[:, 1] + jit[:, 2]) / 2 + rng.uniform(-q / 2, q / 2, n))
    t_s1 = t_detect + 2 * half / omega + latency_s + _move_s(omega * lat_max)
    detectable = near | (omega * on_s <= 2 * half * 1.0001)
    ok_s1 = detectable & (1000 * distance_m * np.tan(ang_s1) <= ALIGN_REQUIREMENT_MM)
    ok_ours = detectable.copy()
    return {
        "ours": {"median_s": float(np.median(t_ours)), "p95_s": float(np.percentile(t_ours, 95)),
                 "mean_s": float(np.mean(t_ours)),
                 "median_angle_error_urad": float(1e6 * np.median(ang_ours)),
                 "median_beam_error_mm": float(1000 * distance_m * np.median(ang_ours)),
                 "median_distance_error_pct": float(np.median(dist_ours)), "success_rate": float(np.mean(ok_ours))},
        "s1": {"median_s": float(np.median(t_s1)), "p95_s": float(np.percentile(t_s1, 95)),
               "median_angle_error_urad": float(1e6 * np.median(ang_s1)),
               "median_beam_error_mm": float(1000 * distance_m * np.median(ang_s1)),
               "success_rate": float(np.mean(ok_s1))},
    }


# the two detectors of the simulated bench (backend.bench.localize), as cells of the map:
# (dwell, latency, jitter); both lie on the map's axes
SIM_DETECTOR_CELLS = {"thesis": (0.05, 0.15, 0.01), "fast": (0.001, 0.01, 0.001)}


def feasibility_map(prior: str = "none", s: MapSettings = MapSettings(), distances_m=DISTANCES_M, dwells_s=DWELLS_S,
                    latencies_s=LATENCIES_S, jitters_s=JITTERS_S) -> dict:
    """The whole map as nested lists indexed [distance][dwell][latency][jitter] per metric."""
    rng = np.random.default_rng(s.seed)
    shape = (len(distances_m), len(dwells_s), len(latencies_s), len(jitters_s))
    out: dict = {}
    for idx in np.ndindex(*shape):
        cell = simulate_cell(distances_m[idx[0]], dwells_s[idx[1]], latencies_s[idx[2]], jitters_s[idx[3]],
                             prior, s, rng)
        for strat, metrics in cell.items():
            for k, v in metrics.items():
                out.setdefault(strat, {}).setdefault(k, np.empty(shape))[idx] = v
    return {"prior": prior, "axes": {"distance_m": list(distances_m), "min_dwell_s": list(dwells_s),
                                     "latency_s": list(latencies_s), "jitter_s": list(jitters_s)},
            "metrics": {st: {k: v.tolist() for k, v in m.items()} for st, m in out.items()}}
