"""The current sensor's offset read off the samples at rest with zero command (offset.py): found on
a gear_plant log (its own integrator and sensor model) with an offset, not without one, and not
from samples where the command is zero but the motor still coasts or the command is not zero."""

import numpy as np
import pytest

from backend.analysis.diagnosis import gear_plant as GP
from backend.analysis.diagnosis.offset import MIN_T, offset_evidence


def _log(offset_a: float, seed: int = 4, rests: bool = True):
    rng = np.random.default_rng(seed)
    t = np.arange(3000) * GP.DT_S
    u = 2.0 * np.sign(np.sin(2 * np.pi * 0.9 * t))
    if rests:
        u[(t % 1.0) > 0.7] = 0.0  # 0.3 s at zero command each second
    effects = {"current_sensor_offset": {"offset_a": offset_a}} if offset_a else {}
    return GP.simulate(u, GP.true_drive(rng), effects, rng, current_noise_a=0.003)


def _ev(log):
    return offset_evidence(log["voltage_v"], log["current_a"], log["theta_rad"], GP.DT_S, GP.DATASHEET["gear_ratio"],
                           [(0, len(log["t_s"]))])


@pytest.mark.parametrize("offset_a", [0.012, -0.03])
def test_an_offset_is_read_at_rest_with_zero_command(offset_a):
    ev = _ev(_log(offset_a))
    assert ev["found"] == "yes" and ev["t"] * np.sign(offset_a) >= MIN_T
    assert ev["offset_a"] == pytest.approx(offset_a, abs=0.002)
    assert "zero command" in ev["evidence"]


def test_no_offset_is_found_without_one_nor_without_a_rest():
    for seed in (4, 5, 6):
        ev = _ev(_log(0.0, seed))
        assert ev["found"] == "no" and abs(ev["t"]) < MIN_T and abs(ev["offset_a"]) < 0.002
    ev = _ev(_log(0.02, rests=False))  # never at zero command: nothing to read, even with an offset
    assert ev["found"] == "no" and "cannot be read" in ev["reason"]


def test_an_offset_beside_a_coulomb_friction_is_found_end_to_end():
    """Bench 801/7 (offset + Coulomb friction): the short-horizon predictions found only the friction."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(7, 801, ("current_sensor_offset", "coulomb_friction"), 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert set(rep.found) == {"coulomb_friction", "current_sensor_offset"}, rep.found
    assert rep.current_offset["found"] == "yes" and rep.current_offset["offset_a"] < 0


def _steps_log(offset_a: float, deadzone_v: float = 0.0, seed: int = 7, one_sign: bool = False):
    """Held commands of random levels, never zero: no rest to read the zero at."""
    rng = np.random.default_rng(seed)
    n = 3000
    lv = rng.uniform(0.4, 2.0, 40) * (1.0 if one_sign else rng.choice([-1.0, 1.0], 40))
    u = np.resize(np.repeat(lv, 75), n)
    effects = {"current_sensor_offset": {"offset_a": offset_a}} if offset_a else {}
    if deadzone_v:
        effects["input_deadzone"] = {"band_v": deadzone_v}
    return GP.simulate(u, GP.true_drive(rng), effects, rng, current_noise_a=0.003)


@pytest.mark.parametrize("offset_a, deadzone_v", [(0.015, 0.0), (-0.025, 0.35)])
def test_without_a_rest_the_offset_is_read_off_the_armature_equation(offset_a, deadzone_v):
    ev = _ev(_steps_log(offset_a, deadzone_v))
    assert ev["found"] == "yes" and ev["found_by"] == "armature", ev
    assert ev["offset_a"] == pytest.approx(offset_a, abs=0.002)
    assert "armature equation" in ev["evidence"]


@pytest.mark.parametrize("deadzone_v", [0.0, 0.35])
def test_the_armature_equation_finds_no_offset_without_one(deadzone_v):
    """A dead zone's -d sgn(v)/R is not taken for an offset (its terminal voltage is profiled)."""
    for seed in (7, 8):
        ev = _ev(_steps_log(0.0, deadzone_v, seed))
        assert ev["found_by"] == "armature" and ev["found"] == "no" and abs(ev["offset_a"]) < 0.002, ev


def test_commands_of_one_sign_do_not_separate_an_offset_from_a_dead_zone():
    ev = _ev(_steps_log(0.02, 0.3, one_sign=True))
    assert ev["found"] == "no" and "do not separate" in ev["reason"], ev
