"""Behaviour of the PSD detector optics, its entry/exit events and M1 modulation (sim/optics.py)."""

import math

import numpy as np
import pytest

from sim.optics import (
    BeamEvent,
    Detector,
    DetectorSim,
    LaserParams,
    Modulation,
    angle_resolution_rad,
    beam_events,
    floor_position_m,
    max_head_speed_rad_s,
    measured_frequency_hz,
    modulation_frequency_hz,
    polar_position,
    psd_half_angle_rad,
    spot_on_psd,
    spot_power_fraction,
    sweep_time_s,
    theta_from_frequency,
)

BEARING_RAD = 0.7
RATE_HZ = 500.0


def quiet_detector(**changes) -> Detector:
    """Noise- and jitter-free detector at 1 m, so event times are analytic."""
    base = dict(distance_m=1.0, bearing_rad=BEARING_RAD, noise_h_mm=0.0, noise_v_mm=0.0, latency_jitter_s=0.0)
    return Detector(**{**base, **changes})


def sweep(omega_rad_s: float, duration_s: float, start_offset_rad: float = -0.05):
    """Constant-speed sweep through the bearing at 500 Hz; returns (t_s, theta_head_rad)."""
    t_s = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    return t_s, BEARING_RAD + start_offset_rad + omega_rad_s * t_s


def crossing_times_s(detector: Detector, omega_rad_s: float, start_offset_rad: float = -0.05):
    half_rad = float(psd_half_angle_rad(detector.distance_m, detector.psd.width_mm))
    return (-half_rad - start_offset_rad) / omega_rad_s, (half_rad - start_offset_rad) / omega_rad_s


# ------------------------------------------------------------------------------------ spot position


@pytest.mark.parametrize("distance_m", [0.5, 5.0, 40.0])
@pytest.mark.parametrize("delta_rad", [-2e-4, 0.0, 1e-4, 2.4e-4])
def test_tangential_spot_h_is_l_tan_of_angle_from_bearing(distance_m, delta_rad):
    h_mm, v_mm, _ = spot_on_psd(BEARING_RAD + delta_rad, quiet_detector(distance_m=distance_m))
    assert h_mm == pytest.approx(1000.0 * distance_m * math.tan(delta_rad), abs=1e-9)
    assert v_mm == pytest.approx(0.0, abs=1e-12)


def test_heading_offsets_the_head_angle():
    laser = LaserParams(heading_rad=0.3)
    h_mm, _, on = spot_on_psd(BEARING_RAD - 0.3, quiet_detector(), laser)
    assert on and h_mm == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("distance_m", [0.5, 10.0, 40.0])
def test_spot_is_on_just_inside_and_off_just_outside_the_edges(distance_m):
    det = quiet_detector(distance_m=distance_m)
    edge_rad = math.atan(0.010 / distance_m)
    theta = BEARING_RAD + np.array([-edge_rad, edge_rad]) * (1 - 1e-9)
    outside = BEARING_RAD + np.array([-edge_rad, edge_rad]) * (1 + 1e-6)
    assert spot_on_psd(theta, det)[2].all()
    assert not spot_on_psd(outside, det)[2].any()


def test_beam_pointing_away_from_the_detector_is_off():
    h_mm, _, on = spot_on_psd(BEARING_RAD + math.pi, quiet_detector())
    assert not on and math.isnan(h_mm)


@pytest.mark.parametrize("yaw_rad", [0.2, -0.5, 1.0])
def test_yaw_stretches_h_by_one_over_cos_near_the_centre(yaw_rad):
    delta_rad = 1e-6
    h0, _, _ = spot_on_psd(BEARING_RAD + delta_rad, quiet_detector())
    h_yaw, _, _ = spot_on_psd(BEARING_RAD + delta_rad, quiet_detector(yaw_rad=yaw_rad))
    assert h_yaw / h0 == pytest.approx(1.0 / math.cos(yaw_rad), rel=1e-5)


def test_yawed_psd_matches_exact_intersection():
    yaw_rad, delta_rad, length_m = 0.4, 0.003, 2.0
    h_mm, _, _ = spot_on_psd(BEARING_RAD + delta_rad, quiet_detector(distance_m=length_m, yaw_rad=yaw_rad))
    expected = length_m * math.cos(yaw_rad) * math.tan(delta_rad - yaw_rad) + length_m * math.sin(yaw_rad)
    assert h_mm == pytest.approx(1000.0 * expected, rel=1e-12)


