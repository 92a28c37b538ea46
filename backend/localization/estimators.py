"""Angle and distance estimators of thesis ch. 5 and ch. 7 (M2, S1, S2, S3, M1; span and
sweep-time distance) and ours (bearing from a PSD reading, slope distance), each with its error
model. Plain functions of plain values; ``backend.plans.localize`` feeds them from the log.

Conventions: theta is the encoder head angle, bearing the head angle at which the beam hits the
PSD centre, h the horizontal PSD reading (h = L tan(theta - bearing), tangential face), b the PSD
width. omega > 0 sweeps towards increasing theta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from backend.localization.geometry import PSD_WIDTH_MM

# ------------------------------------------------------------------------------ reference angle


def m2_midpoint_rad(theta_entry_rad: float, theta_exit_rad: float) -> float:
    """M2 (§5.1): midpoint of the head angles recorded at the entry and exit triggers."""
    return 0.5 * (theta_entry_rad + theta_exit_rad)


def m2_bias_rad(omega_rad_s: float, latency_s: float, min_dwell_s: float) -> float:
    """Bias of M2 with angles read when the triggers *arrive*: the entry arrives dwell + latency
    after the true entry, the exit latency after the true exit, so the midpoint lies
    omega (latency + dwell / 2) beyond the PSD centre. (Table 6.3 uses omega * 0.1 s.)"""
    return omega_rad_s * (latency_s + 0.5 * min_dwell_s)


def s1_compensated_rad(theta_at, t_entry_arrival_s: float, t_exit_arrival_s: float, latency_est_s: float,
                       min_dwell_s: float) -> float:
    """S1 (ch. 7): M2 with each trigger moved back to when it happened on the PSD, using the
    logged encoder angle ``theta_at(t)`` (the thesis proposes the estimated speed times the delay;
    the log is exact for any speed profile). Residual: omega * (latency error + jitter)."""
    t_in = t_entry_arrival_s - latency_est_s - min_dwell_s
    t_out = t_exit_arrival_s - latency_est_s
    return m2_midpoint_rad(float(theta_at(t_in)), float(theta_at(t_out)))


def s1_sigma_rad(omega_rad_s: float, jitter_s: float, latency_error_s: float = 0.0) -> float:
    """S1 error: two independent jitters averaged, plus the latency error as a bias (rms sum)."""
    return abs(omega_rad_s) * math.hypot(jitter_s / math.sqrt(2.0), latency_error_s)


def s2_bidirectional_rad(midpoint_forward_rad: float, midpoint_backward_rad: float) -> float:
    """S2 (ch. 7): average of the M2 midpoints of a forward and a backward pass at the same speed;
    the bias omega (latency + dwell/2) changes sign with omega and cancels."""
    return 0.5 * (midpoint_forward_rad + midpoint_backward_rad)


def s2_sigma_rad(omega_rad_s: float, jitter_s: float) -> float:
    """S2 error: four independent jitters, each weighted omega / 4."""
    return abs(omega_rad_s) * jitter_s / 2.0


def s3_speed_rad_s(tolerance_rad: float, latency_s: float, min_dwell_s: float) -> float:
    """S3 (ch. 7): the sweep speed at which the uncompensated M2 bias equals ``tolerance_rad``."""
    return tolerance_rad / (latency_s + 0.5 * min_dwell_s)


def m1_theta_rad(f_hz: float, f0_hz: float, k_hz_per_rad: float) -> float:
    """M1 (§5.1): head angle from the measured modulation frequency f = f0 + k theta."""
    return (f_hz - f0_hz) / k_hz_per_rad


def m1_sigma_rad(k_hz_per_rad: float, gate_s: float, noise_hz: float = 0.0) -> float:
    """M1 error: edge counting quantises f to 1/gate (uniform, /sqrt 12) plus frequency noise.
    The gate must fit inside the on-time, so at speed the gate and the resolution shrink."""
    return math.hypot(1.0 / (gate_s * math.sqrt(12.0)), noise_hz) / k_hz_per_rad


def bearing_from_reading_rad(theta_at_sample_rad, h_mm, distance_m: float):
    """Ours: one PSD reading fixes the bearing, bearing = theta - atan(h / L) (h = L tan(theta -
    bearing)). Error: sigma_h / L plus the encoder's quantisation; L only scales |h| / L."""
    return np.asarray(theta_at_sample_rad) - np.arctan(np.asarray(h_mm) / (1000.0 * distance_m))


# -------------------------------------------------------------------------------------- distance


def span_distance_m(delta_theta_rad, width_mm: float = PSD_WIDTH_MM):
    """Span method, eq 5.3 corrected (docs/thesis-errata.md row 18): L = b / (2 tan(dtheta / 2))."""
    return width_mm / 1000.0 / (2.0 * np.tan(np.asarray(delta_theta_rad, dtype=float) / 2.0))


