"""Estimators on analytic cases: each recovers the truth it was built from, and its error model
predicts its scatter."""

import math

import numpy as np
import pytest

from backend.localization import estimators as est
from backend.localization.geometry import dwell_limited_speed_rad_s, half_angle_rad, search_lower_bound_s


@pytest.mark.parametrize("distance_m", [0.5, 5.0, 40.0])
def test_corrected_span_formula_inverts_the_psd_angle(distance_m):
    span = 2 * half_angle_rad(distance_m)
    assert est.span_distance_m(span) == pytest.approx(distance_m, rel=1e-12)
    assert est.thesis_span_distance_m(span) == pytest.approx(4 * distance_m, rel=1e-12)  # errata row 18


def test_span_error_grows_with_the_square_of_the_distance():
    ratio = est.span_sigma_m(40.0, 1e-6) / est.span_sigma_m(20.0, 1e-6)
    assert ratio == pytest.approx(4.0, rel=1e-3)


def test_sweep_time_method_recovers_the_distance():
    omega, distance_m = 0.008, 40.0
    t_on = 2 * half_angle_rad(distance_m) / omega
    assert est.sweep_time_distance_m(omega, t_on) == pytest.approx(distance_m, rel=1e-12)
    assert est.sweep_time_on_s(t_entry_detector_s=1.05, t_exit_detector_s=1.0625, min_dwell_s=0.05) == \
        pytest.approx(0.0625)


def test_sweep_time_error_adds_relative_errors_in_quadrature():
    assert est.sweep_time_relative_sigma(0.01, 3e-4, 0.05, 2e-3) == pytest.approx(0.05)


def test_slope_fit_recovers_distance_and_bearing():
    theta = np.linspace(0.3 - 2e-4, 0.3 + 2e-4, 25)
    h_mm = 1000 * 40.0 * np.tan(theta - 0.30001)
    fit = est.slope_fit(theta, h_mm)
    assert fit.distance_m == pytest.approx(40.0, rel=1e-9)
    assert fit.bearing_rad == pytest.approx(0.30001, abs=1e-12)


def test_slope_method_is_unbiased_under_a_constant_latency():
    """h sampled at t, angle taken at t - latency (arrival time minus a wrong latency): at constant
    speed only the bearing moves (by omega * latency), never the slope."""
    omega, bearing, distance_m, latency_s = 0.004, 0.1, 40.0, 0.150
    t = np.arange(0.0, 0.1, 0.01)
    theta_true = bearing - 2e-4 + omega * t
    h_mm = 1000 * distance_m * np.tan(theta_true - bearing)
    theta_logged = bearing - 2e-4 + omega * (t - latency_s)
    fit = est.slope_fit(theta_logged, h_mm)
    assert fit.distance_m == pytest.approx(distance_m, rel=1e-9)
    assert fit.bearing_rad == pytest.approx(bearing - omega * latency_s, abs=1e-12)


def test_slope_error_model_predicts_the_scatter_of_quantised_angles():
    rng = np.random.default_rng(1)
    distance_m, q = 40.0, 5.17e-6
    fits = []
    for _ in range(400):
        theta = rng.uniform(-2e-4, 2e-4, 20)  # readings at random phases of the encoder count
        h = 1000 * distance_m * np.tan(theta) + 0.01 * rng.standard_normal(20)
        fits.append(est.slope_fit(np.floor(theta / q) * q + q / 2, h).distance_m)
    predicted = est.slope_relative_sigma(distance_m, 20, 4e-4, 0.01, q / math.sqrt(12))
    assert np.std(fits) / distance_m == pytest.approx(predicted, rel=0.25)


def test_slope_fit_refuses_too_few_points():
    with pytest.raises(ValueError, match=">= 3 on-PSD readings"):
        est.slope_fit([0.0, 1e-4], [0.0, 4.0])


def test_m2_midpoint_is_biased_by_latency_and_half_the_dwell():
    omega, latency, dwell, centre = 0.01, 0.15, 0.05, 0.2
    half = half_angle_rad(40.0)
    theta_entry = centre - half + omega * (dwell + latency)
    theta_exit = centre + half + omega * latency
    bias = est.m2_bias_rad(omega, latency, dwell)
    assert est.m2_midpoint_rad(theta_entry, theta_exit) - centre == pytest.approx(bias)


def test_s2_cancels_a_constant_latency():
    omega, latency, dwell, centre = 0.01, 0.15, 0.05, 0.2
    forward = centre + est.m2_bias_rad(omega, latency, dwell)
    backward = centre + est.m2_bias_rad(-omega, latency, dwell)
    assert est.s2_bidirectional_rad(forward, backward) == pytest.approx(centre, abs=1e-15)


def test_s1_moves_the_triggers_back_by_the_latency():
    omega, latency, dwell, centre, half = 0.01, 0.15, 0.05, 0.2, half_angle_rad(40.0)
    t_in = 1.0

    def theta_at(t):
        return centre - half + omega * (np.asarray(t) - t_in)

    t_out = t_in + 2 * half / omega
    got = est.s1_compensated_rad(theta_at, t_in + dwell + latency, t_out + latency, latency, dwell)
    assert got == pytest.approx(centre, abs=1e-12)


def test_s3_speed_meets_its_tolerance():
    omega = est.s3_speed_rad_s(1e-4, 0.15, 0.05)
    assert est.m2_bias_rad(omega, 0.15, 0.05) == pytest.approx(1e-4)


def test_m1_inverts_the_modulation_and_its_resolution_is_one_count():
    assert est.m1_theta_rad(10_000 + 5_000 * 0.7, 10_000, 5_000) == pytest.approx(0.7)
    assert est.m1_sigma_rad(5_000, 0.01) == pytest.approx(1 / (0.01 * 5_000 * math.sqrt(12)))


def test_bearing_from_one_reading():
    assert est.bearing_from_reading_rad(0.3, 1000 * 40 * math.tan(1e-4), 40.0) == pytest.approx(0.3 - 1e-4)


def test_dwell_limited_speed_reproduces_table_6_3():
    assert dwell_limited_speed_rad_s(40.0, 0.05) == pytest.approx(0.010, rel=1e-3)
    assert dwell_limited_speed_rad_s(0.5, 0.05) == pytest.approx(0.800, rel=1e-3)
    assert search_lower_bound_s(math.pi / 2, 40.0, 0.05) == pytest.approx(157.08, rel=1e-3)
