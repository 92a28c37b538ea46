"""The known-detector fast path of a grid job (issue 13 item 2): once the transmitter pose is
registered, a planned point's bearing and distance are predicted (``Pose.predict``) to within
the operator's placement error (~20 mm) and the pose's own uncertainty. Instead of sweeping a
window for it:

1. move the head to the predicted bearing and let it settle (the firmware's ``move_done``);
2. read the PSD at standstill: readings sampled after the move (``steps.hold_readings``; the
   150 ms latency costs waiting, never accuracy, docs/localization.md);
3. the horizontal reading gives the residual bearing directly, h = L tan(theta - bearing)
   (``geometry.beam_offset_mm``), so the head is re-centred once by atan(h / L), L the predicted
   distance (a 0.2 % distance error leaves 0.2 % of h, < 0.02 mm of a 10 mm offset);
4. no on-PSD reading (the detector stands more than half the PSD width off its planned line):
   one sweep over the point's search window at the dwell-limited speed (``swept_fix``), the
   bearing from the on-PSD readings of the pass (theta(t_sample) - atan(h / L), the coarse fix of
   ``localize``), and the head moved there: the readings of the pass already give the bearing to a
   fraction of a millimetre, the measuring window's mean h checks it (the centring-residual gate),
   and a fix without readings (S1 on the events) gets steps 1-3 from there. The distance is known,
   so the slope crossing and the centring iterations of the full search are not needed. This pass
   is used whenever the pose gives a narrow window, also when the probe is not worth its time
   (``probe_worthwhile``). Only if the pass sees nothing either,
   the caller runs the full window search (``localize``: the widened window, the honest "not
   found in window").

The point's distance is then the prediction, not a measurement: the pose registration gets the
point's bearing with the usual weight and its distance with ``PREDICTED_SIGMA_DISTANCE_M``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.localization.geometry import PSD_WIDTH_MM
from backend.localization.log import ArrivalLog
from backend.localization.steps import hold_readings, move, now, sweep_pass
from backend.plans import messages as m
from backend.plans.localize import LocalizeConfig, Prior, _coarse_fix, search_schedule

PROBE_READINGS = 4  # readings sampled after the move: enough to tell on from off, and the mean h
PREDICTED_SIGMA_DISTANCE_M = 1.0  # a predicted distance carries no range information for the registration
MIN_LOCATED = 1


def probe_worthwhile(distance_m: float, sigma_bearing_rad: float, registered_points: int,
                     width_mm: float = PSD_WIDTH_MM) -> bool:
    """Worth a probe: at least ``MIN_LOCATED`` located points, and 1 sigma of the pose's predicted
    spot (the bearing's sigma at the distance) within the PSD's width, so that the spot lands on the
    PSD (|offset| < width / 2) at least ~38 % of the time (normal offset). A probe costs about the
    latency + a few readings (~0.3 s with the thesis detector), a window search ~2.5 s, so a probe
    pays off already when it lands one time in eight. The pose's sigma is the registration's, with
    every located point's placement taken as the plan's tolerance (25 mm); the operator's real
    placement error decides the rest."""
    return registered_points >= MIN_LOCATED and sigma_bearing_rad * distance_m * 1000.0 <= width_mm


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


def swept_fix(log: ArrivalLog, prior: Prior, cfg: LocalizeConfig):
    """Step 4 of the module docstring: one pass over the window, then the probe at the coarse fix.
    Returns (FastPathResult or None if the pass saw nothing, pass seconds)."""
    t0 = yield from now(log)
    yield m.Laser(True)
    start, end, omega = search_schedule(prior, cfg)[0]
    p = yield from sweep_pass(log, start, end, omega, cfg.spec, stop_on_entry=False,
                              move_controller=cfg.move_controller, sweep_controller=cfg.sweep_controller_for(omega))
    t1 = yield from now(log)
    if p.entry is None:
        return None, t1 - t0
    bearing, _guess, how = _coarse_fix(log, p, prior.distance_m, cfg)
    if how != "readings":  # S1 on the detector's stamps only: probe and re-centre from there
        fp = yield from known_bearing(log, bearing, prior.distance_m, cfg)
        return fp, t1 - t0
    yield from move(log, bearing, cfg.move_controller, cfg.centre_gains)
    t2 = yield from now(log)
    return FastPathResult(True, bearing, prior.distance_m, t_start_s=t0, t_end_s=t2, moves_s=t2 - t1), t1 - t0
