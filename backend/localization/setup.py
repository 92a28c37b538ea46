"""Rough setup (issue 10): search windows from an entered transmitter pose that is only roughly
right, and the pose tracked as points are located. Pure: plain values in, plain values out.

The operator enters the transmitter position within ``position_tolerance_mm`` and its heading
within ``heading_tolerance_rad``, or no heading at all. A planned point P at predicted distance
d then lies, in the head-angle frame, within

    psi_tol + asin(min(1, p_tol / d)) + atan(placement / d)

of its predicted bearing (the heading error turns every bearing by the same angle; a position
error p seen from P turns it by at most asin(p / d); the detector stands within ``placement``
of P), and its distance within p_tol + placement of d. With no heading the window is the full
turn. That is the first, wide window: swept at the dwell-limited speed at the largest distance
(geometry.dwell_limited_speed_rad_s, eq 5.1), it is the cold search of the localization work
narrowed by what the operator knows.

Every located point (distance, bearing) is added to a least-squares registration that keeps the
entered pose as a prior (pose.register_pose with ``prior``): after one point the heading is
known to about s_p / L_1, after two or three the pose is fixed to the placement tolerance, and
the windows shrink to the placement tolerance plus 3 sigma of the predicted bearing — never
wider than the tolerance window. A point not found in its window is searched again in a widened
one (``widened``: three times as wide, at least the tolerance window) before it is given up.

The registration weighs every located point with the placement tolerance (sigma = placement / 2,
a uniform disc), which is what the operator promises, not what they did: an operator who puts the
detector within 20 mm of its mark leaves the pose 2.5x better known than a 50 mm tolerance says,
and every later window 3 sigma too wide paid that on each of the remaining points (bench setup:
about 0.1 s a point, a third of the extra time). So once the located points over-determine the
pose (``MIN_SCATTER_POINTS``), the covariance is scaled by the a posteriori variance factor of
their residuals about the registered pose (least squares' s0^2 = chi^2 / dof, dof = 2N - 3), taken
at its one-sided 95 % upper bound (chi-square) and never above 1: windows shrink only as far as
the scatter of the points shows, and the next point's own placement is still covered in full.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from backend.analysis.averaging import chi2_ppf
from backend.localization.geometry import window_half_width_rad, wrap_rad
from backend.localization.pose import Pose, register_pose

MIN_SIGMA_MM = 1.0  # a tolerance of 0 (pose known) still needs a finite prior
MIN_SIGMA_RAD = 1e-4
N_SIGMA = 3.0
WIDEN_FACTOR = 3.0
DISTANCE_SIGMA_M = 0.002  # a measured distance (slope method), as register_pose's default
MIN_SCATTER_POINTS = 4  # located points before their scatter scales the pose covariance (dof = 2N - 3 >= 5)
SIGMA_BEARING_RAD = 5e-6  # register_pose's bearing sigma


def placement_variance_factor(pose: Pose, located: list, placement_sigma_mm: float) -> float:
    """One-sided 95 % upper bound of the a posteriori variance factor of the located points'
    residuals about ``pose`` (module docstring), at most 1; 1 with fewer than MIN_SCATTER_POINTS.
    A distance that was only predicted (the fast path's large sigma) adds no residual, nor a degree
    of freedom."""
    n = len(located)
    if n < MIN_SCATTER_POINTS:
        return 1.0
    pts = np.array([r[:2] for r in located], dtype=float)
    dist_mm = 1000.0 * np.array([r[2] for r in located], dtype=float)
    bearing = np.array([r[3] for r in located], dtype=float)
    sigma_l_mm = 1000.0 * np.array([r[4] if len(r) > 4 else DISTANCE_SIGMA_M for r in located], dtype=float)
    measured = sigma_l_mm < 2.0 * placement_sigma_mm  # ranges that say something about the placement (slope, scan)
    dof = n + int(measured.sum()) - 3
    if dof < 2 * MIN_SCATTER_POINTS - 3:
        return 1.0
    dx, dy = pts[:, 0] - pose.x_mm, pts[:, 1] - pose.y_mm
    s_l = np.sqrt(sigma_l_mm ** 2 + placement_sigma_mm ** 2)
    s_b = np.sqrt(SIGMA_BEARING_RAD ** 2 + (placement_sigma_mm / dist_mm) ** 2)
    r_l = ((np.hypot(dx, dy) - dist_mm) / s_l)[measured]
    r_b = wrap_rad(np.arctan2(dy, dx) - pose.heading_rad - bearing) / s_b
    s2 = float(np.sum(r_l ** 2) + np.sum(r_b ** 2)) / dof
    return min(1.0, dof * s2 / chi2_ppf(0.05, dof))


@dataclass(frozen=True)
class Window:
    """Where to look for one point: predicted bearing and distance, angular half-width, how far
    the distance may be off, and whether it is a wide (tolerance-sized) window."""

    bearing_rad: float
    distance_m: float
    half_width_rad: float
    distance_tolerance_m: float
    wide: bool


@dataclass(frozen=True)
class EnteredPose:
    """The operator's entry: heading None = unknown (search the full turn)."""

    x_mm: float
    y_mm: float
    heading_rad: float | None
    position_tolerance_mm: float
    heading_tolerance_rad: float

    def prior_sigma(self) -> tuple[float, float, float]:
        """1-sigma of the prior: a tolerance read as the bound of a uniform error, s = tol / sqrt 3."""
        s_p = max(self.position_tolerance_mm / math.sqrt(3.0), MIN_SIGMA_MM)
        s_h = math.inf if self.heading_rad is None else max(self.heading_tolerance_rad / math.sqrt(3.0), MIN_SIGMA_RAD)
        return s_p, s_p, s_h

    def pose(self) -> Pose:
        s = self.prior_sigma()
        heading = 0.0 if self.heading_rad is None else self.heading_rad
        cov = np.diag([s[0] ** 2, s[1] ** 2, (math.pi / math.sqrt(3.0)) ** 2 if math.isinf(s[2]) else s[2] ** 2])
        return Pose(self.x_mm, self.y_mm, heading, cov)


def tolerance_window(entered: EnteredPose, pose: Pose, x_mm: float, y_mm: float, placement_mm: float) -> Window:
    """The widest window the entry allows (module docstring); the full turn without a heading."""
    d, bearing, _ = pose.predict(x_mm, y_mm)
    d = max(d, 1e-3)
    p_tol_m = entered.position_tolerance_mm / 1000.0
    if entered.heading_rad is None:
        half = math.pi
    else:
        half = (entered.heading_tolerance_rad + math.asin(min(1.0, p_tol_m / d))
                + math.atan(placement_mm / 1000.0 / d))
    # a pose entered with no tolerance at all (known from an earlier set-up) gives a narrow window:
    # the normal search safety, and the fast path once a point is located
    wide = entered.heading_rad is None or entered.heading_tolerance_rad > 0 or entered.position_tolerance_mm > 0
    return Window(bearing, d, min(half, math.pi), p_tol_m + placement_mm / 1000.0, wide)


@dataclass
class PoseTracker:
    """The transmitter pose as the job knows it: the entry, then registered from located points."""

    entered: EnteredPose
    placement_mm: float
    located: list = field(default_factory=list)  # (x_mm, y_mm, distance_m, bearing_rad) of planned points

    def __post_init__(self) -> None:
        self.pose = self.entered.pose()
        self.variance_factor = 1.0

    @property
    def registered(self) -> bool:
        return bool(self.located)

    def add(self, x_mm: float, y_mm: float, distance_m: float, bearing_rad: float,
            sigma_distance_m: float = DISTANCE_SIGMA_M) -> Pose:
        """A located point; ``sigma_distance_m`` large for a distance that was only predicted (the
        grid's known-detector fast path, backend/plans/fastpath.py)."""
        self.located.append((x_mm, y_mm, distance_m, bearing_rad, sigma_distance_m))
        return self.register()

    def register(self) -> Pose:
        if not self.located:
            self.pose = self.entered.pose()
            return self.pose
        xy = np.array([r[:2] for r in self.located])
        placement_sigma_mm = max(self.placement_mm, 1.0) / 2
        pose = register_pose(xy, [r[2] for r in self.located], [r[3] for r in self.located],
                             sigma_distance_m=np.array([r[4] for r in self.located]),
                             placement_sigma_mm=placement_sigma_mm,
                             guess=self.pose if self.registered and len(self.located) > 1 else None,
                             prior=self.entered.pose(), prior_sigma=self.entered.prior_sigma())
        self.variance_factor = placement_variance_factor(pose, self.located, placement_sigma_mm)
        self.pose = replace(pose, cov=pose.cov * self.variance_factor)
        return self.pose

    def placement_sigma_mm(self) -> float:
        """1-sigma of a detector's placement across the line of sight as the located points show
        it: the tolerance's (placement / 2, a uniform disc) scaled by the variance factor."""
        return max(self.placement_mm, 1.0) / 2 * math.sqrt(self.variance_factor)

    def reset(self, entered: EnteredPose | None = None) -> None:
        """Forget the located points (after a reboot whose check disagreed): register afresh from
        ``entered`` (by default the present estimate with the entry's tolerances)."""
        if entered is None:
            e = self.entered
            entered = EnteredPose(self.pose.x_mm, self.pose.y_mm, self.pose.heading_rad, e.position_tolerance_mm,
                                  e.heading_tolerance_rad)
        self.entered = entered
        self.located = []
        self.pose = entered.pose()
        self.variance_factor = 1.0

    def window(self, x_mm: float, y_mm: float) -> Window:
        """The window for a planned point: the tolerance window until a point is located, then
        placement + 3 sigma of the predicted bearing, capped at the tolerance window."""
        wide = tolerance_window(self.entered, self.pose, x_mm, y_mm, self.placement_mm)
        if not self.registered:
            return wide
        d, bearing, sigma_b = self.pose.predict(x_mm, y_mm)
        half = window_half_width_rad(d, self.placement_mm, sigma_b, N_SIGMA)
        d_tol = N_SIGMA * self.pose.sigma_distance_m(x_mm, y_mm) + self.placement_mm / 1000.0
        if half >= wide.half_width_rad:
            return Window(bearing, d, wide.half_width_rad, min(d_tol, wide.distance_tolerance_m), wide.wide)
        return Window(bearing, d, half, min(d_tol, wide.distance_tolerance_m), False)

    def widened(self, w: Window, x_mm: float, y_mm: float) -> Window:
        """The window of a second search after a miss: three times as wide, at least the tolerance
        window's width (but no more than the full turn); distances the tolerance allows."""
        wide = tolerance_window(self.entered, self.pose, x_mm, y_mm, self.placement_mm)
        half = min(math.pi, max(WIDEN_FACTOR * w.half_width_rad, wide.half_width_rad))
        return Window(w.bearing_rad, w.distance_m, half, max(w.distance_tolerance_m, wide.distance_tolerance_m), True)
