"""The flatness_grid plan on the simulated world: heights, drift check and drift correction."""

import asyncio

import numpy as np

from api_schema.jobs import FINAL_STATES, JobCreate, RectangularGrid
from backend.jobs.devices import open_node
from backend.jobs.results import job_results
from backend.jobs.runner import JobRunner
from backend.plans.jobs import job_plan
from backend.settings import Settings


def run_grid(repo, drift_mm_per_s, correct):
    settings = Settings(sim_realtime=False)  # the simulator behind the protocol, in lockstep
    spec = JobCreate(kind="flatness_grid", unattended=True, drift_correct=correct,
                     grid=RectangularGrid(rows=2, columns=2, spacing_x_mm=3000, spacing_y_mm=3000),
                     transmitter_x_mm=settings.sim_tx_x_mm, transmitter_y_mm=settings.sim_tx_y_mm)

    async def main():
        node = await open_node(settings, lambda doc: None)
        node.world.laser_drift_mm_per_s = drift_mm_per_s
        runner = JobRunner(repo, {"default": node}, job_plan)
        await runner.start()
        job_id = runner.submit(spec)
        for _ in range(30000):  # bounded: at most 300 s
            if repo.job(job_id).state in FINAL_STATES:
                break
            await asyncio.sleep(0.01)
        await runner.stop()
        await node.close()
        return job_id, node

    job_id, node = asyncio.run(main())
    world, ex = node.world, node
    job = repo.job(job_id)
    pts = repo.points(job_id)
    truth = np.array([float(world.surface_height_mm(ex.placements[p.index].x_mm, ex.placements[p.index].y_mm))
                      for p in pts])
    return job, pts, truth


def test_grid_revisits_the_first_point_and_corrects_the_drift(repo):
    drift = 0.002  # mm/s: 2 um per second of job time
    job, pts, truth = run_grid(repo, drift, correct=True)
    assert job.state == "completed", job.error
    revisits = job.result["drift_revisits"]
    assert len(revisits) == 1
    res = job_results(pts, None, revisits=revisits, correct=True)
    assert res["drift"]["drift_mm"] < -0.01  # the laser rises, so heights (-v) fall: the drift is seen
    meas = np.array([p.height_mm for p in pts])
    raw_err = np.abs((meas - meas[0]) - (truth - truth[0])).max()
    seq = np.array([p.sequence for p in pts], dtype=float)
    corrected = meas - res["drift"]["rate_mm_per_point"] * (seq - seq[0])
    corr_err = np.abs((corrected - corrected[0]) - (truth - truth[0])).max()
    assert corr_err < raw_err / 3


# ---- rough setup (issue 10): the job on the world in lockstep, without the service -------------

import math  # noqa: E402

import pytest  # noqa: E402

from backend.bench.jobsim import run_job  # noqa: E402
from backend.jobs.devices import build_world  # noqa: E402
from backend.plans import messages as m  # noqa: E402
from backend.plans.jobs import RecheckPose  # noqa: E402
from backend.plans.measuring import SETTLE_S  # noqa: E402

ENTERED = (-1500.0, -1500.0)  # the operator enters the service's default pose, heading 0


def rough_world(dx_mm=0.0, dy_mm=0.0, heading_rad=0.0):
    """The served simulator's world with the transmitter really standing (dx, dy, heading) off
    the entered pose."""
    world = build_world(Settings(sim_tx_x_mm=ENTERED[0] + dx_mm, sim_tx_y_mm=ENTERED[1] + dy_mm,
                                 sim_tx_heading_rad=heading_rad))
    world.tx.telemetry_on = True
    return world


def rough_spec(rows, columns, **kw):
    return JobCreate(kind="flatness_grid", unattended=True, drift_check=False, transmitter_x_mm=ENTERED[0],
                     transmitter_y_mm=ENTERED[1],
                     grid=RectangularGrid(rows=rows, columns=columns, spacing_x_mm=2000, spacing_y_mm=2000), **kw)


ISSUE_SCENARIOS = [(3, 3, 0.0, 0.0, 0.05), (3, 3, 0.0, 0.0, 0.15), (4, 5, 250.0, -180.0, 0.12)]


@pytest.mark.parametrize(("rows", "columns", "dx", "dy", "dh"), ISSUE_SCENARIOS)
def test_trusting_the_entered_pose_loses_points(rows, columns, dx, dy, dh):
    """The issue's failures, reproduced: with no tolerance the windows are the placement only."""
    run = run_job(rough_world(dx, dy, dh), rough_spec(rows, columns, transmitter_position_tolerance_mm=0.0,
                                                      transmitter_heading_tolerance_rad=0.0))
    failed = [p for p in run.points if p.state != "measured"]
    assert failed and all(p.failure_reason == "not found in window" for p in failed)


