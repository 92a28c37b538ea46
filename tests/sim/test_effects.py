"""Each unmodelled effect alone shows its signature."""

import numpy as np
import pytest

from sim.effects import (
    CATALOG,
    EFFECT_TYPES,
    BackEmfRipple,
    Backlash,
    CoggingTorque,
    CoulombFriction,
    CurrentSensorNoise,
    CurrentSensorOffset,
    EncoderQuantization,
    InertiaMismatch,
    InputDeadzone,
    InputDelay,
    InputSaturation,
    Rig,
    StribeckFriction,
    ViscousMismatch,
    make_effect,
)
from sim.params import CONTROL_PERIOD_S, NOMINAL, dc_gain_head_rad_s_per_v
from sim.plant import Plant
from sim.rig import volts_to_motor_torque_nm

K_HEAD = dc_gain_head_rad_s_per_v(NOMINAL)


def run(effect, u, seed=0):
    return Plant(Rig(effects=(effect,)), seed=seed).run(np.asarray(u, dtype=float))


def test_catalog_names_are_the_contract():
    assert CATALOG == (
        "coulomb_friction", "stribeck_friction", "viscous_mismatch", "backlash", "input_deadzone",
        "input_saturation", "input_delay", "encoder_quantization", "cogging_torque", "inertia_mismatch",
        "current_sensor_offset",
    )
    assert set(CATALOG) <= set(EFFECT_TYPES)


def test_unknown_effect_is_named_in_the_error():
    with pytest.raises(ValueError, match="unknown effect 'friction'"):
        make_effect("friction")


@pytest.mark.parametrize("volts, moves", [(1.90, False), (2.00, True)])
def test_stribeck_stiction_no_motion_below_static_level(volts, moves):
    eff = StribeckFriction(coulomb_nm=volts_to_motor_torque_nm(0.25), static_nm=volts_to_motor_torque_nm(1.95),
                           stribeck_velocity_rad_s=85.0)
    tr = run(eff, np.full(500, volts))
    travelled = abs(tr["theta_head_true_rad"][-1])
    assert bool(travelled > 1e-3) is moves
    if not moves:
        assert travelled == 0.0


@pytest.mark.parametrize("volts, moves", [(0.45, False), (0.55, True)])
def test_coulomb_no_motion_below_friction_torque(volts, moves):
    tr = run(CoulombFriction(torque_nm=volts_to_motor_torque_nm(0.5)), np.full(400, volts))
    assert bool(abs(tr["theta_head_true_rad"][-1]) > 1e-4) is moves


def test_coulomb_offsets_steady_speed_by_friction_voltage():
    tr = run(CoulombFriction(torque_nm=volts_to_motor_torque_nm(0.5)), np.full(600, 2.0))
    assert tr["omega_head_true_rad_s"][-1] == pytest.approx(K_HEAD * 1.5, rel=1e-3)


def test_stribeck_speed_curve_rises_towards_low_speed():
    """Steady speed deficit from the linear line is larger at low voltage (Stribeck hump)."""
    eff = StribeckFriction(coulomb_nm=volts_to_motor_torque_nm(0.25), static_nm=volts_to_motor_torque_nm(1.95),
                           stribeck_velocity_rad_s=85.0)
    deficits = []
    for v in (3.0, 0.9):
        u = np.concatenate([np.full(200, 3.0), np.full(600, v)])  # start moving, then settle at v
        w = run(eff, u)["omega_head_true_rad_s"][-1]
        deficits.append(K_HEAD * (v - 0.25) - w)
    assert deficits[1] > deficits[0] > -1e-9


def test_backlash_dead_band_motor_travels_the_play_before_head_moves():
    width = 4e-3
    p = Plant(Rig(effects=(Backlash(width_head_rad=width),)))
    p.x[1] = 0.5 * width * NOMINAL.gear_ratio  # at rest, motor side on the + flank of the play
    p.x[5] = 1.0
    head0, motor0 = p.theta_head_rad, p.x[1] / NOMINAL.gear_ratio
    travel_before = travel_at_start = None
    for _ in range(300):
        before = motor0 - p.x[1] / NOMINAL.gear_ratio
        p.step(-0.5)
        if travel_at_start is None and abs(p.theta_head_rad - head0) > 1e-9:
            travel_before, travel_at_start = before, motor0 - p.x[1] / NOMINAL.gear_ratio
    assert p.theta_head_rad < head0 - 0.05
    # the head starts moving in the control period in which the motor side closes the play
    assert travel_before <= width <= travel_at_start


def test_delay_shifts_the_response_by_the_set_time():
    u = np.concatenate([np.zeros(20), np.full(200, 2.0)])
    base = Plant(Rig()).run(u)["theta_head_true_rad"]
    delayed = run(InputDelay(delay_s=0.010), u)["theta_head_true_rad"]
    shift = int(round(0.010 / CONTROL_PERIOD_S))
    np.testing.assert_allclose(delayed[shift:], base[:-shift], atol=1e-12)


def test_encoder_quantization_steps_on_its_grid():
    enc = EncoderQuantization(counts_per_rev=512, location="motor")
    tr = run(enc, np.full(300, 1.0))
    q_head = enc.head_resolution_rad()
    counts = tr["theta_rad"] / q_head
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    err = tr["theta_head_true_rad"] - tr["theta_rad"]
    assert np.all(err >= -1e-12) and np.all(err < q_head + 1e-12)
    assert len(np.unique(counts)) > 10


