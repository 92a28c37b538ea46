"""Rough setup's windows after registration follow how well the detector was really placed: the
located points' scatter about the registered pose scales the pose covariance (never up)."""

import math

import numpy as np

from backend.localization.setup import MIN_SCATTER_POINTS, EnteredPose, PoseTracker

TX = (500.0, -300.0, 0.3)  # the true pose: x_mm, y_mm, heading_rad
GRID = [(x, y) for x in (4000.0, 9000.0, 14000.0) for y in (2000.0, 7000.0, 12000.0)]
PLACEMENT_MM = 50.0  # the plan's tolerance


def located(rng, placement_mm: float):
    """Planned point, and the distance and bearing of where the detector really stood (uniform in a disc)."""
    out = []
    for x, y in GRID:
        r, a = placement_mm * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        px, py = x + r * math.cos(a), y + r * math.sin(a)
        dx, dy = px - TX[0], py - TX[1]
        out.append((x, y, math.hypot(dx, dy) / 1000.0, math.atan2(dy, dx) - TX[2]))
    return out


def tracker_after(points) -> PoseTracker:
    entered = EnteredPose(TX[0] + 200.0, TX[1] - 150.0, TX[2] + 0.1, 300.0, 0.26)
    t = PoseTracker(entered, placement_mm=PLACEMENT_MM)
    for p in points:
        t.add(*p)
    return t


def test_careful_placement_narrows_the_windows_and_they_still_hold_the_next_point():
    rng = np.random.default_rng(7)
    pts = located(rng, placement_mm=10.0)  # far better than the 50 mm the plan assumes
    few, many = tracker_after(pts[:MIN_SCATTER_POINTS - 1]), tracker_after(pts)
    assert few.variance_factor == 1.0  # too few points to judge the scatter
    assert many.variance_factor < 0.5
    nxt = (19000.0, 16000.0)
    w = many.window(*nxt)
    assert not w.wide
    dx, dy = nxt[0] - TX[0], nxt[1] - TX[1]
    true_bearing = math.atan2(dy, dx) - TX[2]
    assert abs(w.bearing_rad - true_bearing) < w.half_width_rad  # the point still lies inside


def test_placement_as_bad_as_the_tolerance_keeps_the_tolerance_covariance():
    rng = np.random.default_rng(8)
    t = tracker_after(located(rng, placement_mm=PLACEMENT_MM))
    assert t.variance_factor == 1.0  # the upper bound of the scatter reaches the assumed sigma: no shrinking