def thesis_span_distance_m(delta_theta_rad, width_mm: float = PSD_WIDTH_MM):
    """Eq 5.3 as printed, L = 2 b / tan(dtheta / 2): 4x too long (kept to show the erratum)."""
    return 2.0 * width_mm / 1000.0 / np.tan(np.asarray(delta_theta_rad, dtype=float) / 2.0)


def span_sigma_m(distance_m, sigma_delta_theta_rad, width_mm: float = PSD_WIDTH_MM):
    """|dL/d dtheta| sigma = b sigma / (4 sin^2(dtheta/2)) ~ L^2 sigma / b: the relative error
    grows linearly with L (Fig 5.2)."""
    half = np.arctan(width_mm / 2000.0 / np.asarray(distance_m, dtype=float))
    return width_mm / 1000.0 * np.asarray(sigma_delta_theta_rad) / (4.0 * np.sin(half) ** 2)


def sweep_time_distance_m(omega_rad_s, t_on_s, width_mm: float = PSD_WIDTH_MM):
    """Sweep-time method (§5.2): dtheta = omega t_sweep, then the corrected span formula."""
    return span_distance_m(np.abs(np.asarray(omega_rad_s)) * np.asarray(t_on_s), width_mm)


def sweep_time_on_s(t_entry_detector_s: float, t_exit_detector_s: float, min_dwell_s: float) -> float:
    """Time the beam was on, from the detector's own stamps: it decides an entry ``min_dwell_s``
    after the spot arrived and an exit when it leaves, so latency does not enter."""
    return t_exit_detector_s - (t_entry_detector_s - min_dwell_s)


def sweep_time_relative_sigma(omega_rad_s: float, sigma_omega_rad_s: float, t_on_s: float,
                              sigma_t_s: float) -> float:
    """Relative error of L: the relative errors of omega and t_on add in quadrature."""
    return math.hypot(sigma_omega_rad_s / abs(omega_rad_s), sigma_t_s / t_on_s)


@dataclass(frozen=True)
class SlopeFit:
    """Result of the slope method: distance and bearing with 1-sigma errors from the residuals."""

    distance_m: float
    bearing_rad: float
    sigma_distance_m: float
    sigma_bearing_rad: float
    n: int
    rms_residual_mm: float


def slope_fit(theta_rad, h_mm, distance_guess_m: float | None = None) -> SlopeFit:
    """Slope method (ours): while the beam is on the PSD, h = L tan(theta - bearing), so the
    regression of h on the encoder angle gives L ~ dh/dtheta and the bearing where h = 0.

    A constant time offset between h and theta (an unknown latency) at constant speed shifts the
    angles by omega * offset: it biases the bearing, not the slope. Least squares on the exact
    model, started from the linear fit; errors from the Jacobian and the residual rms.
    """
    th, h = np.asarray(theta_rad, dtype=float), np.asarray(h_mm, dtype=float) / 1000.0
    if th.size < 3 or np.ptp(th) <= 0:
        raise ValueError("slope fit needs >= 3 on-PSD readings at different angles")
    slope, intercept = np.polyfit(th, h, 1)
    if slope <= 0:
        raise ValueError("slope fit: h does not increase with theta (not a single PSD crossing)")
    x0 = np.array([slope if distance_guess_m is None else distance_guess_m, -intercept / slope])

    def resid(p):
        return p[0] * np.tan(th - p[1]) - h

    sol = least_squares(resid, x0, x_scale=np.array([x0[0], 1e-3]), method="lm")
    dof = max(th.size - 2, 1)
    rms = math.sqrt(float(np.sum(sol.fun ** 2)) / dof)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * rms ** 2
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), np.inf)
    return SlopeFit(float(sol.x[0]), float(sol.x[1]), float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1])),
                    int(th.size), 1000.0 * rms)


def slope_relative_sigma(distance_m: float, n: int, theta_span_rad: float, sigma_h_mm: float,
                         sigma_theta_rad: float) -> float:
    """Error model of the slope method for n readings spread evenly over ``theta_span_rad``:
    sigma(L)/L = sqrt(sigma_h^2 + (L sigma_theta)^2) / (L std(theta) sqrt(n)), with std(theta) =
    span / sqrt(12) and sigma_theta the encoder's quantisation (count / sqrt 12)."""
    sd_theta = theta_span_rad / math.sqrt(12.0)
    noise_m = math.hypot(sigma_h_mm / 1000.0, distance_m * sigma_theta_rad)
    return noise_m / (distance_m * sd_theta * math.sqrt(n))