@pytest.mark.parametrize(("rows", "columns", "dx", "dy", "dh"), ISSUE_SCENARIOS)
def test_default_tolerances_measure_every_point_of_a_rough_setup(rows, columns, dx, dy, dh):
    world = rough_world(dx, dy, dh)
    run = run_job(world, rough_spec(rows, columns))
    assert [p.state for p in run.points] == ["measured"] * rows * columns
    pose = run.result["pose"]
    assert math.hypot(pose["x_mm"] - world.tx_x_mm, pose["y_mm"] - world.tx_y_mm) < 60.0
    assert abs(pose["heading_rad"] - dh) < 0.01


def test_null_heading_searches_the_full_turn_and_finds_the_first_detector():
    world = rough_world(120.0, -90.0, heading_rad=2.4)  # the head's zero points almost backwards
    spec = JobCreate(kind="measure", unattended=True, point={"x_mm": 1500.0, "y_mm": -1500.0},
                     transmitter_x_mm=ENTERED[0], transmitter_y_mm=ENTERED[1], transmitter_heading_rad=None)
    run = run_job(world, spec)
    (p,) = run.points
    assert p.state == "measured", p.failure_reason
    truth = world.polar_of(run.placements[0].x_mm, run.placements[0].y_mm)
    assert abs(math.remainder(p.bearing_rad - truth[1], 2 * math.pi)) < 1e-3
    assert abs(p.distance_m - truth[0]) < 0.05 * truth[0]


# ---- blocked beam and bumped detector ----------------------------------------------------------


class AtMeasurement:
    """A hook that acts once, when the first measuring window of a point begins (the settling Wait
    that opens ``averaged_readings``), on the chosen point."""

    def __init__(self, act, point_xy=None):
        self.act, self.point_xy, self.done = act, point_xy, False

    def __call__(self, world, msg):
        near = self.point_xy is None or (world.placement is not None and math.hypot(
            world.placement.x_mm - self.point_xy[0], world.placement.y_mm - self.point_xy[1]) < 200)
        if not self.done and near and isinstance(msg, m.Wait) and msg.dt_s == SETTLE_S:
            self.done = True
            self.act(world)


def single_measure(**kw):
    return JobCreate(kind="measure", unattended=True, point={"x_mm": 1500.0, "y_mm": 500.0},
                     transmitter_x_mm=ENTERED[0], transmitter_y_mm=ENTERED[1], **kw)


def test_a_person_in_the_beam_is_waited_out_and_the_point_measured_again():
    def block(world):
        world.beam_blocks.append((world.tx.t_s + 0.2, world.tx.t_s + 3.2))

    world = rough_world()
    run = run_job(world, single_measure(), on_message=AtMeasurement(block))
    (p,) = run.points
    assert p.state == "measured" and p.attempts == 2
    assert p.spread_mm <= 0.05


def test_a_beam_blocked_longer_than_the_timeout_fails_the_point_as_beam_blocked():
    def block(world):
        world.beam_blocks.append((world.tx.t_s + 0.2, math.inf))

    run = run_job(rough_world(), single_measure(beam_block_timeout_s=1.0), on_message=AtMeasurement(block))
    (p,) = run.points
    assert p.state == "failed" and p.failure_reason == "beam blocked"


def _split_advance(world, t_event_s, event):
    """Let ``event(world)`` happen at ``t_event_s`` inside whichever advance spans it."""
    advance = world.advance

    def advance_split(dt_s):
        t0 = world.tx.t_s
        if not (t0 <= t_event_s < t0 + dt_s) or getattr(advance_split, "fired", False):
            return advance(dt_s)
        advance_split.fired = True
        first = advance(round((t_event_s - t0) / 0.002) * 0.002)
        event(world)
        rest = advance(dt_s - (world.tx.t_s - t0))
        for name in ("telemetry", "notices", "events", "readings"):
            getattr(first, name).extend(getattr(rest, name))
        return first

    world.advance = advance_split


def test_a_detector_bumped_during_its_measurement_fails_the_gate_and_is_measured_again():
    def bump_soon(world):
        _split_advance(world, world.tx.t_s + 0.3, lambda w: w.bump_detector(dy_mm=1.5, dz_mm=0.4))

    world = rough_world()
    run = run_job(world, single_measure(), on_message=AtMeasurement(bump_soon))
    (p,) = run.points
    assert p.state == "measured" and p.attempts == 2
    assert p.spread_mm <= 0.05


