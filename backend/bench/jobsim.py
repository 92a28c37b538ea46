"""Run a job plan (backend/plans/jobs.py) on the simulated world in lockstep, without the service:
the job-level messages (operator prompt, point records, results) are handled here, the device
messages by ``backend.plans.world_executor.execute``. Used by ``laseralign bench setup`` and the
plan tests; the service runs the same plan through ``backend.jobs.runner`` and the drivers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.jobs.devices import SimulatedOperator
from backend.jobs.grids import grid_points
from backend.plans import messages as m
from backend.plans.jobs import GridOptions, job_plan
from backend.plans.world_executor import execute
from sim.world import World


@dataclass
class JobRun:
    """What a lockstep job produced: the points as stored, the plan's result, the machine time."""

    points: list[PointPublic]
    result: dict
    machine_time_s: float
    placements: dict = field(default_factory=dict)
    prompts: list[str] = field(default_factory=list)
    documents: dict = field(default_factory=dict)  # point index -> its trace documents (last record)


def job_points(spec: JobCreate) -> list[PointPublic]:
    pts = grid_points(spec.grid) if spec.grid is not None else [spec.point]
    return [PointPublic(index=i, x_mm=p.x_mm, y_mm=p.y_mm, label=p.label) for i, p in enumerate(pts)]


def new_job(spec: JobCreate, job_id: int = 1) -> JobPublic:
    n = len(job_points(spec))
    return JobPublic(id=job_id, kind=spec.kind, state="running", device=spec.device, created_at="", updated_at="",
                     points_total=n, points_done=0, spec=spec)


def run_job(world: World, spec: JobCreate, on_message: Callable[[World, object], Exception | None] | None = None,
            points: list[PointPublic] | None = None, options: GridOptions | None = None) -> JobRun:
    """Drive the job's plan to its end on ``world``; the simulated operator places the detector
    where each prompt asks. ``on_message(world, msg)`` is called before each device message
    (a test's hook to block the beam or bump the detector at a given time); if it returns an
    exception, that is thrown into the plan instead of carrying the message out (as the service's
    runner throws ``RecheckPose`` when a device restarted). ``options``: the grid plan's
    ``GridOptions`` (default: the service's)."""
    operator = SimulatedOperator(world)
    points = points if points is not None else job_points(spec)
    by_index = {p.index: p for p in points}
    result: dict = {}
    prompts: list[str] = []
    documents: dict = {}
    t0 = world.tx.t_s
    plan = job_plan(new_job(spec), points, options)
    answer, thrown = None, None
    try:
        while True:
            try:
                msg = plan.send(answer) if thrown is None else plan.throw(thrown)
            except StopIteration as stop:
                result.update(stop.value or {})
                break
            answer, thrown = None, None
            if isinstance(msg, m.AskOperator):
                prompts.append(msg.text)
                operator.place(msg.x_mm, msg.y_mm, spec.operator, msg.point_index)
            elif isinstance(msg, m.RecordPoint):
                known = set(PointPublic.model_fields)
                values = {k: v for k, v in msg.values.items() if k in known}
                documents[msg.index] = msg.documents
                seq = max([p.sequence or 0 for p in by_index.values()], default=0) + 1
                by_index[msg.index] = by_index[msg.index].model_copy(update={
                    **values, "state": msg.state, "attempts": msg.attempts, "n_readings": len(msg.readings),
                    "sequence": seq})
            elif isinstance(msg, m.UpdateResult):
                result.update(msg.values)
            elif isinstance(msg, (m.Checkpoint, m.Emit)):
                pass
            else:
                thrown = on_message(world, msg) if on_message is not None else None
                if thrown is None:
                    answer = execute(world, msg)
    finally:
        plan.close()
        world.tx.set_laser(False)
        world.tx.stop()
    return JobRun([by_index[i] for i in sorted(by_index)], result, world.tx.t_s - t0, dict(operator.placements),
                  prompts, documents)
