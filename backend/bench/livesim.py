"""Run a live levelling job's plan (backend/plans/live.py) on a simulated world in lockstep,
without the service: the job-level messages are handled as the job runner does (the simulated
operator places detector i at foot i, prompts are confirmed, requests are answered from a
script), the device messages by ``backend.plans.world_executor.execute``. Used by
``laseralign bench live`` and the plan tests; the service runs the same plan through
``backend.jobs.runner``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from api_schema.jobs import JobCreate, JobPublic, PointPublic
from backend.jobs.devices import simulated_placement
from backend.localization.steps import THESIS_DETECTOR, DetectorSpec
from backend.plans import messages as m
from backend.plans.live import live_plan
from backend.plans.world_executor import execute
from sim.world import World


@dataclass
class LiveRun:
    """What a lockstep live job produced: its points as recorded, the plan's result, every LiveState
    document it emitted (with the simulated time), the prompts, the machine time."""

    points: list[PointPublic]
    result: dict
    states: list[dict] = field(default_factory=list)
    prompts: list[str] = field(default_factory=list)
    machine_time_s: float = 0.0


def live_points(spec: JobCreate) -> list[PointPublic]:
    return [PointPublic(index=i, x_mm=f.x_mm, y_mm=f.y_mm, label=f.label) for i, f in enumerate(spec.feet)]


def run_live(world: World, spec: JobCreate, detector_spec: DetectorSpec = THESIS_DETECTOR,
             requests: Callable[[float, list[dict]], list[dict]] | None = None,
             on_prompt: Callable[[World, m.AskOperator], None] | None = None) -> LiveRun:
    """Drive the live plan to its end on ``world``. ``requests(t_s, states)`` answers each
    ``TakeRequests`` (the operator's stop / soft-foot requests; default none: the job must have a
    ``duration_s``); ``on_prompt(world, msg)`` is called at every prompt after the simulated
    operator's placement (a test's hook: loosen a foot)."""
    if spec.duration_s is None and requests is None:
        raise ValueError("a lockstep live run needs duration_s or a requests script that stops it")
    points = live_points(spec)
    job = JobPublic(id=1, kind="live", state="running", device=spec.device, created_at="", updated_at="",
                    points_total=len(points), points_done=0, spec=spec)
    run = LiveRun(points=list(points), result={})
    t0 = world.tx.t_s
    plan = live_plan(job, points, detector_spec)
    answer = None
    try:
        while True:
            try:
                msg = plan.send(answer)
            except StopIteration as stop:
                run.result.update(stop.value or {})
                break
            answer = None
            if isinstance(msg, m.AskOperator):
                run.prompts.append(msg.text)
                if msg.place:
                    index = msg.detector or 0
                    world.place_detector(simulated_placement(msg.x_mm, msg.y_mm, spec.operator, msg.point_index),
                                         index=index)
                if on_prompt is not None:
                    on_prompt(world, msg)
            elif isinstance(msg, m.RecordPoint):
                known = set(PointPublic.model_fields)
                values = {k: v for k, v in msg.values.items() if k in known}
                run.points[msg.index] = run.points[msg.index].model_copy(update={
                    **values, "state": msg.state, "attempts": msg.attempts, "n_readings": len(msg.readings)})
            elif isinstance(msg, m.UpdateResult):
                run.result.update(msg.values)
            elif isinstance(msg, m.Emit):
                if msg.document.get("type") == "live":
                    run.states.append(msg.document)
            elif isinstance(msg, m.TakeRequests):
                answer = requests(world.tx.t_s, run.states) if requests is not None else []
            elif isinstance(msg, m.Checkpoint):
                pass
            else:
                answer = execute(world, msg)
    finally:
        plan.close()
        world.tx.set_laser(False)
        world.tx.stop()
    run.machine_time_s = world.tx.t_s - t0
    return run
