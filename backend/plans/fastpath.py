"""The known-detector fast path of a grid job (issue 13 item 2, made cheaper for rough setup in
issue 10): once the transmitter pose is registered, a planned point's bearing and distance are
predicted (``Pose.predict``) to within the operator's placement error and the pose's own
uncertainty. Instead of the full window search:

* **scan** (``scan_fix``): one pass over the point's window (the tracker's narrow window:
  placement + 3 sigma, one PSD half-angle margin) at the *readings-limited* speed, fast enough
  that a detector at the far distance still gives ``SCAN_READINGS`` readings while the spot
  crosses the PSD (2 atan(b / 2L) * rate / n; about twice the dwell-limited speed of eq 5.1 with
  the thesis detector: the pass needs readings, not an entry event). It starts at the window's end
  nearer the head. Each on-PSD reading gives the bearing directly, theta(t_sample) - atan(h / L)
  (the coarse fix of ``localize``), the head moves to their median, and the measuring window's
  mean h checks the centring (the centring-residual gate). The readings of the crossing also give
  the **distance**: h = L tan(theta - bearing), so their slope on the logged encoder angle is L
  (``estimators.slope_fit``, the slope method on the pass's own readings). It is kept when at least
  ``SCAN_RANGE_READINGS`` readings crossed and it agrees with the prediction, with
  ``scan_sigma_distance_m`` (15 mm from the scans of tuning seeds 9 and 11, bench setup, and the
  floor presets' PSD scale error 0.3 %), so that the pose registration gets a range from every
  scanned point, not only a bearing: after the first located point the position is free along a
  circle round it, and ranges pin it down several points sooner than bearings alone.
* **probe** (``known_bearing``): move to the predicted bearing, read the PSD at standstill (the
  150 ms latency costs waiting, never accuracy), re-centre once by atan(h / L). A probe that misses
  costs its wait and the scan still follows, so it is tried only when it pays on the expected
  machine time (``probe_pays``): P(on the PSD) * scan time > probe time, P from the predicted
  bearing's sigma and the placement scatter the located points show (``PoseTracker``'s variance
  factor). With the 50 mm placement tolerance and a real 20 mm operator the scan is cheaper; a
  detector placed to a few mm is probed.

Only if the scan sees nothing the caller runs the full window search (``localize``: the widened
window, the honest "not found in window"). A point found by a probe stores the predicted distance
(``PREDICTED_SIGMA_DISTANCE_M`` for the registration, so the prediction does not confirm itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.localization import estimators as est
from backend.localization.geometry import half_angle_rad
from backend.localization.log import ArrivalLog
from backend.localization.steps import DetectorSpec, hold_readings, move, now, wait, wait_for
from backend.plans import messages as m
from backend.plans.localize import LocalizeConfig, Prior, search_schedule

PROBE_READINGS = 4  # readings sampled after the move: enough to tell on from off, and the mean h
PREDICTED_SIGMA_DISTANCE_M = 1.0  # a predicted distance carries no range information for the registration
MIN_LOCATED = 1


SCAN_READINGS = 3  # readings a detector at the far edge of the window's distances still gives while crossed
SCAN_RANGE_READINGS = 4  # readings of the crossing needed for a distance from their slope
SCAN_SIGMA_M = 0.015  # rms error of the scan's slope distance (bench setup tuning seeds 9, 11: 15.1, 15.2 mm)
PROBE_MOVE_S = 0.1  # a short move and its settle (bench setup: 0.05-0.2 s)
PSD_SCALE_SIGMA = 0.003  # relative: the floor presets' PSD scale error (sim/floor.py), a slope error alike


def scan_sigma_distance_m(distance_m: float) -> float:
    """1-sigma of a distance from a scan's readings (module docstring)."""
    return math.hypot(SCAN_SIGMA_M, PSD_SCALE_SIGMA * distance_m)


def scan_speed_rad_s(distance_max_m: float, spec: DetectorSpec) -> float:
    """The readings-limited speed: the spot crosses the PSD (2 atan(b / 2L) at the largest distance)
    in SCAN_READINGS reading periods."""
    return 2.0 * float(half_angle_rad(distance_max_m, spec.width_mm)) * spec.reading_rate_hz / SCAN_READINGS


def _window_ends(prior: Prior, cfg: LocalizeConfig) -> tuple[float, float, float]:
    """(start, end, largest distance) of the scan over the prior's window (search_schedule's)."""
    start, end, _omega = search_schedule(prior, cfg)[0]
    tol = prior.distance_tolerance_m
    d_max = prior.distance_m * 1.02 + 0.05 if tol is None else prior.distance_m + tol
    return start, end, d_max


def scan_time_s(prior: Prior, cfg: LocalizeConfig) -> float:
    """Machine time of a scan over the window, without the moves: the pass and the latency wait."""
    start, end, d_max = _window_ends(prior, cfg)
    return abs(end - start) / scan_speed_rad_s(d_max, cfg.spec) + cfg.spec.latency_max_s


def probe_time_s(spec: DetectorSpec) -> float:
    """Machine time a probe costs when it misses: its move and the wait for PROBE_READINGS sampled
    after it (the scan then starts from the window's end as it would have)."""
    return PROBE_MOVE_S + 0.01 + spec.latency_max_s + PROBE_READINGS / spec.reading_rate_hz


