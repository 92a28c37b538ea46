"""Localization plans (issue 4; thesis ch. 5, §6.2, ch. 7 RQ2): find the detector, centre the
beam on its PSD, estimate the distance, measure. Plans over the transmitter interface, so they
run on the simulator (``world_executor.run_plan``) and on the real drivers alike.

``localize`` is ours:

1. search: one or more sweep passes over a window — the grid prior's predicted bearing +- the
   placement tolerance and the pose uncertainty — or, cold, over a whole range with an adaptive
   speed schedule (a fast pass that can only see near detectors, then the pass at the speed the
   dwell allows at the worst-case distance, swept back so no return move is needed);
2. coarse fix from the pass: each on-PSD reading gives the bearing directly, bearing = theta(t_sample)
   - atan(h / L), with theta(t_sample) from the encoder log, so the 150 ms latency only delays
   it; without readings, S1 on the detector's own stamps;
3. slope crossing: a slow sweep across the PSD through the coarse fix; the regression of h on
   the logged encoder angle gives L (slope) and the bearing (zero crossing);
4. closed-loop centring at standstill: move, wait for readings sampled after the move, correct
   by atan(h / L); no timing enters, so latency and clock offsets cannot bias the result;
5. measure: the average of the PSD readings over a window at the centred angle.

A detector that does not answer in the window is reported not found; so is one whose readings
vanish during centring. Thesis strategies M2, S1, S2, S3 are in ``thesis_strategy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from backend.localization import estimators as est
from backend.localization.geometry import dwell_limited_speed_rad_s, half_angle_rad
from backend.localization.log import ArrivalLog, TimeBase
from backend.localization.steps import (
    REFERENCE_ENCODER_STEP_RAD,
    THESIS_DETECTOR,
    DetectorSpec,
    PassResult,
    hold_readings,
    move,
    now,
    sweep_pass,
)
from backend.plans import messages as m


@dataclass(frozen=True)
class Prior:
    """Where to look. Grid prior: ``bearing_rad`` and ``distance_m`` predicted (pose registration)
    and ``half_width_rad`` the window. Cold: bearing None, search [range_start, range_end] with
    distances up to ``max_distance_m``."""

    bearing_rad: float | None = None
    distance_m: float | None = None
    half_width_rad: float = 0.0
    range_start_rad: float = 0.0
    range_end_rad: float = math.pi / 2
    max_distance_m: float = 40.0
    near_distance_m: float = 2.5  # cold schedule: the fast first pass sees detectors up to here
    distance_tolerance_m: float | None = None  # grid prior: how far the distance may be off (None: 2 % + 50 mm)
    wide: bool = False  # a rough-setup window (issue 10): swept at ``cold_safety``, like a cold search


@dataclass(frozen=True)
class LocalizeConfig:
    spec: DetectorSpec = THESIS_DETECTOR
    safety: float = 0.8  # fraction of the dwell-limited speed (speed ripple of the sweep loop)
    cold_safety: float = 0.95  # cold search: 1.2x the lower bound leaves no room for 0.8
    timebase: TimeBase = "sample"
    crossing_readings: int = 24  # readings wanted on the slope crossing
    crossing_fraction: float = 0.85  # of the PSD half-angle swept either side of the coarse fix
    centre_tol_mm: float = 0.05
    max_centring: int = 4
    measure_readings: int = 20
    encoder_step_rad: float = REFERENCE_ENCODER_STEP_RAD
    move_controller: str | None = None  # e.g. "best"; None: keep the firmware's present one
    sweep_controller: str | None = None  # e.g. "best"
    slow_sweep_controller: str | None = None  # e.g. "velocity", used at or below slow_sweep_rad_s
    slow_sweep_rad_s: float = 0.015
    centre_gains: dict = field(default_factory=dict)  # e.g. a tighter dead band for the centring moves
    modulation_hz: tuple[float, float] | None = None  # M1: (f0_hz, k_hz_per_rad) of the transmitter's laser

    def sweep_controller_for(self, omega_abs_rad_s: float) -> str | None:
        """The slow-sweep loop holds speed below ~0.01 rad/s despite stiction, the general one above."""
        if self.slow_sweep_controller is not None and omega_abs_rad_s <= self.slow_sweep_rad_s:
            return self.slow_sweep_controller
        return self.sweep_controller


@dataclass
class LocalizeResult:
    found: bool
    reason: str = ""
    strategy: str = "ours"
    bearing_rad: float = math.nan
    distance_m: float = math.nan
    sigma_distance_m: float = math.nan
    distance_method: str = ""
    h_mm: float = math.nan
    v_mm: float = math.nan
    t_start_s: float = 0.0
    t_found_s: float = math.nan
    t_end_s: float = 0.0
    passes: int = 0
    centring_iterations: int = 0
    estimates: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s


# --------------------------------------------------------------------------------- search


def search_schedule(prior: Prior, cfg: LocalizeConfig) -> list[tuple[float, float, float]]:
    """Passes (start_rad, end_rad, |omega|). Grid prior: one pass over the window at the speed
    the dwell allows at the predicted distance + tolerance, margin of one PSD half-angle either
    side. Cold: a fast pass for near detectors, then back at the worst-case-distance speed; the
    fast pass costs near/max of the slow one (6.25 % for 2.5 m of 40 m) and finds a near detector
    16x sooner; the worst case is (1 + near/max) / cold_safety = 1.12x the lower bound."""
    spec = cfg.spec
    if prior.bearing_rad is not None:
        tol = prior.distance_tolerance_m
        d_max = prior.distance_m * 1.02 + 0.05 if tol is None else prior.distance_m + tol
        margin = float(half_angle_rad(d_max, spec.width_mm))
        w = prior.half_width_rad + margin
        safety = cfg.cold_safety if prior.wide else cfg.safety
        omega = float(dwell_limited_speed_rad_s(d_max, spec.min_on_s, spec.width_mm, safety))
        return [(prior.bearing_rad - w, prior.bearing_rad + w, omega)]
    a, b = prior.range_start_rad, prior.range_end_rad
    slow = float(dwell_limited_speed_rad_s(prior.max_distance_m, spec.min_on_s, spec.width_mm, cfg.cold_safety))
    passes = []
    if prior.near_distance_m < prior.max_distance_m:
        fast = float(dwell_limited_speed_rad_s(prior.near_distance_m, spec.min_on_s, spec.width_mm, cfg.cold_safety))
        passes.append((a, b, fast))
        a, b = b, a
    passes.append((a, b, slow))
    return passes


def _coarse_fix(log: ArrivalLog, p: PassResult, distance_m: float | None, cfg: LocalizeConfig):
    """Bearing (and a distance guess) from one pass with an entry: readings if any, else S1."""
    spec, tb = cfg.spec, cfg.timebase
    lat = spec.latency_s if tb == "arrival" else 0.0
    t_in = (p.entry.t_detector_s if tb == "sample" else p.entry.t_arrival_s - lat) - spec.min_dwell_s
    t_out = t_in + 0.5 if p.exit is None else (p.exit.t_detector_s if tb == "sample" else p.exit.t_arrival_s - lat)
    guess = distance_m
    if guess is None and p.exit is not None:  # sweep-time method on the detector's stamps
        t_on = est.sweep_time_on_s(p.entry.t_detector_s, p.exit.t_detector_s, spec.min_dwell_s)
        guess = float(est.sweep_time_distance_m(p.omega_rad_s, max(t_on, 1e-4), spec.width_mm))
    t, h, _ = log.on_readings(t_in - 0.05, t_out + 0.05, tb, lat)
    if t.size and guess is not None:
        return float(np.median(est.bearing_from_reading_rad(log.theta_at(t), h, guess))), guess, "readings"
    theta_in, theta_out = float(log.theta_at(t_in)), float(log.theta_at(t_out))
    return est.m2_midpoint_rad(theta_in, theta_out), guess, "s1"


def _crossing(log: ArrivalLog, bearing_rad: float, distance_m: float, cfg: LocalizeConfig):
    """Slow sweep across the PSD through the coarse fix; slope fit of h on the encoder angle."""
    spec = cfg.spec
    a = cfg.crossing_fraction * float(half_angle_rad(distance_m, spec.width_mm))
    omega = min(2.0 * a * spec.reading_rate_hz / cfg.crossing_readings,
                float(dwell_limited_speed_rad_s(distance_m, spec.min_on_s, spec.width_mm, cfg.safety)))
    p = yield from sweep_pass(log, bearing_rad - a, bearing_rad + a, omega, spec, stop_on_entry=False,
                              move_controller=cfg.move_controller, sweep_controller=cfg.sweep_controller_for(omega))
    lat = spec.latency_s if cfg.timebase == "arrival" else 0.0
    t, h, _ = log.on_readings(p.t_start_s, p.t_end_s, cfg.timebase, lat)
    if t.size < 5:
        return None
    try:
        return est.slope_fit(log.theta_at(t), h, distance_m)
    except ValueError:
        return None


def _centre(log: ArrivalLog, bearing_rad: float, distance_m: float, cfg: LocalizeConfig, res: LocalizeResult):
    """Closed loop on h at standstill; returns (bearing, h array, v array) or None if lost."""
    spec = cfg.spec
    tol_mm = max(cfg.centre_tol_mm, 0.6 * cfg.encoder_step_rad * distance_m * 1000.0)
    target = bearing_rad
    for k in range(cfg.max_centring):
        res.centring_iterations = k + 1
        yield from move(log, target, cfg.move_controller, cfg.centre_gains)
        theta, h, v = yield from hold_readings(log, spec, 4, cfg.timebase)
        if h.size == 0:
            return None
        correction = math.atan(float(np.mean(h)) / (1000.0 * distance_m))
        if abs(float(np.mean(h))) <= tol_mm:
            break
        target -= correction  # on the reference: also removes a steady error of the servo
    theta, h, v = yield from hold_readings(log, spec, cfg.measure_readings, cfg.timebase, settle_s=0.0)
    if h.size == 0:
        return None
    return theta - math.atan(float(np.mean(h)) / (1000.0 * distance_m)), h, v


def localize(prior: Prior, cfg: LocalizeConfig = LocalizeConfig()):
    """Our strategy (module docstring). Returns a ``LocalizeResult``; laser off at the end."""
    log = ArrivalLog()
    res = LocalizeResult(found=False)
    res.t_start_s = yield from now(log)
    yield m.Laser(True)
    try:
        hit = None
        for start, end, omega in search_schedule(prior, cfg):
            res.passes += 1
            p = yield from sweep_pass(log, start, end, omega, cfg.spec, stop_on_entry=True,
                                      move_controller=cfg.move_controller,
                                      sweep_controller=cfg.sweep_controller_for(omega))
            if p.entry is not None:
                hit = p
                break
        if hit is None:
            res.reason = "no entry in the search window"
            return res
        res.t_found_s = log.now_s
        bearing, guess, how = _coarse_fix(log, hit, prior.distance_m, cfg)
        res.estimates["coarse"] = {"bearing_rad": bearing, "distance_m": guess, "from": how}
        if guess is None:  # no exit, no prior: the smallest distance the sweep could have seen
            guess = prior.near_distance_m
        fit = yield from _crossing(log, bearing, guess, cfg)
        distance, sigma_d, method = guess, math.nan, "prior" if prior.distance_m is not None else "sweep_time"
        if fit is not None and abs(fit.bearing_rad - bearing) < 2 * float(half_angle_rad(guess, cfg.spec.width_mm)):
            bearing, distance, sigma_d, method = fit.bearing_rad, fit.distance_m, fit.sigma_distance_m, "slope"
            res.estimates["slope"] = fit.__dict__
        centred = yield from _centre(log, bearing, distance, cfg, res)
        if centred is None:
            res.reason = "detector lost during centring (readings stopped)"
            return res
        bearing, h, v = centred
        res.found, res.bearing_rad, res.distance_m, res.sigma_distance_m = True, bearing, distance, sigma_d
        res.distance_method, res.h_mm, res.v_mm = method, float(np.mean(h)), float(np.mean(v))
        return res
    finally:
        res.t_end_s = log.now_s
        yield m.Laser(False)


# ------------------------------------------------------------------------- thesis strategies

THESIS_STRATEGIES = ("m2", "s1", "s2", "s3", "m1")


def _pass_midpoints(log: ArrivalLog, p: PassResult, spec: DetectorSpec) -> dict | None:
    """M2 and S1 bearings and the span / sweep-time distances of one pass with entry and exit."""
    if p.entry is None or p.exit is None:
        return None
    m2 = est.m2_midpoint_rad(float(log.theta_at(p.entry.t_arrival_s)), float(log.theta_at(p.exit.t_arrival_s)))
    s1 = est.s1_compensated_rad(log.theta_at, p.entry.t_arrival_s, p.exit.t_arrival_s, spec.latency_s,
                                spec.min_dwell_s)
    t_in = p.entry.t_arrival_s - spec.latency_s - spec.min_dwell_s
    span = abs(float(log.theta_at(p.exit.t_arrival_s - spec.latency_s)) - float(log.theta_at(t_in)))
    t_on = est.sweep_time_on_s(p.entry.t_detector_s, p.exit.t_detector_s, spec.min_dwell_s)
    return {"m2": m2, "s1": s1, "span_distance_m": float(est.span_distance_m(max(span, 1e-9), spec.width_mm)),
            "sweep_time_distance_m": float(est.sweep_time_distance_m(p.omega_rad_s, max(t_on, 1e-6), spec.width_mm))}


def _m1_fix(p: PassResult, prior: Prior, cfg: LocalizeConfig) -> float | None:
    """M1 (§5.1): the angle encoded in the modulation frequency the detector counted at the entry
    decision (the beam has moved omega*dwell into the PSD by then) and at the exit edge; no
    timing enters, so the latency cannot bias it. Resolution 1/(gate*k) per reading."""
    if p.entry is None or p.exit is None or cfg.modulation_hz is None:
        return None
    f0, k = cfg.modulation_hz
    if not (math.isfinite(p.entry.f_hz) and math.isfinite(p.exit.f_hz)):
        return None
    direction = math.copysign(1.0, p.omega_rad_s)
    entry = est.m1_theta_rad(p.entry.f_hz, f0, k) - direction * abs(p.omega_rad_s) * cfg.spec.min_dwell_s
    exit_ = est.m1_theta_rad(p.exit.f_hz, f0, k)
    mid = 0.5 * (entry + exit_)
    return prior.bearing_rad + math.atan2(math.sin(mid - prior.bearing_rad), math.cos(mid - prior.bearing_rad))


def thesis_strategy(name: str, prior: Prior, cfg: LocalizeConfig = LocalizeConfig()):
    """The thesis's trigger strategies over a grid-prior window, open loop (no PSD readings):
    M2 (§5.1, angles read when the triggers arrive), S1 (delay-compensated), S2 (forward and
    backward pass averaged), S3 (slow enough that the M2 bias is a quarter of the PSD half-angle),
    M1 (the angle from the modulation frequency counted at entry and exit; needs
    ``cfg.modulation_hz``).
    Distance by the sweep-time method (span method in ``estimates``). The head ends at the
    estimate, so the final beam error shows how far each gets."""
    if name not in THESIS_STRATEGIES or prior.bearing_rad is None:
        raise ValueError(f"strategy must be one of {THESIS_STRATEGIES} with a grid prior")
    spec, log = cfg.spec, ArrivalLog()
    res = LocalizeResult(found=False, strategy=name)
    res.t_start_s = yield from now(log)
    yield m.Laser(True)
    try:
        start, end, omega = search_schedule(prior, cfg)[0]
        if name == "s3":
            tol = 0.25 * float(half_angle_rad(prior.distance_m, spec.width_mm))
            omega = min(omega, est.s3_speed_rad_s(tol, spec.latency_s, spec.min_dwell_s))
        overrun = omega * (spec.latency_max_s + spec.min_dwell_s) + 1e-3  # keep sweeping until triggers arrive
        start, end = start - overrun, end + overrun
        legs = [(start, end), (end, start)] if name == "s2" else [(start, end)]
        fixes = []
        for a, b in legs:
            res.passes += 1
            p = yield from sweep_pass(log, a, b, omega, spec, stop_on_entry=False, move_controller=cfg.move_controller,
                                      sweep_controller=cfg.sweep_controller_for(omega))
            fix = _pass_midpoints(log, p, spec)
            if fix is None:
                res.reason = "no entry/exit pair in the search window"
                return res
            if name == "m1":
                fix["m1"] = _m1_fix(p, prior, cfg)
                if fix["m1"] is None:
                    res.reason = "no modulation frequency with the entry/exit (M1 needs cfg.modulation_hz)"
                    return res
            fixes.append(fix)
        key = name if name in ("s1", "m1") else "m2"
        bearing = (est.s2_bidirectional_rad(fixes[0]["m2"], fixes[1]["m2"]) if name == "s2" else fixes[0][key])
        res.t_found_s = log.now_s
        yield from move(log, bearing, cfg.move_controller)
        res.found, res.bearing_rad, res.distance_method = True, bearing, "sweep_time"
        res.distance_m = float(np.mean([f["sweep_time_distance_m"] for f in fixes]))
        res.estimates = {"passes": fixes, "omega_rad_s": omega}
        return res
    finally:
        res.t_end_s = log.now_s
        yield m.Laser(False)
