"""Job runner: states, operator confirmation, pause/resume, cancel, recovery after a restart."""

import asyncio

import pytest

from api_schema.jobs import JobCreate, RectangularGrid
from backend.jobs.runner import JobError, JobRunner
from backend.plans import messages as m
from tests.backend.jobs.conftest import WorldExecutor


def toy_plan(job, points):
    for p in points:
        if p.state == "measured":
            continue
        yield m.AskOperator(p.index, p.x_mm, p.y_mm, f"Place the detector at {p.label}")
        yield m.Checkpoint()
        yield m.Laser(True)
        yield m.MoveTo(0.01 * (p.index + 1))
        yield m.WaitFor(("move_done",), 2.0)
        yield m.RecordPoint(p.index, "measured", {"height_mm": float(p.index)}, readings=[(0.0, 0.1, -float(p.index))],
                            documents=[("event", {"point": p.index})], attempts=1)
    return {"points": len(points)}


def grid_spec(**kw):
    return JobCreate(kind="flatness_grid", grid=RectangularGrid(rows=2, columns=2, spacing_x_mm=1000, spacing_y_mm=1000,
                                                         origin_x_mm=2000, origin_y_mm=500),
                     **kw)


async def until(pred, steps=20000):
    for _ in range(steps):
        if pred():
            return
        await asyncio.sleep(0)
    raise AssertionError("condition not reached")


def test_unattended_job_runs_to_completion_and_stores_every_point(repo, world):
    async def main():
        ex = WorldExecutor(world)
        runner = JobRunner(repo, {"default": ex}, toy_plan)
        await runner.start()
        job_id = runner.submit(grid_spec(unattended=True))
        await until(lambda: repo.job(job_id).state == "completed")
        await runner.stop()
        return job_id, ex

    job_id, ex = asyncio.run(main())
    pts = repo.points(job_id)
    assert [p.state for p in pts] == ["measured"] * 4
    assert len(repo.readings(job_id)) == 4
    assert repo.result(job_id) == {"points": 4, "summary": "all 4 points measured"}
    assert ex.safe_calls == 1 and not world.tx.laser_on


def test_job_waits_for_the_operator_until_confirmed(repo, world):
    async def main():
        runner = JobRunner(repo, {"default": WorldExecutor(world)}, toy_plan)
        await runner.start()
        job_id = runner.submit(grid_spec())
        await until(lambda: repo.job(job_id).state == "waiting_for_operator")
        job = repo.job(job_id)
        assert job.prompt.point_index == 0 and "R1C1" in job.prompt.text
        runner.confirm(job_id)
        await until(lambda: repo.job(job_id).points_done == 1 and repo.job(job_id).state == "waiting_for_operator")
        assert repo.job(job_id).prompt.point_index == 1
        runner.cancel(job_id)
        await until(lambda: repo.job(job_id).state == "cancelled")
        await runner.stop()
        return job_id

    job_id = asyncio.run(main())
    assert repo.job(job_id).points_done == 1
    assert not world.tx.laser_on


def test_confirm_when_not_waiting_is_refused(repo, world):
    async def main():
        runner = JobRunner(repo, {"default": WorldExecutor(world)}, toy_plan)
        job_id = runner.submit(grid_spec())
        with pytest.raises(JobError, match="not waiting for the operator"):
            runner.confirm(job_id)

    asyncio.run(main())


def test_pause_and_resume(repo, world):
    async def main():
        runner = JobRunner(repo, {"default": WorldExecutor(world)}, toy_plan)
        await runner.start()
        job_id = runner.submit(grid_spec(unattended=True))
        runner.pause(job_id)
        await until(lambda: repo.job(job_id).state == "paused")
        done_while_paused = repo.job(job_id).points_done
        for _ in range(200):
            await asyncio.sleep(0)
        assert repo.job(job_id).points_done == done_while_paused
        runner.resume(job_id)
        await until(lambda: repo.job(job_id).state == "completed")
        await runner.stop()

    asyncio.run(main())


def test_job_left_running_by_a_dead_process_resumes_at_its_point(repo, world):
    job_id = repo.create_job(grid_spec(unattended=True))
    repo.record_point(job_id, 0, state="measured", readings=[(0.0, 0.0, 0.0)], documents=[], attempts=1,
                      height_mm=0.0)
    repo.update_job(job_id, state="running", current_point=1)

    async def main():
        runner = JobRunner(repo, {"default": WorldExecutor(world)}, toy_plan)
        await runner.start()
        await until(lambda: repo.job(job_id).state == "completed")
        await runner.stop()

    asyncio.run(main())
    readings = repo.readings(job_id)
    assert sorted(r["point_index"] for r in readings) == [0, 1, 2, 3]  # none lost, none twice


def test_failing_plan_marks_the_job_failed_with_the_reason(repo, world):
    def bad_plan(job, points):
        yield m.Laser(True)
        raise RuntimeError("detector fell over")

    async def main():
        ex = WorldExecutor(world)
        runner = JobRunner(repo, {"default": ex}, bad_plan)
        await runner.start()
        job_id = runner.submit(grid_spec())
        await until(lambda: repo.job(job_id).state == "failed")
        await runner.stop()
        return job_id, ex

    job_id, ex = asyncio.run(main())
    assert "detector fell over" in repo.job(job_id).error
    assert ex.safe_calls == 1 and not world.tx.laser_on


def test_unknown_device_is_refused(repo, world):
    runner = JobRunner(repo, {"default": WorldExecutor(world)}, toy_plan)
    with pytest.raises(JobError, match="device 'tx9' is not connected"):
        runner.submit(grid_spec(device="tx9"))


def test_cancel_runs_the_plans_own_clean_up_messages(repo, world):
    cleaned = []

    def plan_with_cleanup(job, points):
        try:
            yield m.Laser(True)
            while True:
                yield m.Checkpoint()
                yield m.Wait(0.01)
        finally:
            yield m.Laser(False)
            cleaned.append(True)

    async def main():
        runner = JobRunner(repo, {"default": WorldExecutor(world)}, plan_with_cleanup)
        await runner.start()
        job_id = runner.submit(grid_spec())
        await until(lambda: repo.job(job_id).state == "running" and world.tx.laser_on)
        runner.cancel(job_id)
        await until(lambda: repo.job(job_id).state == "cancelled")
        await runner.stop()

    asyncio.run(main())
    assert cleaned == [True]
    assert not world.tx.laser_on