def probe_pays(distance_m: float, sigma_bearing_rad: float, placement_sigma_mm: float, registered_points: int,
               prior: Prior, cfg: LocalizeConfig) -> bool:
    """Try the probe first only when it saves machine time on the expectation (module docstring):
    P(spot on the PSD) * scan time > probe time, with the spot's offset across the PSD normal with
    sigma^2 = (pose sigma of the bearing * distance)^2 + placement_sigma_mm^2."""
    if registered_points < MIN_LOCATED:
        return False
    sigma_mm = math.hypot(sigma_bearing_rad * distance_m * 1000.0, placement_sigma_mm)
    p_on = math.erf(cfg.spec.width_mm / 2.0 / (math.sqrt(2.0) * max(sigma_mm, 1e-6)))
    return p_on * scan_time_s(prior, cfg) > probe_time_s(cfg.spec)


@dataclass
class FastPathResult:
    on_psd: bool
    bearing_rad: float
    distance_m: float
    h_mm: float = math.nan  # mean h of the probe (before the re-centring)
    recentred: bool = False
    t_start_s: float = 0.0
    t_end_s: float = 0.0
    moves_s: float = 0.0  # time spent in the two moves
    reading_s: float = 0.0  # time spent waiting for the probe readings (latency, settle)
    sigma_distance_m: float = PREDICTED_SIGMA_DISTANCE_M  # a probe's distance is the prediction
    distance_method: str = "pose"  # or "scan_slope": measured by the scan's readings


def known_bearing(log: ArrivalLog, bearing_rad: float, distance_m: float, cfg: LocalizeConfig):
    """Steps 1-3 of the module docstring. Laser on at the start (the caller switches it off).
    Returns a ``FastPathResult``; ``on_psd`` False when no reading came back on the PSD."""
    spec = cfg.spec
    t0 = yield from now(log)
    out = FastPathResult(False, bearing_rad, distance_m, t_start_s=t0)
    yield m.Laser(True)
    yield from move(log, bearing_rad, cfg.move_controller, cfg.centre_gains)
    t1 = yield from now(log)
    _theta, h, _v = yield from hold_readings(log, spec, PROBE_READINGS, cfg.timebase)
    t2 = yield from now(log)
    out.moves_s, out.reading_s = t1 - t0, t2 - t1
    if h.size < 3:
        out.t_end_s = t2
        return out
    out.on_psd, out.h_mm = True, float(np.mean(h))
    tol_mm = max(cfg.centre_tol_mm, 0.6 * cfg.encoder_step_rad * distance_m * 1000.0)
    if abs(out.h_mm) > tol_mm:  # re-centre once; the measuring window then checks the residual
        out.bearing_rad = bearing_rad - math.atan(out.h_mm / (1000.0 * distance_m))
        out.recentred = True
        yield from move(log, out.bearing_rad, cfg.move_controller, cfg.centre_gains)
    out.t_end_s = yield from now(log)
    out.moves_s += out.t_end_s - t2
    return out


def scan_fix(log: ArrivalLog, prior: Prior, cfg: LocalizeConfig):
    """The scan of the module docstring. Laser on at the start (the caller switches it off).
    Returns (FastPathResult or None if no reading came back on the PSD, pass seconds)."""
    spec = cfg.spec
    t0 = yield from now(log)
    yield m.Laser(True)
    start, end, d_max = _window_ends(prior, cfg)
    omega = scan_speed_rad_s(d_max, spec)
    if not log.theta_rad:  # one telemetry sample tells where (and in which turn) the head is
        yield from wait(log, 0.004)
    if log.theta_rad:  # the firmware moves the short way round: scan in the head's turn, from the nearer end
        here = log.theta_rad[-1]
        turns = round((here - 0.5 * (start + end)) / (2.0 * math.pi))
        start, end = start + 2.0 * math.pi * turns, end + 2.0 * math.pi * turns
        if abs(here - end) < abs(here - start):
            start, end = end, start
    yield from move(log, start, cfg.move_controller)
    t_sweep = yield from now(log)
    yield m.Sweep(math.copysign(omega, end - start), float(end))
    yield from wait_for(log, ("sweep_done",), abs(end - start) / omega + 2.0)
    yield from wait(log, spec.latency_max_s)  # the readings of the end of the pass are still in flight
    t1 = yield from now(log)
    lat = spec.latency_s if cfg.timebase == "arrival" else 0.0
    t, h, _ = log.on_readings(t_sweep, t1, cfg.timebase, lat)
    if t.size == 0:
        return None, t1 - t0
    theta = log.theta_at(t)
    bearing = float(np.median(theta - np.arctan(h / (1000.0 * prior.distance_m))))
    distance, sigma, how = prior.distance_m, PREDICTED_SIGMA_DISTANCE_M, "pose"
    if t.size >= SCAN_RANGE_READINGS:
        try:
            fit = est.slope_fit(theta, h, prior.distance_m)
        except ValueError:  # not one clean crossing (a reversal, a blocked beam): keep the prediction
            fit = None
        tol = prior.distance_tolerance_m if prior.distance_tolerance_m is not None else 0.02 * prior.distance_m
        if fit is not None and abs(fit.distance_m - prior.distance_m) <= tol + 3.0 * scan_sigma_distance_m(
                fit.distance_m):
            distance, sigma, how = fit.distance_m, scan_sigma_distance_m(fit.distance_m), "scan_slope"
    yield from move(log, bearing, cfg.move_controller, cfg.centre_gains)
    t2 = yield from now(log)
    return FastPathResult(True, bearing, distance, t_start_s=t0, t_end_s=t2, moves_s=t2 - t1,
                          sigma_distance_m=sigma, distance_method=how), t1 - t0
