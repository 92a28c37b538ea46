"""Cogging read off the torque balance (cogging.periodogram): the period count, phase and size of a
detent torque from a log of the independent gear_plant (its own integrator and cogging form, with a
third harmonic), and nothing that stands out without one."""

import numpy as np
import pytest

from backend.analysis.diagnosis import gear_plant as GP
from backend.analysis.diagnosis.cogging import fit_ranges, periodogram, slow_share
from backend.analysis.diagnosis.logio import log_from_arrays, parse_model
from backend.analysis.diagnosis.motor import drive_from_model
from backend.analysis.diagnosis.motor_data import MotorData


def _log(cog: dict | None, seed: int = 5, duration_s: float = 3.0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s / GP.DT_S)) * GP.DT_S
    u = 1.2 * np.sin(2 * np.pi * 0.6 * t)  # slow sines through zero: the motor crawls at each crossing
    drive = GP.true_drive(rng, spread=0.0)
    log = GP.simulate(u, drive, {"cogging_torque": cog} if cog else {}, rng, current_noise_a=0.002)
    data = MotorData.from_log(log_from_arrays(log, source="gear"))
    return data, drive_from_model(parse_model(GP.model_doc()))


COG = {"torque_nm": 2.5e-4, "per_rev": 11, "phase": 1.0, "third": 0.1}


def test_the_period_count_and_phase_of_a_detent_torque_are_read_off_the_torque_balance():
    data, drive = _log(COG)
    out = periodogram(data, drive, [(0, len(data))])
    gain, p, amp, phase = out[0]
    assert p == COG["per_rev"]
    # the kernel adds A sin(p theta + phase) to the motor torque, gear_plant subtracts its own
    assert np.angle(np.exp(1j * (phase - COG["phase"] - np.pi))) == pytest.approx(0.0, abs=0.4)
    assert 0.2 * COG["torque_nm"] < amp < 1.5 * COG["torque_nm"]
    assert gain > out[1][0] + 0.1


def test_without_cogging_no_period_stands_out():
    data, drive = _log(None)
    out = periodogram(data, drive, [(0, len(data))])
    with_cog = periodogram(*_log(COG), [(0, len(data))])
    assert out[0][0] < 0.3 * with_cog[0][0]


def test_segments_give_contiguous_ranges_and_no_current_gives_nothing():
    assert fit_ranges(np.array([100, 150, 400]), 50, 25) == [(75, 201), (375, 451)]
    data, drive = _log(COG, duration_s=1.0)
    data.has_current = False
    assert periodogram(data, drive, [(0, len(data))]) == []
    assert 0.0 < slow_share(data.theta_rad, drive.gear_ratio, data.dt_s) < 1.0


def test_the_advisor_says_when_the_log_has_too_little_crawl_for_cogging():
    from backend.analysis.diagnosis.cogging import crawl_speed_rad_s
    from backend.analysis.diagnosis.ranking import excitation_advice

    data, drive = _log(None, duration_s=2.0)
    fast = 4.0 * np.sign(np.sin(2 * np.pi * 2.0 * data.t_s))  # steps: the motor passes zero speed at once
    fast_log = GP.simulate(fast, GP.true_drive(np.random.default_rng(1), 0.0), {}, np.random.default_rng(2))
    crawl_fast = slow_share(fast_log["theta_rad"], drive.gear_ratio, data.dt_s)
    crawl_slow = slow_share(data.theta_rad, drive.gear_ratio, data.dt_s)
    assert crawl_fast < crawl_slow
    speed = crawl_speed_rad_s(data.dt_s)
    advice = excitation_advice(0.2, crawl_fast, speed)
    assert [a.effects[0] for a in advice] == ["cogging_torque"] and "crawl" in advice[0].reason
    assert excitation_advice(0.2, 0.5, speed) == []


def test_a_crawl_at_a_few_rad_per_s_counts_as_moving():
    """The advisor's 'moving' comes from the speed's noise, not from the log's top speed: a log
    that crawls at 3 rad/s (motor) for half its length and runs at 300 rad/s for the rest has a
    crawl share near one half (the old 1 %-of-top-speed threshold left it at 0)."""
    from backend.analysis.diagnosis.cogging import speed_noise_rad_s

    dt, n = 0.002, 2000
    rng = np.random.default_rng(4)
    w = np.where(np.arange(n) < n // 2, 3.0, 300.0)
    theta_m = np.cumsum(w) * dt + rng.normal(0.0, 1e-4, n)
    assert 0.5 * 0.0169 < speed_noise_rad_s(theta_m, dt) < 2.0 * 0.0169  # 1e-4 rad x the SG gain 0.338 / dt
    share = slow_share(theta_m, 1.0, dt)
    assert 0.4 < share < 0.55
    still = rng.normal(0.0, 1e-4, n)  # at rest: noise only, nothing moves
    assert slow_share(still, 1.0, dt) < 0.01
