"""Geometry of a beam sweeping a PSD: how fast the head may sweep, how wide a search window is,
and the dwell-limited lower bound of a search.

The PSD (b = 20 mm wide, thesis §5.1) at distance L subtends 2 atan(b / 2L) (docs/thesis-errata.md
row 18). A beam sweeping at omega stays on it for t_on = 2 atan(b / 2L) / omega (eq 5.1, exact
form); the detector reports an entry only after ``min_dwell_s`` on the PSD and a reading only
every 1/rate, so a sweep is detectable only if t_on >= max(dwell, 1/rate when readings are
needed). ``safety`` < 1 keeps a margin for speed ripple of the velocity loop.
"""

from __future__ import annotations

import math

import numpy as np

PSD_WIDTH_MM = 20.0


def half_angle_rad(distance_m, width_mm: float = PSD_WIDTH_MM):
    """Half the angle the PSD subtends: atan((b/2) / L) (tangential face)."""
    return np.arctan(width_mm / 2000.0 / np.asarray(distance_m, dtype=float))


def dwell_limited_speed_rad_s(distance_m, min_dwell_s: float, width_mm: float = PSD_WIDTH_MM,
                              safety: float = 1.0):
    """Fastest sweep that keeps the beam on the PSD for ``min_dwell_s`` (eq 5.1, Table 6.3)."""
    return safety * 2.0 * half_angle_rad(distance_m, width_mm) / max(min_dwell_s, 1e-6)


def search_lower_bound_s(range_rad: float, worst_distance_m: float, min_dwell_s: float,
                         width_mm: float = PSD_WIDTH_MM) -> float:
    """Dwell-limited lower bound of a cold search: ``range_rad`` at the fastest sweep the dwell
    allows at the worst-case (largest) distance. Acceleration, latency and centring excluded."""
    return float(range_rad / dwell_limited_speed_rad_s(worst_distance_m, min_dwell_s, width_mm))


def window_half_width_rad(distance_m: float, placement_tol_mm: float, pose_sigma_rad: float = 0.0,
                          n_sigma: float = 3.0) -> float:
    """Angular half-width of a grid-prior search window: the placement tolerance seen from the
    transmitter plus ``n_sigma`` of the predicted bearing's uncertainty (pose registration)."""
    return math.atan(placement_tol_mm / 1000.0 / distance_m) + n_sigma * pose_sigma_rad


def beam_offset_mm(theta_head_rad, bearing_rad, distance_m):
    """Horizontal PSD position of the beam centre, h = L tan(theta - bearing) (tangential face)."""
    return 1000.0 * np.asarray(distance_m) * np.tan(np.asarray(theta_head_rad) - bearing_rad)


def wrap_rad(angle_rad):
    """Angle wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle_rad, dtype=float)))
