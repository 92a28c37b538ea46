"""The same plan gives the same answers through DeviceExecutor over the pty emulator (lockstep)
as through world_executor directly on the world."""

import asyncio
import math

import pytest

from backend.devices.executor import run_plan as run_on_devices
from backend.plans import messages as m
from backend.plans.world_executor import run_plan as run_on_world
from tests.backend.devices.harness import DETECTOR_BEARING_RAD, harness, make_world


def locate_plan():
    """Move next to the detector, sweep across it, and report what came back."""
    yield m.Laser(True)
    yield m.MoveTo(DETECTOR_BEARING_RAD - 0.01)
    moved = yield m.WaitFor(("move_done",), timeout_s=5.0)
    yield m.Sweep(0.02, DETECTOR_BEARING_RAD + 0.01)
    swept = yield m.WaitFor(("exit",), timeout_s=5.0)
    rest = yield m.Wait(0.2)
    t_end = yield m.Now()
    return moved, swept, rest, t_end


def summary(result):
    moved, swept, rest, t_end = result
    events = [(e.kind, e.t_detector_s, e.t_arrival_s, e.h_mm, e.v_mm) for e in swept.events]
    readings = [(r.t_sample_s, r.h_mm if r.on else 0.0, r.on) for r in swept.readings + rest.readings]
    telemetry = [(s.t_s, s.theta_rad, s.voltage_v, s.current_a) for s in moved.telemetry + swept.telemetry]
    notices = [(n.kind, n.t_s, n.theta_rad) for n in moved.notices + swept.notices + rest.notices]
    return dict(t_end=t_end, matched=(moved.matched.kind, moved.matched.t_s, swept.matched.kind),
                events=events, readings=readings, telemetry=telemetry, notices=notices)


def flat(xs):
    return [v for x in xs for v in (x if isinstance(x, tuple) else (x,)) if not isinstance(v, str)]


@pytest.mark.parametrize("kind", ["pty", "inprocess"])
def test_plan_over_the_devices_equals_the_plan_on_the_world(kind):
    world = make_world()
    world.tx.telemetry_on = True
    expected = summary(run_on_world(world, locate_plan()))

    async def main():
        async with harness(kind) as h:
            await h.tx.set_telemetry(True)
            return summary(await run_on_devices(h.devices.executor(), locate_plan()))

    got = asyncio.run(main())
    assert [e[0] for e in expected["events"]] == ["entry", "exit"]
    assert len(expected["telemetry"]) > 100 and len(expected["readings"]) > 10
    for key in expected:
        exp, act = expected[key], got[key]
        if isinstance(exp, list):
            assert len(act) == len(exp), key
            assert [x for e in exp for x in e if isinstance(x, str)] == [x for a in act for x in a
                                                                         if isinstance(x, str)]
        assert flat(act if isinstance(act, list) else [act]) == pytest.approx(
            flat(exp if isinstance(exp, list) else [exp]), abs=2e-6), key


def test_safe_state_is_reached_over_the_devices_when_the_plan_fails():
    def failing():
        yield m.Laser(True)
        yield m.Sweep(1.0, 3.0)
        yield m.Wait(0.1)
        raise RuntimeError("boom")

    async def main():
        async with harness("inprocess") as h:
            with pytest.raises(RuntimeError, match="boom"):
                await run_on_devices(h.devices.executor(), failing())
            return await h.tx.get_status()

    status = asyncio.run(main())
    assert not status.laser_on and status.mode == "position"
    assert math.isfinite(status.theta_rad)
