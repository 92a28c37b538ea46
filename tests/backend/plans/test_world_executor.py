"""Plans run on the simulated world through the message vocabulary."""

import pytest

from backend.plans import messages as m
from backend.plans.world_executor import run_plan
from sim.firmware import TransmitterTwin
from sim.plant import Plant
from sim.rig import reference_rig
from sim.world import World
from tests.sim.test_world import SimplePD


def world():
    tx = TransmitterTwin(plant=Plant(reference_rig()), controllers={"pd": SimplePD}, controller_name="pd")
    return World(tx)


def move_plan(target):
    yield m.Laser(True)
    yield m.MoveTo(target)
    got = yield m.WaitFor(("move_done",), timeout_s=5.0)
    t = yield m.Now()
    return got.matched, t


def test_plan_waits_for_move_done_and_returns_its_value():
    w = world()
    matched, t = run_plan(w, move_plan(0.2))
    assert matched.kind == "move_done"
    assert 0.0 < t < 5.0
    assert w.tx.plant.theta_head_rad == pytest.approx(0.2, abs=2e-4)


def test_safe_state_is_reached_when_the_plan_fails():
    def failing():
        yield m.Laser(True)
        yield m.Sweep(1.0, 3.0)
        yield m.Wait(0.1)
        raise RuntimeError("boom")

    w = world()
    with pytest.raises(RuntimeError, match="boom"):
        run_plan(w, failing())
    assert not w.tx.laser_on
    assert w.tx.mode == "position"


def test_unknown_message_is_refused():
    def bad():
        yield "jump"

    with pytest.raises(TypeError, match="unknown plan message"):
        run_plan(world(), bad())