def test_encoder_at_head_uses_head_counts():
    enc = EncoderQuantization(counts_per_rev=4096, location="head")
    tr = run(enc, np.full(300, 1.0))
    q = 2 * np.pi / 4096
    np.testing.assert_allclose(tr["theta_rad"] / q, np.round(tr["theta_rad"] / q), atol=1e-6)


def test_encoder_location_is_checked():
    with pytest.raises(ValueError, match="encoder location"):
        Rig(effects=(EncoderQuantization(location="gear"),)).config_vector(0.002)


def test_saturation_clips_the_terminal_voltage():
    tr = run(InputSaturation(limit_v=2.0), np.full(600, 5.0))
    assert np.max(tr["voltage_terminal_v"]) == pytest.approx(2.0)
    assert tr["omega_head_true_rad_s"][-1] == pytest.approx(2.0 * K_HEAD, rel=1e-3)


@pytest.mark.parametrize("cmd, expected", [(0.2, 0.0), (-0.2, 0.0), (1.0, 0.7), (-1.0, -0.7)])
def test_deadzone_removes_small_commands(cmd, expected):
    tr = run(InputDeadzone(voltage_v=0.3), np.full(10, cmd))
    assert tr["voltage_terminal_v"][-1] == pytest.approx(expected)


def test_cogging_makes_speed_ripple_at_its_spatial_frequency():
    eff = CoggingTorque(amplitude_nm=2e-4, periods_per_rev=6)
    tr = run(eff, np.full(3000, 0.5))
    w = tr["omega_head_true_rad_s"][1000:]
    mean_w_motor = np.mean(w) * NOMINAL.gear_ratio
    f_expected = 6 * mean_w_motor / (2 * np.pi)
    spec = np.abs(np.fft.rfft(w - w.mean()))
    freqs = np.fft.rfftfreq(w.size, CONTROL_PERIOD_S)
    assert f_expected < 250  # below Nyquist at 0.5 V
    assert freqs[np.argmax(spec)] == pytest.approx(f_expected, rel=0.05)


def test_inertia_mismatch_scales_time_constant():
    tr = run(InertiaMismatch(scale=2.0), np.ones(600))
    w = tr["omega_head_true_rad_s"]
    t63 = np.interp(0.632 * w[-1], w, tr["t_s"])
    assert t63 == pytest.approx(0.040, rel=0.05)


def test_viscous_mismatch_changes_dc_gain_as_closed_form():
    tr = run(ViscousMismatch(scale=2.0), np.ones(800))
    p = NOMINAL.with_changes(viscous_damping_nm_s_per_rad=2 * NOMINAL.viscous_damping_nm_s_per_rad)
    assert tr["omega_head_true_rad_s"][-1] == pytest.approx(dc_gain_head_rad_s_per_v(p), rel=1e-3)


def test_current_sensor_offset_biases_the_reading():
    tr = run(CurrentSensorOffset(offset_a=0.02), np.full(100, 1.0))
    np.testing.assert_allclose(tr["current_a"] - tr["current_true_a"], 0.02, atol=1e-12)


def test_current_sensor_noise_has_the_set_spread():
    tr = run(CurrentSensorNoise(std_a=0.01), np.full(4000, 1.0), seed=5)
    assert np.std(tr["current_a"] - tr["current_true_a"]) == pytest.approx(0.01, rel=0.05)


def test_back_emf_ripple_appears_in_the_current():
    smooth = Plant(Rig()).run(np.full(1000, 0.3))
    rippled = run(BackEmfRipple(relative_amplitude=0.1, segments=14), np.full(1000, 0.3))
    assert np.std(rippled["current_a"][500:]) > 10 * (np.std(smooth["current_a"][500:]) + 1e-9)


def test_effect_listed_twice_is_refused():
    with pytest.raises(ValueError, match="listed twice"):
        Rig(effects=(CoulombFriction(), CoulombFriction()))


def test_params_are_the_parameters_only():
    assert CoulombFriction(torque_nm=1e-4).params() == {"torque_nm": 1e-4}


def test_backlash_sensor_side_head_reads_the_lost_motion_motor_side_does_not():
    width = 4e-3
    readings = {}
    for sensor in ("motor", "head"):
        p = Plant(Rig(effects=(Backlash(width_head_rad=width, sensor=sensor, head_inertia_fraction=0.3),)))
        p.x[1] = 0.5 * width * NOMINAL.gear_ratio  # at rest on the + flank
        p.x[5] = 1.0
        r0 = p.step(0.0).theta_rad
        readings[sensor] = [p.step(-0.5).theta_rad - r0 for _ in range(4)]
    # reversing: the motor-side sensor moves at once, the head-side one waits while the play closes
    assert readings["motor"][-1] < -1e-5
    assert max(abs(v) for v in readings["head"]) < 0.1 * abs(readings["motor"][-1])
    with pytest.raises(ValueError, match="sensor"):
        Rig(effects=(Backlash(sensor="middle"),)).config_vector(0.002)