@pytest.mark.parametrize("distance_m", [1.0, 20.0])
def test_laser_plane_tilt_about_x_raises_v_by_l_tan_tilt_towards_plus_y(distance_m):
    tilt_rad = 2e-4
    det = quiet_detector(distance_m=distance_m, bearing_rad=math.pi / 2)
    _, v_mm, _ = spot_on_psd(math.pi / 2, det, LaserParams(tilt_about_x_rad=tilt_rad))
    assert v_mm == pytest.approx(1000.0 * distance_m * math.tan(tilt_rad), rel=1e-9)


def test_laser_plane_tilt_about_y_lowers_the_beam_towards_plus_x():
    tilt_rad = 1e-4
    _, v_mm, _ = spot_on_psd(0.0, quiet_detector(distance_m=10.0, bearing_rad=0.0),
                             LaserParams(tilt_about_y_rad=tilt_rad))
    assert v_mm == pytest.approx(-10_000.0 * math.tan(tilt_rad), rel=1e-9)


def test_centre_height_offsets_v_and_can_miss_the_psd_vertically():
    _, v_mm, on = spot_on_psd(BEARING_RAD, quiet_detector(centre_height_mm=4.0))
    assert v_mm == pytest.approx(-4.0) and on
    assert not spot_on_psd(BEARING_RAD, quiet_detector(centre_height_mm=10.5))[2]


def test_spot_power_fraction_is_half_at_an_edge_and_full_at_the_centre():
    det = quiet_detector()
    fraction = spot_power_fraction(np.array([0.0, 10.0, 30.0]), np.zeros(3), det)
    assert fraction == pytest.approx([1.0, 0.5, 0.0], abs=1e-9)


# ------------------------------------------------------------------------------------------ events


def test_no_entry_when_the_spot_dwells_shorter_than_min_dwell():
    det = quiet_detector()
    omega = 0.8  # crosses the 20 mm at 1 m in 25 ms < 50 ms
    t_s, theta = sweep(omega, 0.5)
    assert beam_events(t_s, theta, det) == []


def test_entry_arrives_after_exactly_dwell_plus_latency_and_exit_follows():
    det = quiet_detector()
    omega = 0.2
    t_in, t_out = crossing_times_s(det, omega)
    events = beam_events(*sweep(omega, 0.8), det)
    assert [e.kind for e in events] == ["entry", "exit"]
    entry, exit_ = events
    assert entry.t_true_s == pytest.approx(t_in, abs=1e-9)
    assert entry.t_detector_s == pytest.approx(t_in + 0.050, abs=1e-9)
    assert entry.t_arrival_s == pytest.approx(t_in + 0.050 + 0.050 + 0.100, abs=1e-9)
    assert exit_.t_true_s == exit_.t_detector_s == pytest.approx(t_out, abs=1e-9)
    assert exit_.t_arrival_s == pytest.approx(t_out + 0.150, abs=1e-9)


def test_event_readings_are_the_spot_position_at_event_time():
    det = quiet_detector()
    omega = 0.2
    t_in, _ = crossing_times_s(det, omega)
    entry, exit_ = beam_events(*sweep(omega, 0.8), det)
    theta_at_entry = BEARING_RAD - 0.05 + omega * (t_in + 0.050)
    assert entry.h_mm == pytest.approx(1000.0 * math.tan(theta_at_entry - BEARING_RAD), abs=1e-6)
    assert exit_.h_mm == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize("extra_latency_s", [0.0, 0.03, 0.25])
def test_latency_shifts_arrival_times_by_the_set_amount(extra_latency_s):
    base = beam_events(*sweep(0.2, 0.8), quiet_detector())
    slow = beam_events(*sweep(0.2, 0.8), quiet_detector(communication_latency_s=0.100 + extra_latency_s))
    shifts = [s.t_arrival_s - b.t_arrival_s for s, b in zip(slow, base, strict=True)]
    assert shifts == pytest.approx([extra_latency_s] * 2, abs=1e-12)


