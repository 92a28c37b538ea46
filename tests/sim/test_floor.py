"""Signature tests of the floor disturbances (sim/floor.py): each one alone, against its formula."""

import math

import numpy as np
import pytest

from sim.floor import (
    PRESETS,
    Drift,
    DriftProcess,
    Floor,
    FloorSim,
    MastTilt,
    PSDTransfer,
    Turbulence,
    Vibration,
    floor_preset,
)
from sim.world import Placement, make_world


def _offsets(floor: Floor, distance_m: float, t_s: np.ndarray, seed: int = 1, index: int = 0):
    dist = FloorSim(floor, seed).placement(distance_m, index)
    h, v = dist.apply(t_s, np.zeros(t_s.size), np.zeros(t_s.size))
    return h, v


@pytest.mark.parametrize("distance_m", [5.0, 10.0, 20.0, 40.0])
def test_wander_variance_follows_the_collimated_beam_formula(distance_m):
    turb = Turbulence(1e-13)
    t = np.arange(3000) * 2.0  # 2 s apart >> 0.3 s: independent samples
    h, v = _offsets(Floor(turbulence=turb), distance_m, t)
    expected = 2.42 * 1e-13 * distance_m**3 * (1.5e-3) ** (-1 / 3) * 1e6  # mm^2, radial
    assert float(turb.radial_variance_mm2(distance_m)) == pytest.approx(expected)
    assert np.var(h) + np.var(v) == pytest.approx(expected, rel=0.08)
    assert np.var(h) == pytest.approx(np.var(v), rel=0.15)  # half on each axis


def test_factory_wander_at_10_m_is_about_0_05_mm_radial():
    radial_rms = math.sqrt(float(PRESETS["factory"].turbulence.radial_variance_mm2(10.0)))
    assert 0.04 < radial_rms < 0.055


def test_wander_correlation_time():
    tau = 0.3
    t = np.arange(40000) * 0.01
    h, v = _offsets(Floor(turbulence=Turbulence(1e-13, correlation_time_s=tau)), 10.0, t)
    for x in (h, v):
        x = x - x.mean()
        lag = 30  # 0.3 s
        rho = float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))
        assert rho == pytest.approx(math.exp(-1.0), abs=0.06)
        rho1 = float(np.dot(x[:-1], x[1:]) / np.dot(x, x))
        assert -0.01 / math.log(rho1) == pytest.approx(tau, rel=0.15)


def test_drift_slope_after_warm_up_is_the_steady_rate():
    rate = 2e-3 / 60
    proc = DriftProcess(Drift(warmup_mm=0.15, warmup_tau_s=150.0, rate_mm_per_s=rate), seed=3)
    t = np.linspace(0, 3000, 301)
    h = proc.height_mm(t)
    late = t > 1500  # 10 tau: the creep is over
    slope = np.polyfit(t[late], h[late], 1)[0]
    assert abs(slope) == pytest.approx(rate, rel=1e-3)
    early_rate = abs(h[1] - h[0]) / (t[1] - t[0])
    assert early_rate > 10 * rate  # warm-up: much faster at first
    assert abs(h[-1] - proc.sign_rate * rate * 3000) == pytest.approx(0.15, rel=1e-6)


def test_drift_random_walk_increment_variance_grows_with_time():
    q = 1e-4
    walks = np.array([DriftProcess(Drift(random_walk_mm_per_sqrt_s=q), seed=s).height_mm([0.0, 100.0, 400.0])
                      for s in range(400)])
    assert np.var(walks[:, 1] - walks[:, 0]) == pytest.approx(q**2 * 100, rel=0.2)
    assert np.var(walks[:, 2] - walks[:, 0]) == pytest.approx(q**2 * 400, rel=0.2)


def test_drift_is_one_process_for_all_placements_and_any_query_order():
    fs = FloorSim(Floor(drift=Drift(rate_mm_per_s=1e-5, random_walk_mm_per_sqrt_s=1e-4)), seed=5)
    a = fs.drift.height_mm([10.0, 500.0])
    fs2 = FloorSim(Floor(drift=Drift(rate_mm_per_s=1e-5, random_walk_mm_per_sqrt_s=1e-4)), seed=5)
    fs2.drift.height_mm([700.0])
    assert np.allclose(fs2.drift.height_mm([10.0, 500.0]), a)


def test_vibration_rms_and_tones():
    vib = Vibration(detector_tone_rms_mm=0.004, detector_broadband_rms_mm=0.003, transmitter_rms_rad=0.2e-6)
    t = np.arange(20000) * 0.01
    h, v = _offsets(Floor(vibration=vib), 10.0, t)
    expected_v = math.sqrt(0.004**2 + 0.003**2 + (0.2e-6 * 10_000) ** 2)
    assert np.std(v) == pytest.approx(expected_v, rel=0.1)
    assert np.std(h) == pytest.approx(0.5 * math.hypot(0.004, 0.003), rel=0.1)
    spec = np.abs(np.fft.rfft(v - v.mean()))
    f = np.fft.rfftfreq(t.size, 0.01)
    for tone in vib.detector_tones_hz:
        assert spec[np.argmin(np.abs(f - tone))] > 10 * np.median(spec)


def test_psd_scale_and_edge_nonlinearity():
    fs = FloorSim(Floor(psd=PSDTransfer(scale_sigma=0.003, nonlinearity_at_edge_mm=0.01)), seed=2)
    _, v = fs.psd_transfer(np.zeros(3), np.array([0.0, 1.0, 10.0]))
    s = fs.scale_error
    assert s != 0.0 and abs(s) < 0.02
    assert v[0] == 0.0
    assert v[1] == pytest.approx(1.0 + s + 0.01 / 1000)
    assert v[2] == pytest.approx(10.0 * (1 + s) + 0.01)


def test_mast_tilt_cosine_and_offset_error():
    dist = FloorSim(Floor(tilt=MastTilt(tilt_sigma_rad=0.002, mast_mm=1000.0)), seed=4).placement(10.0, 0)
    beta = float(np.hypot(*dist.tilt_rad))
    _, v = dist.apply(np.array([0.0]), np.zeros(1), np.array([2.0]))
    expected = (2.0 + 1000.0 * (1 - math.cos(beta))) / math.cos(dist.tilt_rad[1])
    assert v[0] == pytest.approx(expected)
    assert v[0] > 2.0


def test_unknown_preset_is_named():
    with pytest.raises(ValueError, match="unknown floor preset 'moon'"):
        floor_preset("moon")


def test_world_readings_carry_the_floor_and_clean_is_today():
    def spread(floor):
        w = make_world(seed=3, controller="best", floor=floor)
        w.place_detector(Placement(10_000.0, 0.0))
        w.tx.set_laser(True)
        out = w.advance(4.0)
        v = np.array([r.v_mm for r in out.readings if r.on])
        return v
    clean, none, factory = spread(PRESETS["clean"]), spread(None), spread(PRESETS["factory"])
    assert np.array_equal(clean, none)
    assert np.std(clean) == pytest.approx(0.01, rel=0.3)
    assert np.std(factory) > 2 * np.std(clean)
    assert np.array_equal(factory, spread(PRESETS["factory"]))  # seeded
