"""Several detectors in one world (issue 13 item 1): slots sharing the head-angle trajectory, slot 0
bit for bit the one-detector world, each further slot its own seeded stream, tagged records."""

import math

import pytest

from backend.plans import messages as m
from backend.plans.world_executor import run_plan
from sim.optics import Detector
from sim.world import Placement, World
from tests.sim.test_world import make_tx

BEARINGS_RAD = (0.1, 0.3, -0.2)


def at(bearing_rad: float, distance_mm: float = 10000.0) -> Placement:
    return Placement(distance_mm * math.cos(bearing_rad), distance_mm * math.sin(bearing_rad))


def world_with(n_detectors: int, placed: tuple[int, ...], seed: int = 3) -> World:
    world = World(make_tx(seed), detector_template=Detector(distance_m=10.0, bearing_rad=0.0), seed=seed,
                  n_detectors=n_detectors)
    for i in placed:
        world.place_detector(at(BEARINGS_RAD[i]), index=i)
    return world


def sweep_over(bearing_rad: float, detector: int | None = None):
    """Park just before ``bearing_rad``, sweep across it, wait for the exit (of ``detector``)."""
    yield m.Laser(True)
    yield m.MoveTo(bearing_rad - 0.01)
    yield m.WaitFor(("move_done",), timeout_s=5.0)
    yield m.Sweep(0.02, bearing_rad + 0.01)
    swept = yield m.WaitFor(("exit",), timeout_s=3.0, detector=detector)
    return swept


def records(arrivals: m.Arrivals, index: int):
    ev = [(e.kind, e.t_true_s, e.t_detector_s, e.t_arrival_s, e.h_mm, e.v_mm) for e in arrivals.events
          if e.detector == index]
    rd = [(r.t_sample_s, r.t_arrival_s, r.on, r.h_mm if r.on else None) for r in arrivals.readings
          if r.detector == index]
    return ev, rd


def test_slot_0_gives_the_one_detector_world_bit_for_bit_whatever_else_stands():
    alone = run_plan(world_with(1, (0,)), sweep_over(BEARINGS_RAD[0]))
    crowded = run_plan(world_with(3, (0, 1, 2)), sweep_over(BEARINGS_RAD[0], detector=0))
    assert [e.kind for e in alone.events] == ["entry", "exit"]
    assert records(crowded, 0) == records(alone, 0)  # exact equality: same seeds, same floats
    assert {e.detector for e in alone.events} == {0}


def test_each_detector_sees_the_beam_only_when_the_head_points_at_it_and_is_tagged():
    world = world_with(2, (0, 1))

    def plan():
        first = yield from sweep_over(BEARINGS_RAD[0], detector=0)
        second = yield from sweep_over(BEARINGS_RAD[1], detector=1)
        return first, second

    first, second = run_plan(world, plan())
    assert [(e.kind, e.detector) for e in first.events] == [("entry", 0), ("exit", 0)]
    assert [(e.kind, e.detector) for e in second.events] == [("entry", 1), ("exit", 1)]
    assert first.matched.detector == 0 and second.matched.detector == 1
    # the spot is on a PSD only while the head points at that detector
    assert {r.detector for r in first.readings if r.on} == {0}
    assert {r.detector for r in second.readings if r.on} == {1}
    assert {r.detector for r in first.readings} == {0, 1}  # both sample all the time, off-PSD as NaN
    assert all(math.isnan(r.h_mm) for r in first.readings if r.detector == 1)


def test_wait_for_a_detector_ignores_the_others_beam_events():
    world = world_with(2, (0, 1))
    got = run_plan(world, sweep_over(BEARINGS_RAD[0], detector=1))  # detector 1 never sees this sweep
    assert got.matched is None
    assert [e.kind for e in got.events if e.detector == 0] == ["entry", "exit"]


def test_further_slots_have_their_own_streams_and_the_truth_lists_every_detector():
    world = world_with(3, (0, 1, 2))
    world.tx.set_laser(True)
    out = world.advance(0.5)
    noise = {i: [r.t_arrival_s for r in out.readings if r.detector == i] for i in range(3)}
    assert all(noise[i] for i in range(3)) and noise[1] != noise[2] != noise[0]  # own jitter streams
    truth = world.truth()
    assert [d["index"] for d in truth["detectors"]] == [0, 1, 2]
    assert truth["detectors"][1]["bearing_rad"] == pytest.approx(BEARINGS_RAD[1])
    assert truth["detector_bearing_rad"] == pytest.approx(BEARINGS_RAD[0])  # the old keys: slot 0


def test_bump_and_remove_act_on_one_slot():
    world = world_with(3, (0, 1, 2))
    before = world.detectors[0].detector
    world.bump_detector(dz_mm=0.5, index=2)
    assert world.detectors[2].detector.centre_height_mm == pytest.approx(0.5)
    assert world.detector == before and world.detectors[1].detector.centre_height_mm == 0.0
    world.remove_detector(index=1)
    assert [d["index"] for d in world.truth()["detectors"]] == [0, 2] and world.placement is not None
    with pytest.raises(ValueError, match="no detector is placed in slot 1"):
        world.bump_detector(dz_mm=1.0, index=1)


@pytest.mark.parametrize("bad", [3, -1])
def test_a_detector_index_outside_the_world_is_refused(bad):
    with pytest.raises(ValueError, match=r"detector index .*: this world has 3 detector\(s\), 0..2"):
        world_with(3, ()).place_detector(at(0.1), index=bad)


@pytest.mark.parametrize("n", [0, 9])
def test_a_world_has_1_to_8_detectors(n):
    with pytest.raises(ValueError, match="n_detectors must be 1..8"):
        World(make_tx(), n_detectors=n)
