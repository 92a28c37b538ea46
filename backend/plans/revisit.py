"""The known-detector fast path (issue 13 item 2): once a detector's bearing and distance are
known, revisiting it is a move, a settle and a reading — no search.

Geometry (thesis §5.1-5.2). A detector at distance L (m) and bearing theta_d sees the beam at
h = L tan(theta - theta_d) on its PSD (the spot moves at v_PSD = omega_H L across it, eq 5.1), so
the spot is on the PSD of width b_PSD while |theta - theta_d| < atan(b_PSD / (2 L)) (the half-angle
of eq 5.2) and one reading h re-centres the head by atan(h / L). The PSD's vertical reading v is
the height (the readings are valid wherever the spot is on the PSD, so the head need not be
settled to the last encoder count, only well inside the half-angle).

``revisit`` (a plan, yields messages, pure): laser on, move to the known bearing, wait until the
encoder log shows the head inside ``settle_fraction`` of the half-angle, keep it there for
``dwell_s`` (the readings sampled meanwhile), then wait for those readings to arrive (the
detector's latency: 150 ms on the thesis unit, §6.2) and average them. A spot off centre by more
than ``recentre_mm`` is re-centred once by atan(h / L) and read again. No reading on the PSD: the
detector is not where it was (``found`` False, ``reason`` says so); the caller falls back to a
window search — this plan never searches.

``visit`` is the same move, settle and dwell without waiting for the readings: the live cycle
moves on to the next foot while this foot's readings are in flight, and collects them later from
the sample-time window it returns (``readings_in``), so the latency is paid once per cycle, not
once per foot. Its re-centring is applied at the next visit (the bearing is corrected from h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from backend.localization.geometry import PSD_WIDTH_MM
from backend.localization.steps import THESIS_DETECTOR, DetectorSpec
from backend.plans import messages as m

MOVE_TIMEOUT_S = 5.0
POLL_S = 0.004  # telemetry chunk while waiting for the head to settle (2 control periods)


@dataclass(frozen=True)
class KnownDetector:
    """Where a located detector is: head angle that centres the beam on it, and its distance."""

    bearing_rad: float
    distance_m: float
    detector: int = 0  # index of the detector (0 = the first; api_schema.live.MAX_DETECTORS)

    def half_angle_rad(self, width_mm: float = PSD_WIDTH_MM) -> float:
        """Half the angle the PSD subtends (eq 5.2 with b_PSD = width / 2 either side)."""
        return math.atan(width_mm / 2.0 / (1000.0 * self.distance_m))


@dataclass(frozen=True)
class RevisitConfig:
    spec: DetectorSpec = THESIS_DETECTOR
    dwell_s: float = 0.05  # readings sampled while the head holds on the detector (5 at 100 Hz)
    settle_fraction: float = 0.3  # the head counts as settled inside this share of the half-angle
    recentre_mm: float = 1.0  # |mean h| above this: re-centre once by atan(h / L)
    min_readings: int = 2  # fewer on-PSD readings than this in the dwell: not found
    move_controller: str | None = None  # e.g. "best"; None: the firmware's present one


@dataclass
class RevisitResult:
    found: bool
    known: KnownDetector  # with the bearing corrected from h (the next visit's target)
    reason: str = ""
    h_mm: float = math.nan
    v_mm: float = math.nan
    spread_mm: float = math.nan  # std of v over the dwell
    readings: list = field(default_factory=list)  # [(t_sample_s, h_mm, v_mm)] on the PSD
    recentred: bool = False
    t_start_s: float = 0.0
    t_end_s: float = 0.0

    @property
    def height_mm(self) -> float:
        """Surface height up = + from the vertical reading (sim/world.py: height = -v)."""
        return -self.v_mm

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s


@dataclass(frozen=True)
class Visit:
    """A move-settle-dwell whose readings are still in flight: sampled in [t0_s, t1_s], all
    arrived by ``ready_at_s``."""

    known: KnownDetector
    t0_s: float
    t1_s: float
    ready_at_s: float
    settled: bool
    encoder: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())  # (t_s, theta_rad) over the window


def detector_bearing_rad(v: Visit, rows) -> float:
    """The detector's bearing from the dwell's readings: the encoder angle at each reading's sample
    time minus atan(h / L) (the eq 5.2 geometry), averaged; the head need not have been at the
    target to the last count. Falls back to target - atan(mean h / L) without encoder samples."""
    arr = np.asarray(rows, float).reshape(-1, 3)
    lever_mm = 1000.0 * v.known.distance_m
    t_enc, th_enc = v.encoder
    if len(t_enc) >= 2:
        theta = np.interp(arr[:, 0], np.asarray(t_enc), np.asarray(th_enc))
        return float(np.mean(theta - np.arctan(arr[:, 1] / lever_mm)))
    return v.known.bearing_rad - math.atan(float(np.mean(arr[:, 1])) / lever_mm)


def angle_error_rad(theta_rad: float, target_rad: float) -> float:
    """Signed smallest rotation from the target to theta (the thesis's atan2 error, eq 4.21)."""
    d = theta_rad - target_rad
    return math.atan2(math.sin(d), math.cos(d))


def readings_of(readings, detector: int) -> list:
    """The on-PSD readings of one detector (records carry ``detector``, 0 when untagged)."""
    return [r for r in readings if getattr(r, "detector", 0) == detector]


def readings_in(readings, detector: int, t0_s: float, t1_s: float) -> list[tuple[float, float, float]]:
    """(t_sample, h, v) of the detector's on-PSD readings sampled in [t0, t1]."""
    return [(r.t_sample_s, r.h_mm, r.v_mm) for r in readings_of(readings, detector)
            if r.on and t0_s <= r.t_sample_s <= t1_s]


def visit(known: KnownDetector, cfg: RevisitConfig = RevisitConfig()):
    """Move to the known bearing, settle inside ``settle_fraction`` of the half-angle, hold for
    ``dwell_s``. Returns ``(Visit, Arrivals)``: the sampling window and everything that arrived
    (the caller keeps the readings; this plan does not wait for them)."""
    got = m.Arrivals(t_s=(yield m.Now()))
    if cfg.move_controller is not None:
        yield m.SetController(cfg.move_controller)
    yield m.MoveTo(float(known.bearing_rad))
    band = cfg.settle_fraction * known.half_angle_rad(cfg.spec.width_mm)
    t_move = got.t_s
    settled_at = None
    while settled_at is None:
        a = yield m.Wait(POLL_S)
        got.extend(a)
        inside = [s.t_s for s in a.telemetry if abs(angle_error_rad(s.theta_rad, known.bearing_rad)) <= band]
        if inside:
            settled_at = inside[0]
        elif a.t_s - t_move >= MOVE_TIMEOUT_S:
            break
    if settled_at is None:
        return Visit(known, got.t_s, got.t_s, got.t_s, False), got
    got.extend((yield m.Wait(cfg.dwell_s)))
    t1 = got.t_s
    enc = [(s.t_s, s.theta_rad) for s in got.telemetry if settled_at - 0.01 <= s.t_s <= t1 + 1e-9]
    encoder = (tuple(t for t, _ in enc), tuple(th for _, th in enc))
    return Visit(known, settled_at, t1, t1 + cfg.spec.latency_max_s, True, encoder), got


def _result(v: Visit, rows, cfg: RevisitConfig, t_start: float, t_end: float) -> RevisitResult:
    if not v.settled:
        return RevisitResult(False, v.known, "the head did not settle on the known bearing within "
                             f"{MOVE_TIMEOUT_S:g} s", t_start_s=t_start, t_end_s=t_end)
    if len(rows) < cfg.min_readings:
        return RevisitResult(False, v.known, f"no reading on the PSD at the known bearing ({len(rows)} of "
                             f"{cfg.min_readings} needed): the detector is not there", t_start_s=t_start,
                             t_end_s=t_end)
    arr = np.asarray(rows, float)
    h, vv = float(np.mean(arr[:, 1])), float(np.mean(arr[:, 2]))
    spread = float(np.std(arr[:, 2], ddof=1)) if len(rows) > 1 else 0.0
    corrected = replace(v.known, bearing_rad=detector_bearing_rad(v, rows))
    return RevisitResult(True, corrected, "", h, vv, spread, list(rows), t_start_s=t_start, t_end_s=t_end)


def revisit(known: KnownDetector, cfg: RevisitConfig = RevisitConfig()):
    """The fast path as one step (module docstring): move, settle, read; re-centre once from h
    when the spot is more than ``recentre_mm`` off centre. Laser on during it, off at the end.
    Returns a ``RevisitResult``; ``found`` False means the caller should search."""
    t_start = yield m.Now()
    yield m.Laser(True)
    try:
        res = None
        for attempt in range(2):
            v, got = yield from visit(known, cfg)
            rows = readings_in(got.readings, known.detector, v.t0_s, v.t1_s)
            if v.settled:  # the dwell's readings are in flight: wait until they have all arrived
                t_now = got.t_s
                if t_now < v.ready_at_s - 1e-9:
                    a = yield m.Wait(v.ready_at_s - t_now)
                    rows += readings_in(a.readings, known.detector, v.t0_s, v.t1_s)
            t_end = yield m.Now()
            res = _result(v, sorted(rows), cfg, t_start, t_end)
            res.recentred = attempt == 1
            if not res.found or abs(res.h_mm) <= cfg.recentre_mm or attempt == 1:
                return res
            known = res.known  # off centre: once more at the corrected bearing
        return res
    finally:
        yield m.Laser(False)
