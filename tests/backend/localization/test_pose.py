"""Pose registration: three located points give back the transmitter's pose."""

import math

import numpy as np
import pytest

from backend.localization.pose import register_pose

TX = (1234.0, -567.0, 0.4)  # x_mm, y_mm, heading_rad


def _observe(points, rng=None, s_l=0.0, s_b=0.0):
    d, b = [], []
    for x, y in points:
        dx, dy = x - TX[0], y - TX[1]
        d.append(math.hypot(dx, dy) / 1000 + (s_l * rng.standard_normal() if rng else 0.0))
        b.append(math.atan2(dy, dx) - TX[2] + (s_b * rng.standard_normal() if rng else 0.0))
    return d, b


POINTS = [(30000.0, 5000.0), (10000.0, 25000.0), (-5000.0, 20000.0)]


def test_pose_registration_recovers_a_known_pose():
    d, b = _observe(POINTS)
    pose = register_pose(POINTS, d, b)
    assert (pose.x_mm, pose.y_mm) == pytest.approx(TX[:2], abs=1e-3)
    assert pose.heading_rad == pytest.approx(TX[2], abs=1e-9)


def test_registered_pose_predicts_the_next_point_within_its_error():
    rng = np.random.default_rng(3)
    d, b = _observe(POINTS, rng, s_l=0.01, s_b=5e-6)
    pose = register_pose(POINTS, d, b, sigma_distance_m=0.01, sigma_bearing_rad=5e-6)
    nxt = (25000.0, 30000.0)
    distance_m, bearing, sigma = pose.predict(*nxt)
    true_d, true_b = _observe([nxt])
    assert distance_m == pytest.approx(true_d[0], abs=0.05)
    assert abs(bearing - true_b[0]) < 4 * sigma + 1e-9
    assert sigma < 1e-4


def test_pose_registration_needs_points():
    with pytest.raises(ValueError, match=">= 2 points"):
        register_pose([(0.0, 1000.0)], [1.0], [0.0])
