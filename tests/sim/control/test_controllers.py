import math

import control as ct
import numpy as np
import pytest
from scipy import signal

from sim.control import (
    CONTROLLER_NAMES,
    ControlInput,
    Controller,
    make_controller,
    min_time_bound_s,
    run_closed_loop,
    shortest_path_error_rad,
    step_metrics,
)
from sim.control.bound import bang_bang_reduced
from sim.control.filters import EmaVelocity, SosFilter, cheby2_sos, ema_frequency_response
from sim.control.lqi import Q_EQ_4_31, R_EQ_4_31, augmented_model, closed_loop_poles, lqi_gains
from sim.control.metrics import itae_simpson
from sim.control.pid import TABLE_4_2_ITAE, CascadePID
from sim.control.robustness import meets_targets, monte_carlo
from sim.plant import Plant
from sim.rig import reference_rig


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_every_named_controller_follows_the_protocol(name):
    c = make_controller(name)
    assert isinstance(c, Controller) and c.name == name
    c.reset(0.0)
    u = c.update(ControlInput(t_s=0.0, theta_rad=0.0, current_a=0.0, theta_ref_rad=3.0, omega_ref_rad_s=0.5))
    assert abs(u) <= 6.0


def test_unknown_controller_is_rejected():
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("bang")


def test_lqi_gains_equal_python_control_dlqr():
    a, b = augmented_model()
    k_ref, _, _ = ct.dlqr(a, b, Q_EQ_4_31, R_EQ_4_31)
    k, _, _ = lqi_gains()
    np.testing.assert_allclose(k, np.ravel(k_ref), rtol=1e-12)
    assert make_controller("lqi").k_theta == pytest.approx(k[1])


def test_lqi_integral_gain_is_sqrt_q_over_r_not_eq_4_32():
    k, _, _ = lqi_gains()
    assert -k[3] == pytest.approx(math.sqrt(1.5 / 0.1), rel=5e-3)  # eq 4.32 prints 12.19


def test_lqi_closed_loop_poles_inside_unit_circle():
    assert np.max(np.abs(closed_loop_poles(lqi_gains()[0]))) < 1.0


def test_cascade_pid_closed_loop_poles_inside_unit_circle():
    from sim.linear import discrete_model

    sysd = discrete_model()
    z = ct.tf([1.0, 0.0], [1.0], 0.002)
    g = TABLE_4_2_ITAE
    c_outer = g.theta_p + g.theta_i * 0.002 * z / (z - 1) + g.theta_d * (z - 1) / z
    loop = g.i_p * (c_outer * ct.ss2tf(sysd[1, 0]) + ct.ss2tf(sysd[0, 0]))
    cl = ct.feedback(ct.minreal(loop, tol=1e-6, verbose=False), 1)
    assert np.max(np.abs(cl.poles())) < 1.0


def test_current_filter_frequency_response_matches_its_design():
    sos = cheby2_sos()
    f = SosFilter(sos)
    freqs = np.array([2.0, 100.0])
    t = np.arange(4000) / 500.0
    for fr in freqs:
        x = np.sin(2 * np.pi * fr * t)
        y = np.array([f(v) for v in x])
        gain = np.max(np.abs(y[2000:]))
        _, h = signal.sosfreqz(sos, worN=[fr], fs=500.0)
        assert gain == pytest.approx(abs(h[0]), rel=2e-2, abs=2e-3)
    _, h = signal.sosfreqz(sos, worN=[60.0, 150.0], fs=500.0)
    assert np.all(np.abs(h) <= 10 ** (-30 / 20) * 1.001)  # stop band of the design


def test_ema_velocity_frequency_response_matches_eq_4_33():
    alpha, fr = 0.5, 20.0
    ema = EmaVelocity(alpha)
    t = np.arange(2000) / 500.0
    theta = np.sin(2 * np.pi * fr * t)
    w = np.array([ema(v) for v in theta])
    d = np.diff(theta, prepend=0.0) * 500.0
    expected = signal.lfilter([1 - alpha], [1, -alpha], d)
    np.testing.assert_allclose(w, expected, atol=1e-9)
    assert abs(ema_frequency_response(alpha, np.array([0.0]))[0]) == pytest.approx(1.0)


@pytest.mark.parametrize(("ref", "meas", "expected"), [
    (0.01, 2 * math.pi, 0.01), (2 * math.pi - 0.01, 0.0, -0.01), (math.pi + 0.1, 0.0, -(math.pi - 0.1)),
    (1.0, 0.5, 0.5),
])
def test_shortest_path_error_across_the_border(ref, meas, expected):
    assert shortest_path_error_rad(ref, meas) == pytest.approx(expected, abs=1e-12)
    assert shortest_path_error_rad(ref, meas) == pytest.approx(
        math.atan2(math.sin(ref - meas), math.cos(ref - meas)), abs=1e-12)


