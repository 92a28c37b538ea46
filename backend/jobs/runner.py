"""The job runner: one worker per device, explicit states, plans executed message by message.

States: queued -> running <-> paused, running <-> waiting_for_operator, then completed, failed or
cancelled. One job per device at a time, in submission order. Cancel works in every state; the
device's safe state (motor stopped, laser off) is reached whatever happens. Jobs that were
active when the service stopped (even by kill -9) are taken up again at start: the plan skips
the points already stored, so no reading is lost or duplicated.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

from api_schema.jobs import FINAL_STATES, JobCreate, JobPublic, PointPublic, Prompt
from backend.plans import messages as m
from backend.storage.repo import Repo

log = logging.getLogger(__name__)

PlanFactory = Callable[[JobPublic, list[PointPublic]], Generator]


class JobError(ValueError):
    """A request the job's state does not allow (mapped to 409 by the routes)."""


@dataclass
class _Control:
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    cancel: bool = False
    pause: bool = False
    confirmed: bool = False


class JobRunner:
    def __init__(self, repo: Repo, executors: dict, plan_factory: PlanFactory,
                 publish: Callable[[dict], None] = lambda doc: None):
        self.repo = repo
        self.executors = executors
        self.plan_factory = plan_factory
        self.publish = publish
        self._controls: dict[int, _Control] = {}
        self._kick: dict[str, asyncio.Event] = {device: asyncio.Event() for device in executors}
        self._workers: list[asyncio.Task] = []
        self._running: dict[str, int] = {}  # device -> job being run

    # ---- lifecycle ----------------------------------------------------------------------------
    async def start(self) -> None:
        for device in self.executors:
            self._kick[device].set()  # pick up jobs left active by a previous process
            self._workers.append(asyncio.create_task(self._worker(device), name=f"jobs-{device}"))

    async def stop(self) -> None:
        for t in self._workers:
            t.cancel()
        for t in self._workers:
            try:
                await t
            except asyncio.CancelledError:
                pass
        self._workers.clear()

    # ---- requests -------------------------------------------------------------------------------
    def submit(self, spec: JobCreate) -> int:
        if spec.device not in self.executors:
            raise JobError(f"device {spec.device!r} is not connected; connected: {', '.join(self.executors)}")
        if spec.kind == "flatness_grid" and spec.grid is None:
            raise JobError("a flatness_grid job needs a grid")
        if spec.kind != "flatness_grid" and spec.point is None:
            raise JobError(f"a {spec.kind} job needs a point")
        job_id = self.repo.create_job(spec)
        self._kick[spec.device].set()
        self._publish_state(job_id)
        return job_id

    def _control(self, job_id: int) -> _Control:
        return self._controls.setdefault(job_id, _Control())

    def _active(self, job_id: int) -> JobPublic:
        job = self.repo.job(job_id)
        if job.state in FINAL_STATES:
            raise JobError(f"job {job_id} is {job.state}")
        return job

    def confirm(self, job_id: int) -> None:
        job = self._active(job_id)
        if job.state != "waiting_for_operator":
            raise JobError(f"job {job_id} is {job.state}, not waiting for the operator")
        c = self._control(job_id)
        c.confirmed = True
        c.wake.set()

    def pause(self, job_id: int) -> None:
        self._active(job_id)
        c = self._control(job_id)
        c.pause = True
        c.wake.set()

    def resume(self, job_id: int) -> None:
        job = self._active(job_id)
        if job.state != "paused" and not self._control(job_id).pause:
            raise JobError(f"job {job_id} is {job.state}, not paused")
        c = self._control(job_id)
        c.pause = False
        if job.state == "paused" and job_id not in self._running_ids():
            self.repo.update_job(job_id, state="queued")
            self._kick[job.device].set()
        c.wake.set()

    def cancel(self, job_id: int) -> None:
        job = self._active(job_id)
        c = self._control(job_id)
        c.cancel = True
        c.wake.set()
        if job.state in ("queued", "paused") and job_id not in self._running_ids():
            self.repo.update_job(job_id, state="cancelled", prompt=None)
            self._publish_state(job_id)

    def _running_ids(self) -> set[int]:
        return set(self._running.values())

    # ---- the worker -----------------------------------------------------------------------------
    async def _worker(self, device: str) -> None:
        while True:
            await self._kick[device].wait()
            self._kick[device].clear()
            while True:
                nxt = next((j for j in self.repo.active_jobs() if j.device == device and j.state != "paused"), None)
                if nxt is None:
                    break
                self._running[device] = nxt.id
                try:
                    await self._run(nxt)
                finally:
                    self._running.pop(device, None)

    def _publish_state(self, job_id: int) -> None:
        job = self.repo.job(job_id)
        self.publish({"type": "job", "job_id": job_id, "state": job.state, "points_done": job.points_done,
                      "points_total": job.points_total, "current_point": job.current_point,
                      "prompt": job.prompt.model_dump() if job.prompt else None})

    def _set(self, job_id: int, **fields) -> None:
        self.repo.update_job(job_id, **fields)
        self._publish_state(job_id)

    async def _checkpoint(self, job_id: int, c: _Control) -> None:
        if c.cancel:
            raise m.Cancelled()
        if c.pause:
            self._set(job_id, state="paused")
            while c.pause and not c.cancel:
                c.wake.clear()
                await c.wake.wait()
            if c.cancel:
                raise m.Cancelled()
            self._set(job_id, state="running")

    async def _ask_operator(self, job_id: int, msg: m.AskOperator, executor, spec: JobCreate, c: _Control) -> None:
        prompt = Prompt(point_index=msg.point_index, x_mm=msg.x_mm, y_mm=msg.y_mm, text=msg.text)
        self._set(job_id, state="waiting_for_operator", prompt=prompt, current_point=msg.point_index)
        simulated = hasattr(executor, "operator_place")
        if not (spec.unattended and simulated):
            c.confirmed = False
            while not c.confirmed and not c.cancel:
                c.wake.clear()
                await c.wake.wait()
        if c.cancel:
            raise m.Cancelled()
        if simulated:  # the simulated operator's hands put the detector where the prompt asked
            await executor.operator_place(msg.x_mm, msg.y_mm, spec.operator, msg.point_index)
        self._set(job_id, state="running", prompt=None)

    async def _unwind(self, plan, executor, max_messages: int = 100) -> None:
        """Throw Cancelled into the plan and carry out the device messages its clean-up yields
        (for example the laser off in a ``finally``), without asking or recording anything."""
        job_messages = (m.AskOperator, m.RecordPoint, m.Emit, m.Checkpoint, m.UpdateResult)
        try:
            msg = plan.throw(m.Cancelled())
            for _ in range(max_messages):
                answer = None if isinstance(msg, job_messages) else await executor.execute(msg)
                msg = plan.send(answer)
        except (m.Cancelled, StopIteration):
            pass

    async def _run(self, job: JobPublic) -> None:
        c = self._control(job.id)
        if c.cancel:
            self._set(job.id, state="cancelled", prompt=None)
            return
        executor = self.executors[job.device]
        self._set(job.id, state="running", error=None)
        plan = self.plan_factory(job, self.repo.points(job.id))
        answer = None
        try:
            while True:
                try:
                    msg = plan.send(answer)
                except StopIteration as stop:
                    self.repo.merge_result(job.id, stop.value or {})
                    self._set(job.id, state="completed", prompt=None)
                    return
                answer = None
                try:
                    if isinstance(msg, m.Checkpoint):
                        await self._checkpoint(job.id, c)
                    elif isinstance(msg, m.AskOperator):
                        await self._ask_operator(job.id, msg, executor, job.spec, c)
                    elif isinstance(msg, m.RecordPoint):
                        self.repo.record_point(job.id, msg.index, state=msg.state, readings=msg.readings,
                                               documents=msg.documents, attempts=msg.attempts, **msg.values)
                        self._set(job.id, current_point=msg.index)
                    elif isinstance(msg, m.UpdateResult):
                        self.repo.merge_result(job.id, msg.values)
                    elif isinstance(msg, m.Emit):
                        self.publish({"job_id": job.id, **msg.document})
                    else:
                        answer = await executor.execute(msg)
                except m.Cancelled:
                    await self._unwind(plan, executor)
                    self._set(job.id, state="cancelled", prompt=None)
                    return
        except Exception as exc:  # the job fails; the service goes on
            log.exception("job %s failed", job.id)
            self._set(job.id, state="failed", prompt=None, error=f"{type(exc).__name__}: {exc}")
        finally:
            try:
                plan.close()
            except RuntimeError:  # a plan that still yields while being closed
                log.warning("job %s: plan did not close cleanly", job.id)
            await executor.safe_state()
            self._controls.pop(job.id, None)
