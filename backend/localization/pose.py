"""Pose registration (ours): the transmitter's floor position and heading from located points.

A job's grid says where each detector point should stand (floor frame, mm). Once three or more
points have been located — each gives a measured distance L_i and a head-angle bearing beta_i —
the transmitter pose (x_t, y_t, psi) follows by weighted least squares on

    L_i = |P_i - T|,    beta_i = atan2(P_i - T) - psi,

the classical resection with ranges. Bearings are measured to a few microradians but the
points themselves stand only within the placement tolerance of their planned positions, so
both residuals carry the placement error: sigma_beta^2 = s_beta^2 + (s_p / L)^2,
sigma_L^2 = s_L^2 + s_p^2. The result predicts the bearing and distance of the next points
with their 1-sigma errors, which size the next search windows (geometry.window_half_width_rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from backend.localization.geometry import wrap_rad


@dataclass(frozen=True)
class Pose:
    """Transmitter pose on the grid: position (mm), heading of head angle 0 (rad), covariance
    of (x_mm, y_mm, heading_rad)."""

    x_mm: float
    y_mm: float
    heading_rad: float
    cov: np.ndarray
    rms_normalised: float = 0.0

    def predict(self, x_mm: float, y_mm: float) -> tuple[float, float, float]:
        """(distance_m, bearing_rad, sigma_bearing_rad) of a planned floor point."""
        dx, dy = x_mm - self.x_mm, y_mm - self.y_mm
        r2 = dx * dx + dy * dy
        bearing = float(wrap_rad(math.atan2(dy, dx) - self.heading_rad))
        # d beta / d (x_t, y_t, psi) = (dy / r^2, -dx / r^2, -1)
        jac = np.array([dy / r2, -dx / r2, -1.0])
        return math.sqrt(r2) / 1000.0, bearing, float(math.sqrt(max(jac @ self.cov @ jac, 0.0)))


def _residuals(p, pts_mm, dist_mm, bearing_rad, s_l_mm, s_b_rad):
    dx, dy = pts_mm[:, 0] - p[0], pts_mm[:, 1] - p[1]
    r_l = (np.hypot(dx, dy) - dist_mm) / s_l_mm
    r_b = wrap_rad(np.arctan2(dy, dx) - p[2] - bearing_rad) / s_b_rad
    return np.concatenate([r_l, r_b])


def _initial_guess(pts_mm, dist_mm, bearing_rad) -> np.ndarray:
    """Scan the heading: for each psi every point implies a transmitter position; take the psi
    where they agree best."""
    best = None
    for psi in np.linspace(-math.pi, math.pi, 721, endpoint=False):
        az = bearing_rad + psi
        tx = pts_mm[:, 0] - dist_mm * np.cos(az)
        ty = pts_mm[:, 1] - dist_mm * np.sin(az)
        spread = float(np.var(tx) + np.var(ty))
        if best is None or spread < best[0]:
            best = (spread, np.array([tx.mean(), ty.mean(), psi]))
    return best[1]


def register_pose(points_mm, distances_m, bearings_rad, sigma_distance_m=0.002, sigma_bearing_rad=5e-6,
                  placement_sigma_mm: float = 0.0, guess: Pose | None = None) -> Pose:
    """Least-squares pose from >= 3 located points (2 determine it only with ranges and bearings
    both; 3 make it over-determined and give a meaningful covariance)."""
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    dist_mm = 1000.0 * np.asarray(distances_m, dtype=float)
    bearing = np.asarray(bearings_rad, dtype=float)
    if pts.shape[0] < 2 or dist_mm.shape != (pts.shape[0],) or bearing.shape != dist_mm.shape:
        raise ValueError("register_pose needs >= 2 points with one distance and one bearing each")
    s_l = np.sqrt((1000.0 * np.broadcast_to(sigma_distance_m, dist_mm.shape)) ** 2 + placement_sigma_mm ** 2)
    s_b = np.sqrt(np.broadcast_to(sigma_bearing_rad, dist_mm.shape) ** 2 + (placement_sigma_mm / dist_mm) ** 2)
    x0 = (np.array([guess.x_mm, guess.y_mm, guess.heading_rad]) if guess is not None
          else _initial_guess(pts, dist_mm, bearing))
    sol = least_squares(_residuals, x0, args=(pts, dist_mm, bearing, s_l, s_b), method="lm",
                        x_scale=np.array([100.0, 100.0, 1e-3]))
    dof = max(sol.fun.size - 3, 1)
    chi2 = float(np.sum(sol.fun ** 2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    return Pose(float(sol.x[0]), float(sol.x[1]), float(wrap_rad(sol.x[2])), cov, math.sqrt(chi2))
