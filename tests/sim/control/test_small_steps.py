"""Small steps of ``best`` against the discrete-time minimum-time bound (issue 13, item 2)."""

import math

import numpy as np
import pytest

from sim.control.bound import _feasible, min_time_bound_discrete_s, min_time_bound_s
from sim.control.identify import identify_drive
from sim.control.registry import make_controller
from sim.control.small_steps import SLACK_S, settle_band_rad, small_step
from sim.linear import state_space_matrices
from sim.params import CONTROL_PERIOD_S
from sim.plant import Plant
from sim.rig import reference_rig


@pytest.mark.parametrize("step", [1e-4, 1e-2, 0.1])
def test_discrete_bound_is_the_least_feasible_number_of_periods(step):
    b = min_time_bound_discrete_s(step)
    n = round(b / CONTROL_PERIOD_S)
    assert b == pytest.approx(n * CONTROL_PERIOD_S)
    assert b >= min_time_bound_s(step) - 1e-9
    a, bb, _, _ = state_space_matrices()
    assert _feasible(step, b, a, bb, 6.0, n)
    assert not _feasible(step, b - CONTROL_PERIOD_S, a, bb, 6.0, n - 1)


def test_three_states_need_at_least_three_held_inputs():
    # rest at the target fixes i, theta and omega: no fewer than 3 periods, however small the step
    assert min_time_bound_discrete_s(1e-6) == pytest.approx(3 * CONTROL_PERIOD_S)


def test_settle_band_is_at_most_a_fifth_of_the_step():
    assert settle_band_rad(1e-4) == pytest.approx(20e-6)
    assert settle_band_rad(0.1) == pytest.approx(50e-6)


@pytest.fixture(scope="module")
def ident():
    return identify_drive(Plant(reference_rig(), seed=500_001))


@pytest.mark.parametrize("step", [3e-4, 1e-2, 0.1])
def test_identified_best_settles_within_the_discrete_bound_plus_20_ms(ident, step):
    r = small_step(reference_rig(), 1, step, model=ident)
    assert r["meets"] and r["settling_s"] <= r["bound_s"] + SLACK_S + 1e-9, r
    assert abs(r["final_error_rad"]) <= settle_band_rad(step)


def test_the_previous_ptos_law_misses_the_target_at_0_1_rad(ident):
    # without the landing law (linear zone 250/s) the 0.1 rad step takes ~1.8 x its bound
    r = small_step(reference_rig(), 1, 0.1, model=ident, landing=False, k_lin_per_s=250.0)
    assert not r["meets"] and r["excess_s"] > SLACK_S
    assert math.isfinite(r["settling_s"])


def test_1_mrad_step_uses_the_nominal_bound_and_does_not_overshoot(ident):
    r = small_step(reference_rig(), 1, 1e-3, model=ident)
    assert r["bound_s"] == pytest.approx(min_time_bound_discrete_s(1e-3))
    assert r["overshoot_pct"] <= 0.5 and np.isfinite(r["settling_over_bound"])  # the Monte Carlo target


@pytest.mark.parametrize("step", [1e-4, 1e-2])
def test_the_firmware_twin_runs_the_landing_law_within_the_bound_plus_20_ms(step):
    # the twin hands best its commissioning identification (sim/firmware.py), as the served sim does
    from sim.control.robustness import monte_carlo_plants
    from sim.control.small_steps import twin_small_step

    (plant,) = monte_carlo_plants(1, seed=7)
    for rig, seed in ((reference_rig(), 1), (plant.rig, plant.seed)):
        r = twin_small_step(rig, seed, step)
        assert r["meets"] and r["settling_s"] <= r["bound_s"] + SLACK_S + 1e-9, r


def test_the_twin_hands_best_its_commissioning_model_unless_told_not_to():
    from sim.firmware import TransmitterTwin

    twin = TransmitterTwin(plant=Plant(reference_rig(), seed=1), controllers={"best": lambda **g: make_controller(
        "best", **g)}, controller_name="best", identify_at_power_up=False)
    assert twin.drive_model is None and twin._controller.model is None
    twin = TransmitterTwin(plant=Plant(reference_rig(), seed=1), controllers={"best": lambda **g: make_controller(
        "best", **g)}, controller_name="best")
    assert twin._controller.model is twin.drive_model and twin._controller.landing
