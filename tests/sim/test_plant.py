"""Nominal model, integrator and determinism of the simulated drive."""

import control as ct
import numpy as np
import pytest

from sim.batch import run_open_loop_batch, run_pi_batch
from sim.effects import Rig
from sim.linear import discrete_model, state_space_matrices
from sim.params import (
    CONTROL_PERIOD_S,
    K_IDENT_RAD_S_PER_V_AT_PG,
    N_PLANETARY,
    NOMINAL,
    TAU_IDENT_S,
    dc_gain_head_rad_s_per_v,
    dc_gain_motor_rad_s_per_v,
    mechanical_time_constant_s,
)
from sim.plant import Plant
from sim.rig import reference_rig


def _prbs(n, seed=3, hold=25, amp=3.0):
    rng = np.random.default_rng(seed)
    return np.repeat(rng.choice([-amp, amp, 0.5 * amp], size=n // hold + 1), hold)[:n]


def test_nominal_reproduces_identified_gain_at_planetary_shaft():
    k_pg = dc_gain_motor_rad_s_per_v(NOMINAL) / N_PLANETARY
    assert k_pg == pytest.approx(K_IDENT_RAD_S_PER_V_AT_PG, rel=1e-12)


def test_nominal_reproduces_identified_time_constant():
    assert mechanical_time_constant_s(NOMINAL) == pytest.approx(TAU_IDENT_S, rel=1e-9)


def test_identified_gain_is_below_no_load_limit_at_every_shaft():
    no_load_head = 1.0 / (NOMINAL.back_emf_constant_v_s_per_rad * NOMINAL.gear_ratio)
    assert dc_gain_head_rad_s_per_v(NOMINAL) < no_load_head


def test_state_space_is_stable_with_positive_torque_gain():
    a, _, _, _ = state_space_matrices()
    assert a[2, 0] > 0  # torque accelerates the head (thesis eq 3.10 has the sign wrong)
    eig = np.linalg.eigvals(a)
    assert np.sum(np.abs(eig) < 1e-9) == 1  # the integrator (angle)
    assert np.all(eig.real[np.abs(eig) > 1e-9] < 0)


def test_kernel_equals_python_control_zoh_with_effects_off():
    u = _prbs(1500)
    tr = Plant(Rig()).run(u)
    ref = ct.forced_response(discrete_model(), np.arange(u.size) * CONTROL_PERIOD_S, u)
    np.testing.assert_allclose(tr["theta_rad"], ref.outputs[1], atol=1e-10)
    np.testing.assert_allclose(tr["current_a"], ref.outputs[0], atol=1e-10)


def test_step_dc_gain_and_time_constant_against_closed_form():
    tr = Plant(Rig()).run(np.ones(500))
    w = tr["omega_head_true_rad_s"]
    k = dc_gain_head_rad_s_per_v(NOMINAL)
    assert w[-1] == pytest.approx(k, rel=1e-4)
    t63 = np.interp(0.632 * k, w, tr["t_s"])
    assert t63 == pytest.approx(TAU_IDENT_S, abs=0.001)


def test_same_seed_same_trace_and_other_seed_other_noise():
    u = _prbs(800)
    a = Plant(reference_rig(), seed=7).run(u)
    b = Plant(reference_rig(), seed=7).run(u)
    c = Plant(reference_rig(), seed=8).run(u)
    np.testing.assert_array_equal(a["current_a"], b["current_a"])
    np.testing.assert_array_equal(a["theta_rad"], b["theta_rad"])
    assert not np.array_equal(a["current_a"], c["current_a"])


def test_stepping_one_period_at_a_time_equals_one_block():
    u = _prbs(300)
    block = Plant(reference_rig(), seed=2).run(u)
    p = Plant(reference_rig(), seed=2)
    readings = []
    for v in u:
        s = p.measure()
        readings.append((s.theta_rad, s.current_a))
        p.step(v)
    np.testing.assert_array_equal(np.array(readings)[:, 0], block["theta_rad"])
    np.testing.assert_array_equal(np.array(readings)[:, 1], block["current_a"])


def test_integrator_converges_with_smaller_substeps_on_stick_slip():
    """Reference rig (stiction + Stribeck) under a slowly varying drive: 8 vs 64 substeps."""
    u = 2.2 * np.sin(np.arange(2000) * CONTROL_PERIOD_S * 2 * np.pi * 0.7)
    coarse = Plant(reference_rig(substeps=8)).run(u)["theta_head_true_rad"]
    fine = Plant(reference_rig(substeps=64)).run(u)["theta_head_true_rad"]
    assert np.max(np.abs(fine)) > 0.1
    assert np.max(np.abs(coarse - fine)) < 0.01 * np.max(np.abs(fine))


def test_batch_equals_serial_runs():
    rigs = [reference_rig(), Rig()]
    u = _prbs(400)
    batch = run_open_loop_batch(rigs, [1, 2], u)
    for rig, seed, tr in zip(rigs, [1, 2], batch, strict=True):
        np.testing.assert_array_equal(tr["theta_rad"], Plant(rig, seed=seed).run(u)["theta_rad"])
    ref = np.full(500, 0.3)
    pi = run_pi_batch(rigs, [1, 2], ref, 20.0, 20.0)
    np.testing.assert_array_equal(pi[0]["theta_rad"], Plant(rigs[0], seed=1).run_pi(ref, 20.0, 20.0)["theta_rad"])


def test_pi_loop_reaches_a_step_on_the_nominal_plant():
    tr = Plant(Rig()).run_pi(np.full(5000, 0.5), 20.0, 20.0)
    assert tr["theta_rad"][-1] == pytest.approx(0.5, abs=1e-3)
    assert np.max(np.abs(tr["voltage_v"])) <= NOMINAL.supply_voltage_v + 1e-12
