"""The transmitter twin on perturbed drives (+-20 %, sim.control.robustness.monte_carlo_plants, as
``laseralign bench live`` draws them): slow sweeps hold their speed and small moves end with
``move_done``. Before the twin handed ``best`` its drive's commissioning identification
(sim.firmware.commissioning_model), seed 105's drive stick-slipped at 0.016-0.058 rad/s on a
0.037 rad/s sweep and seed 106's drive hunted round the settle band (docs/levelling.md, "Figures").
Simulated time only; no wall-clock thresholds."""

from __future__ import annotations

import numpy as np
import pytest

from sim.control.registry import make_controller
from sim.control.robustness import monte_carlo_plants
from sim.firmware import SETTLE_BAND_RAD, TransmitterTwin, commissioning_model
from sim.plant import Plant
from sim.rig import reference_rig

SWEEP_RAD_S = 0.037  # the dwell-limited wide-search speed at 10 m (thesis detector, 50 ms dwell)
WINDOW_SAMPLES = 25  # 50 ms at 500 Hz: one detector dwell
SPEED_BAND = 0.2  # every 50 ms window within +-20 % of the commanded speed


def _twin(case_seed: int, identify: bool = True, drive_model=None) -> tuple[Plant, TransmitterTwin]:
    rig = monte_carlo_plants(1, seed=case_seed)[0].rig  # the drive bench live gives case ``case_seed``
    plant = Plant(rig, seed=case_seed)
    twin = TransmitterTwin(plant=plant, controllers={"best": lambda **g: make_controller("best", **g)},
                           controller_name="best", identify_at_power_up=identify, drive_model=drive_model)
    twin.move_to(0.0)
    for _ in range(200):
        twin.tick()
    return plant, twin


def _window_speeds_rad_s(case_seed: int, identify: bool = True, drive_model=None) -> np.ndarray:
    plant, twin = _twin(case_seed, identify, drive_model)
    twin.sweep(SWEEP_RAD_S, 1.0)
    theta = []
    for _ in range(600):  # 1.2 s of sweep
        theta.append(plant.theta_head_rad)
        twin.tick()
    th = np.array(theta[100:])  # after the 0.2 s start
    return np.diff(th[::WINDOW_SAMPLES]) / (WINDOW_SAMPLES * plant.dt_s)


@pytest.mark.parametrize("case_seed", [102, 105, 109])
def test_slow_sweep_holds_its_speed_on_a_perturbed_drive(case_seed):
    w = _window_speeds_rad_s(case_seed)
    assert np.all(np.abs(w / SWEEP_RAD_S - 1.0) <= SPEED_BAND), f"50 ms windows {w.min():.4f}..{w.max():.4f} rad/s"


@pytest.mark.xfail(strict=True, reason="without the commissioning identification best runs on the nominal "
                   "model and the thesis friction: seed 105's drive stick-slips (known limit, docs/controllers.md)")
def test_slow_sweep_without_the_commissioning_model_stick_slips():
    w = _window_speeds_rad_s(105, identify=False)
    assert np.all(np.abs(w / SWEEP_RAD_S - 1.0) <= SPEED_BAND), f"50 ms windows {w.min():.4f}..{w.max():.4f} rad/s"


@pytest.mark.xfail(strict=True, reason="a stale model (identified on the nominal rig, the drive now +-20 % off) "
                   "brings the stick-slip back: the fix is the identification, not a robust law (docs/controllers.md)")
def test_slow_sweep_with_a_stale_model_stick_slips():
    w = _window_speeds_rad_s(7, drive_model=commissioning_model(reference_rig()))  # K_T x 1.16, J x 1.11
    assert np.all(np.abs(w / SWEEP_RAD_S - 1.0) <= SPEED_BAND), f"50 ms windows {w.min():.4f}..{w.max():.4f} rad/s"


@pytest.mark.parametrize(("case_seed", "step_rad"), [(102, 1e-4), (105, -3e-4), (106, 1e-4), (106, -1e-3), (109, 2e-3)])
def test_small_move_on_a_perturbed_drive_ends_with_move_done(case_seed, step_rad):
    # 106: weak motor (K_T x 0.82, R x 1.19), strong breakaway (x 1.19); on the nominal model the
    # moves of 102, 105 and 109 hunted and never reported move_done, 106's took 0.3-2 s
    plant, twin = _twin(case_seed)
    twin.drain()
    target = twin.theta_rad + step_rad
    twin.move_to(target)
    done = []
    for _ in range(2500):  # 5 s of plant time, the plans' move timeout
        twin.tick()
        done += [n for n in twin.notices if n.kind == "move_done"]
        twin.notices.clear()
        if done:
            break
    assert done, "no move_done within 5 s"
    for _ in range(250):  # and it stays: 0.5 s later the head is still inside the band, at rest
        twin.tick()
    assert abs(plant.theta_head_rad - target) <= SETTLE_BAND_RAD + 1e-5
    assert twin._voltage_v == 0.0 or abs(plant.omega_head_rad_s) < 1e-4