# ---- device restart: the re-check step ---------------------------------------------------------


def test_a_restart_rechecks_a_measured_point_and_reregisters_when_the_head_zero_moved():
    from dataclasses import replace

    spec = rough_spec(2, 2)
    points_xy = [(0.0, 0.0), (2000.0, 0.0), (2000.0, 2000.0), (0.0, 2000.0)]  # serpentine order
    state = {"thrown": False}

    def reboot(world, msg):
        pl = world.placement
        if state["thrown"] or pl is None or math.hypot(pl.x_mm - points_xy[2][0], pl.y_mm - points_xy[2][1]) > 200:
            return None
        state["thrown"] = True  # the transmitter restarts: its head zero and laser plane moved
        world.laser = replace(world.laser, heading_rad=world.laser.heading_rad + 0.01)
        world.laser_height_mm += 0.3
        return RecheckPose("transmitter rebooted")

    run = run_job(rough_world(), spec, on_message=reboot)
    assert [p.state for p in run.points] == ["measured"] * 4
    (check,) = run.result["reboot_checks"]
    assert check["point_index"] == 0 and check["measured"] and not check["agrees"] and check["re_registered"]
    assert check["beam_shift_mm"] > 5.0
    assert check["laser_height_change_mm"] == pytest.approx(-0.3, abs=0.05)
    assert any("restarted" in text for text in run.prompts)


# ---- honest final states -------------------------------------------------------------------------


def _plan_failing(failing: dict):
    def plan(job, points):
        for p in points:
            state = "failed" if p.index in failing else "measured"
            values = {"failure_reason": failing[p.index]} if state == "failed" else {"height_mm": 0.1}
            yield m.RecordPoint(p.index, state, values, [], [], 1)
        return {"points_failed": len(failing)}
    return plan


@pytest.mark.parametrize(("failing", "state"), [
    ({}, "completed"),
    ({1: "beam blocked", 3: "not found in window"}, "incomplete"),
    ({0: "quality gate", 1: "beam blocked", 2: "not found in window", 3: "not found in window"}, "failed"),
])
def test_the_final_state_and_its_words_follow_the_points(repo, failing, state):
    from backend.jobs.runner import JobRunner as Runner
    from tests.backend.jobs.conftest import WorldExecutor
    from tests.backend.jobs.test_runner import grid_spec, until

    async def main(world):
        runner = Runner(repo, {"default": WorldExecutor(world)}, _plan_failing(failing))
        await runner.start()
        job_id = runner.submit(grid_spec(unattended=True))
        await until(lambda: repo.job(job_id).state in FINAL_STATES)
        await runner.stop()
        return job_id

    job_id = asyncio.run(main(rough_world()))
    job, pts = repo.job(job_id), repo.points(job_id)
    assert job.state == state
    assert {p.index: p.failure_reason for p in pts if p.state == "failed"} == failing
    summary = job.result["summary"]
    if state == "completed":
        assert job.error is None and summary == "all 4 points measured"
    else:
        assert job.error == summary
        for reason in failing.values():
            assert reason in summary
        assert summary.startswith("2 of 4 points measured" if state == "incomplete" else "no point measured")


def test_a_point_planned_on_the_transmitter_fails_with_its_reason_and_the_job_goes_on():
    """A free grid whose first point is the transmitter's entered position (a form left at its
    defaults; the transmitter really stands 300 mm off, so a detector can be put there): from the
    entered pose the bearing is undefined, and this used to end the whole job with a
    ZeroDivisionError in Pose.predict. The point fails, named; the others are measured."""
    from api_schema.jobs import FreeGrid, GridPoint
    from backend.plans.point import AT_TRANSMITTER

    pts = [GridPoint(x_mm=ENTERED[0], y_mm=ENTERED[1], label="on tx"), GridPoint(x_mm=0.0, y_mm=0.0),
           GridPoint(x_mm=2000.0, y_mm=0.0)]
    spec = JobCreate(kind="flatness_grid", unattended=True, drift_check=False, transmitter_x_mm=ENTERED[0],
                     transmitter_y_mm=ENTERED[1], grid=FreeGrid(points=pts))
    run = run_job(rough_world(300.0, 0.0), spec)
    first, *rest = run.points
    assert first.state == "failed" and first.failure_reason == AT_TRANSMITTER, first
    assert all(p.state == "measured" for p in rest), [(p.state, p.failure_reason) for p in rest]