def test_anti_windup_bounds_the_integral_in_saturation():
    c = CascadePID(TABLE_4_2_ITAE, use_current_filter=False)
    c.reset(0.0)
    for k in range(5000):  # a head that never moves: the loop stays saturated
        u = c.update(ControlInput(t_s=k * 0.002, theta_rad=0.0, current_a=0.0, theta_ref_rad=1.0))
        assert u == 6.0
    assert abs(c.theta_i_term()) <= c.i_max + 1e-9
    lqi = make_controller("lqi")
    lqi.reset(0.0)
    for k in range(5000):
        lqi.update(ControlInput(t_s=k * 0.002, theta_rad=0.0, current_a=0.0, theta_ref_rad=3.0))
    assert abs(lqi.k_int * lqi.x_i) <= 6.0 + 1e-9


def test_velocity_controller_holds_a_slow_sweep_on_the_friction_plant():
    n = 2500
    tr = run_closed_loop(Plant(reference_rig(), seed=3), make_controller("velocity"), np.zeros(n),
                         omega_ref=np.full(n, 0.01), mode="velocity")
    th, t = tr["theta_true_rad"], tr["t_s"]
    half = n // 2
    mean_speed = (th[-1] - th[half]) / (t[-1] - t[half])
    assert mean_speed == pytest.approx(0.01, rel=0.02)
    assert np.max(np.abs(th[200:] - 0.01 * t[200:])) < 2e-4  # never stalls into a lag


def test_min_time_bound_agrees_with_the_analytic_bang_bang_and_refines():
    for step in (1e-3, 1.0):
        b = min_time_bound_s(step)
        assert b == pytest.approx(sum(bang_bang_reduced(step)), rel=1e-2)
        assert b >= min_time_bound_s(step, pieces=1600) - 1e-4
        assert b == pytest.approx(min_time_bound_s(step, pieces=1600), rel=3e-3)


def test_itae_simpson_of_a_known_integrand():
    t = np.linspace(0.0, 1.0, 101)
    assert itae_simpson(t, np.ones_like(t)) == pytest.approx(0.5, rel=1e-12)


def test_step_metrics_of_a_first_order_response():
    t = np.arange(0, 3.0, 0.002)
    y = 1.0 - np.exp(-t / 0.1)
    m = step_metrics(t, y, 1.0, 0.0, np.zeros_like(t))
    assert m["overshoot_pct"] == 0.0
    assert m["rise_s"] == pytest.approx(0.1 * math.log(9), abs=0.004)
    assert m["settling_s"] == pytest.approx(0.1 * math.log(50), abs=0.004)


@pytest.mark.parametrize("step", [1e-3, 1.0])
def test_best_meets_the_targets_on_the_reference_rig(step):
    n = int(1.6 / 0.002)
    tr = run_closed_loop(Plant(reference_rig(), seed=1), make_controller("best"), np.full(n, step))
    m = step_metrics(tr["t_s"], tr["theta_true_rad"], step, 0.0, tr["voltage_v"])
    assert meets_targets(m, min_time_bound_s(step))


def test_monte_carlo_tells_a_settling_controller_from_one_that_hunts():
    # pid_itae without friction feed-forward hunts in a stick-slip cycle on every plant (docs);
    # pid_itae_ff settles the 0.1 rad step but overshoots 4 % (target 0.5 %): both must fail
    bad = monte_carlo("pid_itae", (0.1,), n_plants=3, seed=7)
    assert bad["pass_count_all_steps"] == 0 and bad["steps"][0]["pass_rate"] == 0.0
    lo, hi = bad["pass_rate_all_steps_ci95"]
    assert lo == 0.0 and hi == pytest.approx(0.5615, abs=1e-4)  # Wilson upper bound of 0/3
    assert bad["seeds"] == [7] and bad["fresh"]


def test_wilson_interval_matches_published_values():
    from sim.control.robustness import wilson_interval

    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(190, 200) == pytest.approx((0.9104, 0.9726), abs=1e-4)  # by hand, z = 1.96
    with pytest.raises(ValueError, match="outside 0..3"):
        wilson_interval(4, 3)


def test_monte_carlo_pools_several_seeds():
    from sim.control.robustness import monte_carlo_plants

    r = monte_carlo("pid_itae", (0.1,), n_plants=1, seed=(3, 4))
    assert r["n_plants"] == 2 and r["seeds"] == [3, 4]
    assert monte_carlo_plants(1, 3)[0].scales != monte_carlo_plants(1, 4)[0].scales