@pytest.mark.parametrize("jitter_kind", ["gaussian", "uniform"])
def test_jitter_is_seeded(jitter_kind):
    det = quiet_detector(latency_jitter_s=0.01, jitter_kind=jitter_kind)
    samples = sweep(0.2, 0.8)
    same = beam_events(*samples, det, seed=3) == beam_events(*samples, det, seed=3)
    other = [e.t_arrival_s for e in beam_events(*samples, det, seed=4)]
    assert same
    assert other != [e.t_arrival_s for e in beam_events(*samples, det, seed=3)]


def test_uniform_jitter_stays_within_its_half_width():
    det = quiet_detector(latency_jitter_s=0.02, jitter_kind="uniform")
    t_s, theta = sweep(0.2, 0.8)
    for seed in range(20):
        for e in beam_events(t_s, theta, det, seed=seed):
            assert 0.13 - 1e-12 <= e.t_arrival_s - e.t_detector_s <= 0.17 + 1e-12


def test_events_never_overtake_each_other():
    det = quiet_detector(latency_jitter_s=0.5, min_dwell_s=0.0)
    t_s = np.arange(0.0, 2.0, 1.0 / RATE_HZ)
    theta = BEARING_RAD + 0.02 * np.sin(2 * math.pi * 3.0 * t_s)  # 12 passes over the PSD
    arrivals = [e.t_arrival_s for e in beam_events(t_s, theta, det, seed=1)]
    assert len(arrivals) == 25 and arrivals == sorted(arrivals)


def test_spot_on_at_the_first_sample_counts_as_entered_then():
    events = beam_events(*sweep(0.05, 0.5, start_offset_rad=0.0), quiet_detector())
    assert events[0].kind == "entry" and events[0].t_true_s == 0.0


def test_unequal_inputs_are_rejected():
    with pytest.raises(ValueError, match="equal-length"):
        beam_events(np.arange(3.0), np.zeros(4), quiet_detector())


# ------------------------------------------------------------------------------------- DetectorSim


def wobble_samples(duration_s: float = 3.0):
    t_s = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    return t_s, BEARING_RAD + 0.015 * np.sin(2 * math.pi * 0.7 * t_s) + 0.004 * np.sin(2 * math.pi * 2.3 * t_s)


@pytest.mark.parametrize("block", [1, 7, 250])
def test_incremental_sim_gives_the_same_events_as_the_batch_function(block):
    det = Detector(distance_m=1.0, bearing_rad=BEARING_RAD, latency_jitter_s=0.01, min_dwell_s=0.03)
    t_s, theta = wobble_samples()
    expected = beam_events(t_s, theta, det, seed=11)
    sim = DetectorSim(det, seed=11)
    got: list[BeamEvent] = []
    for i in range(0, t_s.size, block):
        got += sim.step(t_s[i:i + block], theta[i:i + block]).events
    got += sim.poll(math.inf).events
    assert len(expected) >= 4
    for g, e in zip(got, expected, strict=True):
        assert g.kind == e.kind
        assert [g.t_true_s, g.t_detector_s, g.t_arrival_s, g.h_mm, g.v_mm] == pytest.approx(
            [e.t_true_s, e.t_detector_s, e.t_arrival_s, e.h_mm, e.v_mm], abs=1e-9)


def test_incremental_sim_returns_only_events_that_have_arrived():
    det = quiet_detector()
    t_s, theta = sweep(0.2, 0.8)
    t_in, _ = crossing_times_s(det, 0.2)
    sim = DetectorSim(det)
    for t, th in zip(t_s, theta, strict=True):
        for event in sim.step(t, th).events:
            assert event.t_arrival_s <= t
            if event.kind == "entry":
                assert t - event.t_arrival_s < 1.0 / RATE_HZ
                assert t >= t_in + 0.2


def test_readings_arrive_with_latency_at_the_reading_rate():
    det = quiet_detector()
    t_s, theta = sweep(0.2, 0.8)
    sim = DetectorSim(det, seed=2)
    out = None
    for t, th in zip(t_s[:202], theta[:202], strict=True):  # up to t = 0.402 s
        out = sim.step(t, th)
    reading = out.reading
    assert reading.t_sample_s == pytest.approx(0.25, abs=1e-9)  # 100 Hz grid, 150 ms late
    assert reading.on
    assert reading.h_mm == pytest.approx(1000.0 * math.tan(-0.05 + 0.2 * reading.t_sample_s), abs=1e-6)


