"""Strategies in the simulated world (reference rig, sim.control's controllers): each finds the
detector; ours centres it and ranges it; an absent detector is reported not found."""

import math
from dataclasses import replace

import pytest

from backend.bench.localize import build_world
from backend.localization.geometry import half_angle_rad, window_half_width_rad
from backend.plans.localize import Prior, localize, thesis_strategy
from backend.plans.world_executor import run_plan
from sim.optics import LaserParams, spot_on_psd
from sim.world import Placement


def _world(distance_m, bearing, kind="thesis", seed=0, offset_mm=(30.0, -20.0), place=True, jitter=None):
    world, cfg = build_world(seed, kind)
    if jitter is not None:
        world.detector_template = replace(world.detector_template, latency_jitter_s=jitter)
    if place:
        x, y = 1000 * distance_m * math.cos(bearing), 1000 * distance_m * math.sin(bearing)
        world.place_detector(Placement(x + offset_mm[0], y + offset_mm[1]))
    prior = Prior(bearing_rad=bearing, distance_m=distance_m,
                  half_width_rad=window_half_width_rad(distance_m, 50.0))
    return world, cfg, prior


def _h_true_mm(world):
    return spot_on_psd(world.tx.plant.theta_head_rad, world.detector, LaserParams())[0]


@pytest.mark.parametrize("distance_m", [10.0, 40.0])
def test_ours_with_a_grid_prior_centres_and_ranges_the_thesis_detector(distance_m):
    world, cfg, prior = _world(distance_m, 0.2)
    res = run_plan(world, localize(prior, cfg))
    assert res.found and res.distance_method == "slope"
    assert abs(_h_true_mm(world)) <= 0.5 * distance_m / 40.0
    assert res.distance_m == pytest.approx(world.detector.distance_m, rel=0.005)
    assert res.duration_s < 5.0


def test_ours_cold_search_finds_a_fast_detector():
    world, cfg, _ = _world(10.0, 0.7, kind="fast", offset_mm=(0.0, 0.0))
    res = run_plan(world, localize(Prior(range_start_rad=0.0, range_end_rad=math.pi / 2), cfg))
    assert res.found and abs(_h_true_mm(world)) < 0.5
    assert res.distance_m == pytest.approx(10.0, rel=0.005)


def test_absent_detector_is_reported_not_found():
    world, cfg, prior = _world(40.0, 0.2, place=False)
    res = run_plan(world, localize(prior, cfg))
    assert not res.found and "no entry" in res.reason
    assert math.isnan(res.bearing_rad)


def test_detector_outside_the_window_is_not_found_rather_than_misplaced():
    world, cfg, prior = _world(40.0, 0.2, offset_mm=(0.0, 400.0))
    res = run_plan(world, localize(prior, cfg))
    assert not res.found


@pytest.mark.parametrize("name", ["m2", "s1", "s2", "s3"])
def test_each_thesis_strategy_puts_the_beam_on_the_detector(name):
    world, cfg, prior = _world(10.0, 0.2)
    res = run_plan(world, thesis_strategy(name, prior, cfg))
    assert res.found
    if name == "m2":  # uncompensated: lands omega (latency + dwell/2) past the centre (Table 6.3's error)
        assert abs(res.bearing_rad - world.detector.bearing_rad) > half_angle_rad(10.0)
    else:
        assert abs(_h_true_mm(world)) < 10.0
    assert res.distance_m == pytest.approx(10.0, rel=0.1)


def test_s2_cancels_a_constant_latency_in_sim():
    errors = {}
    for name in ("m2", "s2"):
        world, cfg, prior = _world(10.0, 0.2, jitter=0.0)
        res = run_plan(world, thesis_strategy(name, prior, cfg))
        errors[name] = abs(res.bearing_rad - world.detector.bearing_rad)
    assert errors["s2"] < 0.05 * errors["m2"]


def test_ours_without_detector_clock_still_centres_and_ranges():
    """timebase="arrival": readings dated by arrival minus the nominal latency (jitter +-10 ms)."""
    world, cfg, prior = _world(40.0, 0.2)
    res = run_plan(world, localize(prior, replace(cfg, timebase="arrival")))
    assert res.found and abs(_h_true_mm(world)) <= 0.5
    assert res.distance_m == pytest.approx(world.detector.distance_m, rel=0.01)


def test_m1_reads_the_angle_from_the_modulation_frequency_within_its_resolution():
    from sim.optics import Modulation, angle_resolution_rad

    mod = Modulation(f0_hz=10e3, k_hz_per_rad=5e3, gate_time_s=0.010)
    world, cfg, prior = _world(10.0, 0.2)
    world.modulation = mod
    world.place_detector(world.placement)  # re-place so the detector counts the frequency
    cfg = replace(cfg, modulation_hz=(mod.f0_hz, mod.k_hz_per_rad))
    res = run_plan(world, thesis_strategy("m1", prior, cfg))
    assert res.found
    # no timing enters: the error is the counting resolution, whatever the 150 ms latency
    assert abs(res.bearing_rad - world.detector.bearing_rad) <= 2 * angle_resolution_rad(mod)
