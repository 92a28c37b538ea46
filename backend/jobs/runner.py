"""The job runner: one worker per device, explicit states, plans executed message by message.

States: queued -> running <-> paused, running <-> waiting_for_operator, running <-> waiting_for_device,
then completed, incomplete, failed or cancelled. A lost device link (``m.DeviceUnavailable`` from the
executor) suspends the job in ``waiting_for_device`` until the link is back (or ``link_timeout_s``),
then the plan is re-created from the stored points: the interrupted point is measured again from
its start, nothing measured is lost or doubled (docs/service.md "Lost links").
One job per device at a time, in submission order. Cancel works in every state; the device's
safe state (motor stopped, laser off) is reached whatever happens. Jobs that were active when the
service stopped (even by kill -9) are taken up again at start: the plan skips
the points already stored, so no reading is lost or duplicated.

Stopping the service (``stop``: SIGTERM, Ctrl-C, a container stop) does what bluesky's RunEngine
does on a stop request: the device message being carried out is interrupted, ``ServiceStopping``
(a ``Cancelled``) is thrown into every running plan and whatever its clean-up still yields (the
laser off in a ``finally``) is executed; then the device's safe state. ``generator.close()`` cannot
do that: it forbids the plan to yield. The job is left ``queued`` (``paused`` if it was paused), so
the next start resumes it at its point. Every step is bounded in time, in every clock mode.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from datetime import UTC, datetime

from api_schema.jobs import FINAL_STATES, JobCreate, JobPublic, PointPublic, Prompt
from backend.jobs.errors import JobError
from backend.jobs.live import LiveRequests, live_problem
from backend.jobs.outcome import final_state
from backend.plans import messages as m
from backend.storage.repo import Repo

log = logging.getLogger(__name__)

PlanFactory = Callable[[JobPublic, list[PointPublic]], Generator]
JOB_MESSAGES = (m.AskOperator, m.RecordPoint, m.Emit, m.Checkpoint, m.UpdateResult, m.TakeRequests)
STOP_TIMEOUT_S = 2.5  # the whole of JobRunner.stop: plans' clean-up, safe state, workers ended
CLEANUP_TIMEOUT_S = 1.5  # a plan's clean-up messages when the service stops
SAFE_STATE_TIMEOUT_S = 1.0


class ServiceStopping(m.Cancelled):
    """Thrown into a running plan when the service stops: its clean-up runs, the job stays resumable."""


@dataclass
class _Control:
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    cancel: bool = False
    pause: bool = False
    confirmed: bool = False
    requests: list = field(default_factory=list)  # live jobs: stop / soft-foot requests for the plan


class JobRunner(LiveRequests):
    def __init__(self, repo: Repo, executors: dict, plan_factory: PlanFactory,
                 publish: Callable[[dict], None] = lambda doc: None, recheck_factory: PlanFactory | None = None):
        self.repo = repo
        self.executors = executors
        self.plan_factory = plan_factory
        self.recheck_factory = recheck_factory  # run before the resumed plan when a device rebooted
        self.publish = publish
        self._controls: dict[int, _Control] = {}
        self._kick: dict[str, asyncio.Event] = {device: asyncio.Event() for device in executors}
        self._workers: list[asyncio.Task] = []
        self._running: dict[str, int] = {}  # device -> job being run
        self._stopping = asyncio.Event()
        self._stop_signal: asyncio.Future | None = None
        self.live: dict[int, dict] = {}  # live jobs: the latest LiveState document, by job

    # ---- lifecycle ----------------------------------------------------------------------------
    async def start(self) -> None:
        for device in self.executors:
            self._kick[device].set()  # pick up jobs left active by a previous process
            self._workers.append(asyncio.create_task(self._worker(device), name=f"jobs-{device}"))

    async def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """Stop every running plan through its own clean-up to the safe state and leave its job
        resumable (see the module docstring); bounded by ``timeout_s``."""
        self._stopping.set()
        if self._stop_signal is not None and not self._stop_signal.done():
            self._stop_signal.set_result(None)
        for c in self._controls.values():
            c.wake.set()
        for kick in self._kick.values():
            kick.set()
        workers, self._workers = self._workers, []
        if not workers:
            return
        _done, pending = await asyncio.wait(workers, timeout=timeout_s)
        for t in pending:  # last resort: a worker stuck beyond every bound
            log.error("job worker %s did not stop within %.1f s: cancelled", t.get_name(), timeout_s)
            t.cancel()
        if pending:
            await asyncio.wait(pending, timeout=1.0)

    async def _until_stopped(self, aw):
        """Await ``aw`` unless the service starts stopping first: then it is interrupted (every
        device request is bounded, so this ends) and ServiceStopping raised."""
        if self._stopping.is_set():
            if asyncio.iscoroutine(aw):
                aw.close()
            raise ServiceStopping()
        if self._stop_signal is None:  # one future for every message: set by stop()
            self._stop_signal = asyncio.get_running_loop().create_future()
        task = asyncio.ensure_future(aw)
        try:
            await asyncio.wait({task, self._stop_signal}, return_when=asyncio.FIRST_COMPLETED)
        except asyncio.CancelledError:
            task.cancel()
            raise
        if task.done():
            return task.result()
        task.cancel()
        await asyncio.wait({task})  # a request that ignores cancellation still ends by its timeout
        raise ServiceStopping()

    # ---- requests -------------------------------------------------------------------------------
    def submit(self, spec: JobCreate) -> int:
        if spec.device not in self.executors:
            raise JobError(f"device {spec.device!r} is not connected; connected: {', '.join(self.executors)}")
        if spec.kind == "flatness_grid" and spec.grid is None:
            raise JobError("a flatness_grid job needs a grid")
        if spec.kind not in ("flatness_grid", "live") and spec.point is None:
            raise JobError(f"a {spec.kind} job needs a point")
        if spec.kind == "live":
            problem = live_problem(spec, self.executors[spec.device])
            if problem:
                raise JobError(problem)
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
        while not self._stopping.is_set():
            await self._kick[device].wait()
            self._kick[device].clear()
            while not self._stopping.is_set():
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
            while c.pause and not c.cancel and not self._stopping.is_set():
                c.wake.clear()
                await c.wake.wait()
            if self._stopping.is_set():
                raise ServiceStopping()
            if c.cancel:
                raise m.Cancelled()
            self._set(job_id, state="running")

    async def _ask_operator(self, job_id: int, msg: m.AskOperator, executor, spec: JobCreate, c: _Control) -> None:
        prompt = Prompt(point_index=msg.point_index, x_mm=msg.x_mm, y_mm=msg.y_mm, text=msg.text)
        self._set(job_id, state="waiting_for_operator", prompt=prompt, current_point=msg.point_index)
        simulated = getattr(executor, "simulated", hasattr(executor, "operator_place"))
        if not (spec.unattended and simulated):
            c.confirmed = False
            while not c.confirmed and not c.cancel and not self._stopping.is_set():
                c.wake.clear()
                await c.wake.wait()
        if self._stopping.is_set():
            raise ServiceStopping()
        if c.cancel:
            raise m.Cancelled()
        if simulated and msg.place:  # the simulated operator's hands put the detector where the prompt asked
            extra = {"detector": msg.detector} if msg.detector else {}  # detector 0: the one-detector call
            await self._until_stopped(executor.operator_place(msg.x_mm, msg.y_mm, spec.operator, msg.point_index,
                                                              **extra))
        self._set(job_id, state="running", prompt=None)

    async def _unwind(self, plan, executor, exc: m.Cancelled | None = None, max_messages: int = 100,
                      timeout_s: float = CLEANUP_TIMEOUT_S) -> None:
        """Throw ``exc`` (Cancelled) into the plan and carry out the device messages its clean-up
        yields (for example the laser off in a ``finally``), without asking or recording anything;
        bounded in messages and time. A plan that has already ended is left as it is."""
        if plan.gi_frame is None:  # the plan has ended: nothing to clean up
            return
        t_end = time.monotonic() + timeout_s
        try:
            msg = plan.throw(exc or m.Cancelled())
            for _ in range(max_messages):
                answer = None
                if not isinstance(msg, JOB_MESSAGES):
                    task = asyncio.ensure_future(executor.execute(msg))
                    await asyncio.wait({task}, timeout=max(0.0, t_end - time.monotonic()))
                    if not task.done():
                        task.cancel()
                        log.warning("plan clean-up: %r did not finish in time", msg)
                        return
                    answer = task.result()
                msg = plan.send(answer)
            log.warning("plan clean-up: still yielding after %d messages", max_messages)
        except (m.Cancelled, StopIteration):
            pass
        except Exception:  # a clean-up that fails (a dead link) must not stop the rest
            log.exception("plan clean-up failed")

    async def _safe_state(self, job_id: int, executor) -> None:
        try:
            await asyncio.wait_for(executor.safe_state(), SAFE_STATE_TIMEOUT_S)
        except Exception:  # the link may be gone; the device's own watchdog is the last guard
            log.exception("job %s: the safe state could not be confirmed", job_id)
            return
        status = getattr(executor, "status", None)
        if self._stopping.is_set() and status is not None:  # what the device acknowledged last
            st = status()
            log.info("job %s: safe state: laser %s, motor %s (%s)", job_id, "on" if st.get("laser_on") else "off",
                     "moving" if st.get("mode") == "velocity" else "stopped", st.get("mode"))

    # ---- lost links (item 3 of issue 10; the executor raises, the runner suspends) ------------
    @staticmethod
    def _abandon(plan, max_messages: int = 100) -> None:
        """End a plan whose devices are gone: throw Cancelled, answer None to whatever its clean-up
        yields (the executor restores the safe state when the link is back)."""
        try:
            plan.throw(m.Cancelled())
            for _ in range(max_messages):
                plan.send(None)
        except (m.Cancelled, StopIteration, m.DeviceUnavailable):
            pass
        except Exception:  # a plan whose clean-up fails without its devices: nothing to add
            log.debug("plan clean-up without devices failed", exc_info=True)

    def _device_prompt(self, job_id: int, lost: m.DeviceUnavailable) -> Prompt:
        job = self.repo.job(job_id)
        points = self.repo.points(job_id)
        here = next((p for p in points if p.index == job.current_point), None) or next(
            (p for p in points if p.state != "measured"), points[0] if points else None)
        since = datetime.fromtimestamp(lost.since or time.time(), UTC).strftime("%H:%M:%S UTC")
        text = (f"Waiting for the {lost.device} since {since}: {lost.reason}. Reconnecting by itself; "
                f"the interrupted point will be measured again.")
        return Prompt(point_index=here.index if here else 0, x_mm=here.x_mm if here else 0.0,
                      y_mm=here.y_mm if here else 0.0, text=text)

    async def _suspend_for_device(self, job: JobPublic, plan, executor, lost: m.DeviceUnavailable, c: _Control):
        """Abandon the plan, wait in ``waiting_for_device`` for the link (wall clock, up to the job's
        ``link_timeout_s`` from the loss), restore the devices, re-create the plan from the stored
        points (after a reboot: the re-check plan first). Returns the new plan, or None when the job
        ended here (cancelled, or failed after the timeout)."""
        self._abandon(plan)
        deadline = time.monotonic() - (time.time() - (lost.since or time.time())) + job.spec.link_timeout_s
        self._set(job.id, state="waiting_for_device", prompt=self._device_prompt(job.id, lost))
        log.warning("job %s waiting for device: %s", job.id, lost)
        try:
            await executor.wait_ready(deadline, lambda: c.cancel or self._stopping.is_set())
            restored = await self._until_stopped(executor.restore())
        except m.Cancelled:  # ServiceStopping is a Cancelled: the job stays resumable
            stopping = self._stopping.is_set()
            self._set(job.id, state=("paused" if c.pause else "queued") if stopping else "cancelled", prompt=None)
            return None
        except m.DeviceUnavailable as gone:
            if not gone.final:  # lost again while restoring: wait again
                return await self._suspend_for_device(job, iter(()), executor, gone, c)
            measured = sum(p.state == "measured" for p in self.repo.points(job.id))
            since = datetime.fromtimestamp(gone.since or time.time(), UTC).strftime("%H:%M:%S UTC")
            self._set(job.id, state="incomplete" if measured else "failed", prompt=None,
                      error=f"DeviceUnavailable: the {gone.device} has been unavailable since {since} and did not "
                            f"come back within link_timeout_s = {job.spec.link_timeout_s:g} s: {gone.reason}")
            return None
        self.repo.merge_result(job.id, {"link_recoveries": (self.repo.result(job.id) or {}).get(
            "link_recoveries", 0) + 1, "last_recovery": {"device": lost.device, "reason": lost.reason,
                                                         **restored}})
        self._set(job.id, state="running", prompt=None)
        fresh = self.repo.job(job.id)
        points = self.repo.points(job.id)
        resumed = self.plan_factory(fresh, points)
        if self.recheck_factory is not None and restored["rebooted"]:
            return _chain(self.recheck_factory(fresh, points), resumed)
        return resumed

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
                ended, msg = await _plan_step(plan, answer)
                if ended:
                    state, error, summary = final_state(self.repo.points(job.id))
                    self.repo.merge_result(job.id, {**(msg or {}), "summary": summary})
                    self._set(job.id, state=state, prompt=None, error=error)
                    return
                answer = None
                try:
                    if isinstance(msg, m.Checkpoint):
                        await self._checkpoint(job.id, c)
                    elif isinstance(msg, m.AskOperator):
                        await self._ask_operator(job.id, msg, executor, job.spec, c)
                    elif isinstance(msg, m.RecordPoint):
                        # a point's thousands of reading rows, its JSON documents and the durable commit
                        # (fsync) run in a worker thread: the event loop serves the API meanwhile
                        await asyncio.to_thread(self.repo.record_point, job.id, msg.index, state=msg.state,
                                                readings=msg.readings, documents=msg.documents,
                                                attempts=msg.attempts, **msg.values)
                        self._set(job.id, current_point=msg.index)
                    elif isinstance(msg, m.UpdateResult):
                        self.repo.merge_result(job.id, msg.values)
                    elif isinstance(msg, m.TakeRequests):
                        answer, c.requests = c.requests, []
                    elif isinstance(msg, m.Emit):
                        if msg.document.get("type") == "live":
                            self.live[job.id] = msg.document
                        self.publish({"job_id": job.id, **msg.document})
                    else:
                        answer = await self._until_stopped(executor.execute(msg))
                except ServiceStopping as stop:
                    await self._unwind(plan, executor, stop)
                    self._set(job.id, state="paused" if c.pause else "queued", prompt=None)
                    log.info("job %s: service stopping; plan cleaned up, job left resumable", job.id)
                    return
                except m.Cancelled:
                    await self._unwind(plan, executor)
                    self._set(job.id, state="cancelled", prompt=None)
                    return
                except m.DeviceUnavailable as lost:
                    resumed = await self._suspend_for_device(job, plan, executor, lost, c)
                    if resumed is None:
                        return
                    plan = resumed
        except Exception as exc:  # the job fails; the service goes on
            log.exception("job %s failed", job.id)
            self._set(job.id, state="failed", prompt=None, error=f"{type(exc).__name__}: {exc}")
        finally:
            await self._unwind(plan, executor)  # a failed job's plan cleans up too (no-op when ended)
            try:
                plan.close()
            except RuntimeError:  # a plan that still yields after its clean-up's bound
                log.warning("job %s: plan did not close cleanly", job.id)
            await self._safe_state(job.id, executor)
            self._controls.pop(job.id, None)
            self.live.pop(job.id, None)  # the final LiveState is in the job's result


def _send(plan, answer) -> tuple[bool, object]:
    try:
        return False, plan.send(answer)
    except StopIteration as stop:  # a Future cannot carry StopIteration
        return True, stop.value


async def _plan_step(plan, answer) -> tuple[bool, object]:
    """The plan's next message, computed in a worker thread: its numerics (localization fits, the
    averaging, a point's trace documents) never hold the event loop for more than the GIL's switch
    interval. (ended, the plan's return value) at its end. The step is awaited to its end even if
    the job's task is cancelled, so the plan is never entered twice at once."""
    fut = asyncio.get_running_loop().run_in_executor(None, _send, plan, answer)
    try:
        return await asyncio.shield(fut)
    except asyncio.CancelledError:
        await asyncio.wait({fut}, timeout=CLEANUP_TIMEOUT_S)
        raise


def _chain(first, second):
    """Run plan ``first`` (a re-check), then ``second``; the job's result is ``second``'s."""
    yield from first
    return (yield from second)