def test_readings_are_nan_while_the_spot_is_off():
    sim = DetectorSim(quiet_detector())
    out = sim.step(np.arange(0.0, 0.3, 1.0 / RATE_HZ), np.full(150, BEARING_RAD + 0.5))
    assert not out.reading.on and math.isnan(out.reading.h_mm)


def test_incremental_sim_is_deterministic_given_a_seed():
    det = Detector(distance_m=1.0, bearing_rad=BEARING_RAD)
    t_s, theta = wobble_samples(1.5)

    def run(seed):
        sim = DetectorSim(det, seed=seed)
        outputs = [sim.step(t_s[i:i + 50], theta[i:i + 50]) for i in range(0, t_s.size, 50)]
        return [(out.events, out.reading.t_arrival_s, np.nan_to_num(out.reading.h_mm)) for out in outputs[1:]]

    assert run(5) == run(5)
    assert run(5) != run(6)


# ---------------------------------------------------------------------------------------------- M1


@pytest.mark.parametrize("gate_time_s", [0.001, 0.01, 0.1])
def test_m1_frequency_round_trip_is_within_the_quantization_resolution(gate_time_s):
    modulation = Modulation(gate_time_s=gate_time_s)
    theta = np.linspace(0.01, 2 * math.pi - 0.01, 500)
    f_hz = measured_frequency_hz(theta, modulation, np.random.default_rng(0))
    error = theta_from_frequency(f_hz, modulation) - theta
    assert np.abs(error).max() <= angle_resolution_rad(modulation)
    assert angle_resolution_rad(modulation) == pytest.approx(1.0 / (gate_time_s * modulation.k_hz_per_rad))


def test_m1_measured_frequency_is_a_multiple_of_one_over_the_gate():
    modulation = Modulation(gate_time_s=0.004)
    f_hz = measured_frequency_hz(np.linspace(0, 6, 50), modulation, np.random.default_rng(1))
    assert np.allclose(f_hz * 0.004, np.round(f_hz * 0.004))


def test_m1_modulation_is_linear_in_the_wrapped_head_angle():
    modulation = Modulation(f0_hz=12_000.0, k_hz_per_rad=4_000.0)
    assert modulation_frequency_hz(1.5, modulation) == pytest.approx(18_000.0)
    assert modulation_frequency_hz(1.5 + 2 * math.pi, modulation) == pytest.approx(18_000.0)


def test_m1_modulation_above_nyquist_is_rejected():
    with pytest.raises(ValueError, match="Nyquist"):
        Modulation(f0_hz=20_000.0, k_hz_per_rad=5_000.0)  # 51.4 kHz at 2 pi > 47.5 kHz


# -------------------------------------------------------------------------------------- geometry help


def test_floor_position_round_trip():
    x_m, y_m = floor_position_m(12.0, -2.1)
    distance_m, bearing_rad = polar_position(x_m, y_m)
    assert (distance_m, bearing_rad) == pytest.approx((12.0, -2.1))


@pytest.mark.parametrize(
    ("distance_m", "omega_max_rad_s"),
    [(0.5, 0.800), (1.0, 0.400), (5.0, 0.080), (10.0, 0.040), (20.0, 0.020), (40.0, 0.010)],
)
def test_max_head_speed_reproduces_table_6_3(distance_m, omega_max_rad_s):
    assert max_head_speed_rad_s(distance_m, t_sweep_s=0.050) == pytest.approx(omega_max_rad_s, rel=2e-4)


def test_sweep_time_matches_the_simulated_on_interval():
    det = quiet_detector(distance_m=3.0)
    t_in, t_out = crossing_times_s(det, 0.05)
    assert sweep_time_s(3.0, 0.05) == pytest.approx(t_out - t_in)
    events = beam_events(*sweep(0.05, 1.0, start_offset_rad=-0.01), det)
    assert events[1].t_true_s - events[0].t_true_s == pytest.approx(sweep_time_s(3.0, 0.05), abs=1e-9)
