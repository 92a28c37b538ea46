"""The reference rig reproduces the thesis's observations of the real transmitter."""

import numpy as np
import pytest

from sim.params import NOMINAL, dc_gain_head_rad_s_per_v
from sim.plant import Plant
from sim.rig import reference_rig


def test_no_motion_from_standstill_below_1_95_v_on_a_slow_ramp():
    """Fig 4.11: duty cycle ramped from 0 %; the head starts to turn at about 1.95 V."""
    ramp = np.linspace(0.0, 3.0, 3000)  # 0.5 V/s
    tr = Plant(reference_rig()).run(ramp)
    first = np.argmax(np.abs(tr["omega_head_true_rad_s"]) > 1e-6)
    assert ramp[first] == pytest.approx(1.95, abs=0.03)


def test_current_keeps_rising_while_the_head_is_stuck():
    """Fig 4.11, lower graph: the motor torque (current) grows although nothing turns."""
    ramp = np.linspace(0.0, 1.8, 900)
    tr = Plant(reference_rig()).run(ramp)
    assert np.all(tr["theta_head_true_rad"] == 0.0)
    i = tr["current_true_a"]
    assert i[-1] == pytest.approx(1.8 / NOMINAL.resistance_ohm, rel=0.01)


def _steady_speeds(volts):
    u = np.repeat(volts, 500)
    tr = Plant(reference_rig()).run(np.concatenate([np.full(300, 3.0), u]))
    w = tr["omega_head_true_rad_s"][300:].reshape(len(volts), 500)
    return w[:, 250:].mean(axis=1)


def test_steady_speed_is_linear_from_0_8_v_upwards():
    """Fig 3.5c: voltage stepped by 0.1 V; linear from 0.8 V upwards."""
    volts = np.round(np.arange(3.0, 0.75, -0.1), 2)
    w = _steady_speeds(volts)
    slope, icpt = np.polyfit(volts[volts >= 1.5], w[volts >= 1.5], 1)
    assert slope == pytest.approx(dc_gain_head_rad_s_per_v(NOMINAL), rel=0.01)
    line = slope * volts + icpt
    assert np.all(np.abs(w - line) <= 0.02 * line)


def test_steady_motion_is_nonlinear_and_stalls_below_0_8_v():
    volts = np.array([0.75, 0.7, 0.6])
    w = _steady_speeds(volts)
    line = dc_gain_head_rad_s_per_v(NOMINAL) * (volts - 0.25)
    assert abs(w[0] - line[0]) > 0.02 * line[0]
    assert w[-1] == 0.0
