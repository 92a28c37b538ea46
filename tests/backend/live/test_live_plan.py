"""The live plan (backend/plans/live.py) in lockstep on a world with four detectors: a lost foot
is marked lost while the cycle goes on with the others, is found again by a window search once its
detector is back, and a stop while it is lost records it failed (never a success that did not happen)."""

from __future__ import annotations

import pytest

from api_schema.jobs import JobCreate, SimOperator
from backend.bench.livesim import run_live
from backend.bench.localize import detector_template
from backend.jobs.outcome import final_state
from sim.world import make_world

FEET = [{"x_mm": 4000, "y_mm": -600, "label": "A"}, {"x_mm": 5200, "y_mm": -600, "label": "B"},
        {"x_mm": 5200, "y_mm": 600, "label": "C"}, {"x_mm": 4000, "y_mm": 600, "label": "D"}]


def world4(seed: int = 2):
    w = make_world(seed=seed, controller="best", detector_template=detector_template("thesis"), n_detectors=4)
    w.tx.telemetry_on = True
    return w


def spec(**extra) -> JobCreate:
    return JobCreate(kind="live", feet=FEET, unattended=True, operator=SimOperator(placement_error_mm=10, seed=5),
                     **extra)


class Script:
    """The operator's side: take a detector away after two cycles, put it back later, then stop."""

    def __init__(self, world, index: int, put_back: bool):
        self.world, self.index, self.put_back = world, index, put_back
        self.removed_at = self.back_at = None
        self.placement = None

    def __call__(self, t_s: float, states: list[dict]) -> list[dict]:
        last = states[-1] if states else None
        if last is None:
            return []
        foot = last["feet"][self.index]
        if self.removed_at is None and last["cycles"] >= 2:
            self.placement = self.world.detectors[self.index].placement
            self.world.remove_detector(index=self.index)
            self.removed_at = t_s
        elif (self.removed_at is not None and self.back_at is None and foot["state"] == "lost"
              and t_s > self.removed_at + 3):
            if not self.put_back:
                return [{"kind": "stop"}]
            self.world.place_detector(self.placement, index=self.index)
            self.back_at = t_s
        elif self.back_at is not None and foot["state"] == "live" and foot["updated_at_s"] > self.back_at + 1:
            return [{"kind": "stop"}]
        return []


def test_a_lost_foot_is_marked_lost_the_cycle_goes_on_and_it_is_found_again():
    w = world4()
    script = Script(w, 1, put_back=True)
    run = run_live(w, spec(), requests=script)
    assert script.back_at is not None
    lost = [s for s in run.states if s["feet"][1]["state"] == "lost"]
    assert lost, "foot B was never marked lost"
    assert all(s["feet"][1]["shim_mm"] is None for s in lost)  # no shim from a stale height
    # while B was lost the others were refreshed
    during = [s for s in lost if s["t_s"] < script.back_at]
    for k in (0, 2, 3):
        assert during[-1]["feet"][k]["updated_at_s"] > lost[0]["t_s"]
    assert run.result["live"]["feet"][1]["state"] == "live"
    assert [p.state for p in run.points] == ["measured"] * 4
    assert final_state(run.points)[0] == "completed"


def test_stop_while_a_foot_is_lost_records_it_failed():
    w = world4(seed=3)
    run = run_live(w, spec(), requests=Script(w, 2, put_back=False))
    assert [p.state for p in run.points] == ["measured", "measured", "failed", "measured"]
    assert run.points[2].failure_reason == "detector lost"
    assert final_state(run.points)[0] == "incomplete"


def test_duration_ends_the_cycle_and_every_foot_is_refreshed_each_cycle():
    w = world4(seed=4)
    run = run_live(w, spec(duration_s=4.0, reference="least-squares", shim_set_mm=[0.05, 0.1, 0.2]))
    assert run.result["ended_by"] == "duration"
    final = run.result["live"]
    assert final["cycles"] >= 3
    for f in final["feet"]:
        assert f["state"] == "live" and f["n_readings"] >= 2 * final["cycles"]
        assert f["shim_mm"] is not None and round(f["shim_mm"] / 0.05, 6) == pytest.approx(round(f["shim_mm"] / 0.05))
