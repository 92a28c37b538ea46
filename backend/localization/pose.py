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

Rough setup (issue 10): the operator's entered pose is a prior, (x, y, psi) within stated
tolerances. ``register_pose(..., prior=, prior_sigma=)`` adds it as three more residuals
(x - x0) / s_x, (y - y0) / s_y, wrap(psi - psi0) / s_psi (a heading of unknown value: no heading
term), so that one located point already fixes the heading and leaves the position free only
along the circle of radius L_1 round it, within the prior; two or three points fix the pose.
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

    def sigma_distance_m(self, x_mm: float, y_mm: float) -> float:
        """1-sigma error of the predicted distance to a planned floor point (m)."""
        dx, dy = x_mm - self.x_mm, y_mm - self.y_mm
        r = max(math.hypot(dx, dy), 1e-9)
        jac = np.array([-dx / r, -dy / r, 0.0])
        return float(math.sqrt(max(jac @ self.cov @ jac, 0.0))) / 1000.0


def _residuals(p, pts_mm, dist_mm, bearing_rad, s_l_mm, s_b_rad, prior=None):
    dx, dy = pts_mm[:, 0] - p[0], pts_mm[:, 1] - p[1]
    r_l = (np.hypot(dx, dy) - dist_mm) / s_l_mm
    r_b = wrap_rad(np.arctan2(dy, dx) - p[2] - bearing_rad) / s_b_rad
    if prior is None:
        return np.concatenate([r_l, r_b])
    x0, s0 = prior
    r_p = [(p[0] - x0[0]) / s0[0], (p[1] - x0[1]) / s0[1]]
    if math.isfinite(s0[2]):
        r_p.append(float(wrap_rad(p[2] - x0[2])) / s0[2])
    return np.concatenate([r_l, r_b, r_p])


def _heading_from_position(pts_mm, dist_mm, bearing_rad, x_mm: float, y_mm: float) -> float:
    """Heading that makes the located bearings agree with a transmitter at (x, y): the circular
    mean of atan2(P_i - T) - beta_i."""
    az = np.arctan2(pts_mm[:, 1] - y_mm, pts_mm[:, 0] - x_mm) - bearing_rad
    return float(np.angle(np.mean(np.exp(1j * az))))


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
                  placement_sigma_mm: float = 0.0, guess: Pose | None = None, prior: Pose | None = None,
                  prior_sigma: tuple[float, float, float] | None = None) -> Pose:
    """Least-squares pose from >= 3 located points (2 determine it only with ranges and bearings
    both; 3 make it over-determined and give a meaningful covariance). With ``prior`` (the
    entered pose) and ``prior_sigma`` (s_x_mm, s_y_mm, s_heading_rad; inf: heading unknown) one
    located point is enough."""
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    dist_mm = 1000.0 * np.asarray(distances_m, dtype=float)
    bearing = np.asarray(bearings_rad, dtype=float)
    need = 1 if prior is not None else 2
    if pts.shape[0] < need or dist_mm.shape != (pts.shape[0],) or bearing.shape != dist_mm.shape:
        raise ValueError(f"register_pose needs >= {need} points with one distance and one bearing each")
    prior_args = None
    if prior is not None:
        if prior_sigma is None or min(prior_sigma[:2]) <= 0 or prior_sigma[2] <= 0:
            raise ValueError("register_pose: prior_sigma must be three positive sigmas (x_mm, y_mm, heading_rad)")
        heading0 = prior.heading_rad
        if not math.isfinite(prior_sigma[2]) or not math.isfinite(heading0):
            heading0 = _heading_from_position(pts, dist_mm, bearing, prior.x_mm, prior.y_mm)
        prior_args = (np.array([prior.x_mm, prior.y_mm, heading0]), tuple(float(v) for v in prior_sigma))
        if guess is None:
            guess = Pose(prior.x_mm, prior.y_mm, heading0, prior.cov)
    s_l = np.sqrt((1000.0 * np.broadcast_to(sigma_distance_m, dist_mm.shape)) ** 2 + placement_sigma_mm ** 2)
    s_b = np.sqrt(np.broadcast_to(sigma_bearing_rad, dist_mm.shape) ** 2 + (placement_sigma_mm / dist_mm) ** 2)
    x0 = (np.array([guess.x_mm, guess.y_mm, guess.heading_rad]) if guess is not None
          else _initial_guess(pts, dist_mm, bearing))
    if not math.isfinite(x0[2]):
        x0[2] = _heading_from_position(pts, dist_mm, bearing, x0[0], x0[1])
    sol = least_squares(_residuals, x0, args=(pts, dist_mm, bearing, s_l, s_b, prior_args), method="lm",
                        x_scale=np.array([100.0, 100.0, 1e-3]))
    dof = max(sol.fun.size - 3, 1)
    chi2 = float(np.sum(sol.fun ** 2)) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    return Pose(float(sol.x[0]), float(sol.x[1]), float(wrap_rad(sol.x[2])), cov, math.sqrt(chi2))