def test_identification_recovers_a_perturbed_plant():
    from sim.control.identify import identify_drive
    from sim.control.robustness import monte_carlo_plants
    from sim.params import dc_gain_head_rad_s_per_v, mechanical_time_constant_s

    p = monte_carlo_plants(2, seed=3)[1]
    d, fr = p.rig.drive, p.rig.effect("stribeck_friction")
    volts = d.resistance_ohm / d.torque_constant_nm_per_a
    ident = identify_drive(Plant(p.rig, seed=p.seed))
    assert ident.k_head_rad_s_per_v == pytest.approx(dc_gain_head_rad_s_per_v(d), rel=0.02)
    assert ident.tau_s == pytest.approx(mechanical_time_constant_s(d), rel=0.03)
    assert ident.breakaway_pos_v == pytest.approx(fr.static_nm * volts, rel=0.01)
    assert ident.breakaway_neg_v == pytest.approx(fr.static_nm * volts, rel=0.01)
    assert ident.friction.kinetic_v == pytest.approx(fr.coulomb_nm * volts, rel=0.15)
    assert ident.friction.stribeck_velocity_head_rad_s == pytest.approx(
        fr.stribeck_velocity_rad_s / d.gear_ratio, rel=0.15)


def test_identified_monte_carlo_passes_the_1_mrad_step_on_fresh_plants():
    r = monte_carlo("best", (1e-3,), n_plants=3, seed=11, identify=True)
    assert r["identify"] and 2.8 < r["identification_s"]["median"] < 3.8  # ~3.2 s of plant time
    assert r["pass_count_all_steps"] == 3, r["steps"]


def test_optimal_itae_pid_reproduces_table_4_4():
    from sim.control.tuning import optimal_itae_pid

    g = optimal_itae_pid(5.3498, 0.02, 8.0)
    assert (g.k_p, g.k_i, g.k_d) == pytest.approx((0.5144, 1.9141, -0.1346), abs=1e-4)


@pytest.mark.parametrize("order", [2, 3, 4])
def test_optimal_itae_pid_places_the_table_4_3_polynomial(order):
    from sim.control.tuning import closed_loop_characteristic, itae_polynomial, optimal_itae_pid

    g = optimal_itae_pid(1.216, 0.02, 60.0, order)
    np.testing.assert_allclose(closed_loop_characteristic(1.216, 0.02, g), itae_polynomial(order, 60.0), rtol=1e-6)


def test_optimal_itae_pid_derivative_gain_changes_sign_at_1_over_1_75_tau():
    from sim.control.tuning import optimal_itae_pid

    w0 = 1.0 / (1.75 * 0.02)
    assert optimal_itae_pid(1.0, 0.02, w0).k_d == pytest.approx(0.0, abs=1e-12)
    assert optimal_itae_pid(1.0, 0.02, 0.9 * w0).k_d < 0.0 < optimal_itae_pid(1.0, 0.02, 1.1 * w0).k_d


def test_itae_tune_lowers_the_simpson_itae():
    from sim.control.tuning import itae_tune, optimal_itae_pid, pid_itae_objective

    g = optimal_itae_pid(1.216, 0.02, 30.0)
    r = itae_tune(pid_itae_objective(1.216, 0.02, t_final_s=0.5), (g.k_p, g.k_i, g.k_d), maxiter=60)
    assert r.itae < r.itae_initial


def test_itae_of_a_first_order_error_is_one_over_k_squared():
    t = np.linspace(0.0, 20.0, 20001)
    assert itae_simpson(t, np.exp(-2.0 * t)) == pytest.approx(0.25, rel=1e-6)


def test_margins_of_an_analytic_third_order_loop():
    from sim.control.robustness import loop_margins

    s = ct.tf("s")
    m = loop_margins(2.0 / (s + 1) ** 3)  # phase crossover at sqrt 3 where |L| = 2/8
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(4.0), abs=1e-3)
    assert m["gain_margin_rad_s"] == pytest.approx(math.sqrt(3.0), rel=1e-4)
    w = math.sqrt(2.0 ** (2.0 / 3.0) - 1.0)
    assert m["phase_crossover_rad_s"] == pytest.approx(w, rel=1e-4)
    assert m["phase_margin_deg"] == pytest.approx(180.0 - 3.0 * math.degrees(math.atan(w)), abs=1e-3)
    assert m["closed_loop_stable"] and m["gain_reduction_margin_db"] is None


def test_margins_separate_gain_reduction_of_a_conditionally_stable_loop():
    from sim.control.robustness import loop_margins

    s = ct.tf("s")
    # K (s + 1)^2 / s^3: stable for K > 1/2, unstable if the gain falls by more than 2K
    m = loop_margins(4.0 * (s + 1) ** 2 / s**3)
    assert m["gain_reduction_margin_db"] == pytest.approx(20 * math.log10(0.5 / 4.0), abs=1e-3)
    assert m["gain_margin_db"] == math.inf and m["closed_loop_stable"]


def test_discrete_margins_of_a_delayed_integrator():
    from sim.control.robustness import loop_margins

    ts, k = 0.002, 50.0
    z = ct.tf([1.0, 0.0], [1.0], ts)
    m = loop_margins(k * ts / (z * (z - 1)))  # L = K T_s z^-1 / (z - 1): 1 + L has z^2 - z + K T_s
    # |z| = 1 roots of z^2 - z + g at g = 1: gain margin 1 / (K T_s)
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(1.0 / (k * ts)), abs=1e-3)
    assert m["closed_loop_stable"]
