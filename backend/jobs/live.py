"""What the service adds to a live job (issue 13): the checks at submission, and the LiveState a
route returns (the in-memory document of a running job, or the final one in its result)."""

from __future__ import annotations

import numpy as np

from api_schema.jobs import JobCreate, JobPublic
from backend.analysis.flatness import _check_layout
from backend.analysis.live import with_ages
from backend.jobs.errors import JobError


def live_problem(spec: JobCreate, executor) -> str | None:
    """Why a live job cannot run on ``executor`` (None: it can): its feet must define a plane, and
    the device needs one detector per foot."""
    feet = spec.feet or []
    try:
        _check_layout(np.array([f.x_mm for f in feet]), np.array([f.y_mm for f in feet]))
    except ValueError as exc:
        return f"feet: {exc}"
    drivers = getattr(getattr(executor, "devices", None), "detectors", None)
    n = len(drivers) if drivers is not None else 1
    if len(feet) > n:
        return (f"a live job with {len(feet)} feet needs {len(feet)} detectors (one per foot); device "
                f"{spec.device!r} has {n} (the simulator: LASERALIGN_SIM_DETECTORS or serve --sim-detectors; "
                f"hardware: one --device link per detector)")
    return None


def live_document(job: JobPublic, running: dict | None, t_now_s: float | None) -> dict | None:
    """The job's LiveState now: the running plan's latest document, else the final one stored in
    the result; ages from the job clock ``t_now_s`` (the device's) when it is running."""
    if running is not None:
        return with_ages(running, t_now_s, job.state)
    final = (job.result or {}).get("live")
    if final is None:
        return None
    return with_ages(final, None, job.state)


class LiveRequests:
    """The job runner's requests to a live job (stop, soft-foot check) and its clock, kept apart
    from the runner's life cycle. The plan takes the requests with ``m.TakeRequests``; ``live``
    holds each running live job's latest LiveState document (backend/jobs/runner.py)."""

    live: dict

    def stop_job(self, job_id: int) -> None:
        """Live jobs: end the cycle; the plan records the final state as a measurement."""
        job = self._active(job_id)
        if job.kind != "live":
            raise JobError(f"job {job_id} is a {job.kind} job: only live jobs are stopped (cancel ends others)")
        c = self._control(job_id)
        c.requests.append({"kind": "stop"})
        if c.pause:  # a paused live job is stopped from its pause
            c.pause = False
            if job.state == "paused" and job_id not in self._running_ids():
                self.repo.update_job(job_id, state="queued")
                self._kick[job.device].set()
        c.wake.set()

    def soft_foot(self, job_id: int, label: str) -> None:
        """Live jobs: ask for the guided soft-foot check of one foot (backend/plans/live.py)."""
        job = self._active(job_id)
        if job.kind != "live":
            raise JobError(f"job {job_id} is a {job.kind} job: the soft-foot check is a step of live jobs")
        labels = [f.label for f in job.spec.feet or []]
        if label not in labels:
            raise LookupError(f"job {job_id} has no foot {label!r}; its feet: {', '.join(labels)}")
        c = self._control(job_id)
        if any(r.get("kind") == "soft_foot" for r in c.requests) or (self.live.get(job_id) or {}).get("soft_foot"):
            raise JobError(f"job {job_id}: a soft-foot check is already under way")
        c.requests.append({"kind": "soft_foot", "label": label})
        c.wake.set()

    def job_time_s(self, job_id: int) -> float | None:
        """The clock of the device the job runs on (live ages), None if it has none."""
        job = self.repo.job(job_id)
        now = getattr(self.executors.get(job.device), "now_s", None)
        return now() if callable(now) else None
