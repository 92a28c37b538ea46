"""The known-detector fast path (backend/plans/revisit.py): a move, a settle and a reading, no search."""

from __future__ import annotations

import math

import pytest

from backend.bench.localize import detector_template
from backend.localization.steps import FAST_DETECTOR, THESIS_DETECTOR
from backend.plans import messages as m
from backend.plans.revisit import KnownDetector, RevisitConfig, revisit
from backend.plans.world_executor import execute
from sim.world import Placement, make_world


def world_with_detector(kind: str, distance_mm: float, bearing_rad: float, seed: int = 4):
    w = make_world(seed=seed, controller="best", detector_template=detector_template(kind))
    w.tx.telemetry_on = True
    w.place_detector(Placement(distance_mm * math.cos(bearing_rad), distance_mm * math.sin(bearing_rad)))
    return w


def run(world, plan):
    """Drive a plan on the world; returns (result, messages yielded)."""
    sent, answer = [], None
    try:
        while True:
            msg = plan.send(answer)
            sent.append(msg)
            answer = execute(world, msg)
    except StopIteration as stop:
        return stop.value, sent


@pytest.mark.parametrize("kind, spec", [("thesis", THESIS_DETECTOR), ("fast", FAST_DETECTOR)])
def test_revisit_reads_the_height_without_searching(kind, spec):
    w = world_with_detector(kind, 20000.0, 0.6)
    w.bump_detector(dz_mm=0.25)  # the foot stands 0.25 mm higher
    d, b = w.polar_of(w.placement.x_mm, w.placement.y_mm)
    res, sent = run(w, revisit(KnownDetector(b, d), RevisitConfig(spec=spec, move_controller="best")))
    assert res.found, res.reason
    assert not any(isinstance(x, m.Sweep) for x in sent)  # no search
    assert res.height_mm == pytest.approx(0.25, abs=0.02)
    assert len(res.readings) >= 3
    assert not w.tx.laser_on


def test_an_off_centre_spot_is_recentred_once_from_h():
    w = world_with_detector("thesis", 10000.0, 0.3)
    d, b = w.polar_of(w.placement.x_mm, w.placement.y_mm)
    off = 4.0 / (1000.0 * d)  # 4 mm off centre on the PSD
    res, _ = run(w, revisit(KnownDetector(b + off, d), RevisitConfig(move_controller="best")))
    assert res.found and res.recentred
    assert abs(res.h_mm) < 1.0
    assert res.known.bearing_rad == pytest.approx(b, abs=2e-5)  # the corrected bearing for the next visit


def test_a_detector_that_is_not_there_is_reported_not_found():
    w = world_with_detector("thesis", 10000.0, 0.3)
    d, b = w.polar_of(w.placement.x_mm, w.placement.y_mm)
    w.remove_detector()
    res, sent = run(w, revisit(KnownDetector(b, d), RevisitConfig(move_controller="best")))
    assert not res.found
    assert "not there" in res.reason
    assert not any(isinstance(x, m.Sweep) for x in sent)
