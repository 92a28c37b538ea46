"""What the service adds to a live job (issue 13): the checks at submission, and the LiveState a
route returns (the in-memory document of a running job, or the final one in its result)."""

from __future__ import annotations

import numpy as np

from api_schema.jobs import JobCreate, JobPublic
from backend.analysis.flatness import _check_layout
from backend.analysis.live import with_ages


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
