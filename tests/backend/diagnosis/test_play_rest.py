"""A gear play's state after a rest (motor.Predictor.predict): at rest at zero command every
offset inside the play reproduces the still angle, so the warm-up of a model with a play reaches
back to the last motion, and the flank left in contact is the one the stop itself left. Logs from
the independent gear_plant (a compliant gear with a dead band, its own integrator). On a reading
grid every model warms up longer (motor.GRID_WARMUP)."""

import numpy as np

from backend.analysis.diagnosis import gear_plant as GP
from backend.analysis.diagnosis import motor as M
from backend.analysis.diagnosis.logio import log_from_arrays, parse_model
from backend.analysis.diagnosis.motor import Predictor, drive_from_model
from backend.analysis.diagnosis.motor_data import MotorData
from sim.effects import make_effect

BAND_HEAD_RAD = 0.012


def _case(seed: int = 3):
    """Steps of both signs, each after a 1 s dwell at zero command."""
    rng = np.random.default_rng(seed)
    n_step, n_dwell = int(0.5 / GP.DT_S), int(1.0 / GP.DT_S)
    levels = [1.5, -1.5, -1.5, 1.5, 1.5, -1.5]
    u = np.concatenate([np.r_[np.full(n_step, v), np.zeros(n_dwell)] for v in levels])
    drive = GP.true_drive(rng, spread=0.0)
    log = GP.simulate(u, drive, {"backlash": {"band_head_rad": BAND_HEAD_RAD}}, rng, current_noise_a=0.002)
    data = MotorData.from_log(log_from_arrays(log, source="gear"))
    steps = np.array([k * (n_step + n_dwell) for k in range(1, len(levels))])
    play = make_effect("backlash", width_head_rad=BAND_HEAD_RAD, head_inertia_fraction=drive["head_share"],
                       head_damping_fraction=drive["head_share"], sensor="head")
    return data, drive_from_model(parse_model(GP.model_doc())), steps, play


def _rms_per_segment(pred: Predictor, effects, starts) -> np.ndarray:
    rt, _ = pred.residuals(effects, starts)
    return np.sqrt(np.mean(rt.reshape(len(starts), -1) ** 2, axis=1)) * pred.scale_theta_rad


def test_a_step_after_a_dwell_starts_from_the_flank_the_stop_left():
    data, drive, steps, play = _case()
    pred = Predictor(data, drive, horizon=50, warmup=25)
    starts = steps - 2  # the warm-up lies in the dwell: rest at zero command
    err_play = _rms_per_segment(pred, (play,), starts)
    err_nominal = _rms_per_segment(pred, (), starts)
    # the head angle after each step is predicted within a small share of the play (a wrong flank
    # holds the head still while the motor crosses the whole band: an error of the band's order)
    assert np.all(err_play < 0.15 * BAND_HEAD_RAD), err_play
    # and the play model is the better one where the nominal model's rigid gear errs
    assert np.sum(err_play**2) < 0.5 * np.sum(err_nominal**2), (err_play, err_nominal)


def test_only_a_model_with_a_play_warms_up_longer_and_only_after_a_rest():
    data, drive, steps, play = _case()
    pred = Predictor(data, drive, horizon=50, warmup=25)
    rest, moving = steps - 2, steps + 100
    starts = np.r_[rest, moving]
    with_play = pred.warmup_starts(pred.rig((play,)).config_vector(data.dt_s), starts)
    without = pred.warmup_starts(pred.rig(()).config_vector(data.dt_s), starts)
    assert np.array_equal(without, starts - 25)  # no hidden state at rest without a play
    assert np.array_equal(with_play[len(rest):], moving - 25)  # in motion the measured angle tells the flank
    # after a 1 s dwell: back to the last motion of the stop, that is into the step before it
    assert np.all(with_play[:len(rest)] < rest - int(0.8 / data.dt_s))
    assert np.all(with_play[:len(rest)] > rest - int(1.6 / data.dt_s))
    # and the head angle in motion is predicted within a small share of the play
    assert np.all(_rms_per_segment(pred, (play,), moving) < 0.15 * BAND_HEAD_RAD)


def test_on_a_reading_grid_every_model_warms_up_longer_and_predicts_the_current_better(monkeypatch):
    """A 64-count head encoder: the causal speed of its readings is crude, and a 25-sample warm-up
    leaves that error in the predicted current; every model, not one, gets the longer warm-up."""
    rng = np.random.default_rng(11)
    t = np.arange(int(4.0 / GP.DT_S)) * GP.DT_S
    u = np.repeat(rng.uniform(-3.0, 3.0, len(t) // 150 + 1), 150)[:len(t)]
    drive = GP.true_drive(rng, spread=0.0)
    log = GP.simulate(u, drive, {"encoder_quantization": {"counts": 64}}, rng, current_noise_a=0.002)
    data = MotorData.from_log(log_from_arrays(log, source="gear"))
    pred = Predictor(data, drive_from_model(parse_model(GP.model_doc())), horizon=50, warmup=25)
    assert pred.reading_step_rad > 0
    starts = np.arange(300, len(data) - 60, 50)
    play = make_effect("backlash", width_head_rad=0.01, sensor="head")
    nominal = pred.warmup_starts(pred.rig(()).config_vector(data.dt_s), starts)
    with_play = pred.warmup_starts(pred.rig((play,)).config_vector(data.dt_s), starts)
    assert np.array_equal(nominal, starts - M.GRID_WARMUP)
    assert np.all(with_play <= starts - M.GRID_WARMUP)  # and further back after a rest at zero command
    long_i = np.sqrt(np.mean(pred.residuals((), starts)[1] ** 2))
    monkeypatch.setattr(M, "GRID_WARMUP", 25)
    assert np.array_equal(pred.warmup_starts(pred.rig(()).config_vector(data.dt_s), starts), starts - 25)
    short_i = np.sqrt(np.mean(pred.residuals((), starts)[1] ** 2))
    assert long_i < 0.5 * short_i, (long_i, short_i)  # 0.0075 against 0.060 of the current's RMS
