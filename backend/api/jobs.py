"""Jobs: create, list, get, confirm the operator step, pause, resume, cancel; points, results,
traces, export. Domain errors become HTTP errors here and only here."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query, status
from fastapi.responses import PlainTextResponse

from api_schema.jobs import JobCreate, JobPublic, JobsPublic, PointPublic
from api_schema.live import LiveState, SoftFootRequest
from backend.api.csv_export import csv_text
from backend.api.deps import MAX_ID, Auth, JobId, Service
from backend.api.idempotency import IdempotencyKey, idempotent
from backend.jobs.live import live_document
from backend.jobs.results import job_inputs, job_results
from backend.jobs.runner import JobError
from backend.storage.repo import NotFound

router = APIRouter(prefix="/api/v1/jobs", tags=["jobs"])


def _call(fn, *args):
    try:
        return fn(*args)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    except JobError as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from None
    except LookupError as exc:  # an unknown foot label
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None


@router.post("", response_model=JobPublic, status_code=status.HTTP_201_CREATED,
             responses={409: {"description": "Idempotency-Key reused with another body"}})
def create_job(body: JobCreate, service: Service, _: Auth, idempotency_key: IdempotencyKey = None):
    """Create a job. With ``Idempotency-Key`` a retried request returns the first job, not a second one."""
    def create() -> dict:
        return service.repo.job(_call(service.runner.submit, body)).model_dump(mode="json")

    return idempotent(service.idempotency, idempotency_key, "POST /api/v1/jobs", body, create)


@router.get("", response_model=JobsPublic)
def list_jobs(service: Service, limit: Annotated[int, Query(ge=1, le=500)] = 100,
              offset: Annotated[int, Query(ge=0, le=MAX_ID)] = 0) -> JobsPublic:
    return JobsPublic(data=service.repo.jobs(limit, offset), count=service.repo.count_jobs())


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job_id: JobId, service: Service) -> JobPublic:
    return _call(service.repo.job, job_id)


def _action(name: str):
    def route(job_id: JobId, service: Service, _: Auth) -> JobPublic:
        _call(getattr(service.runner, name), job_id)
        return service.repo.job(job_id)

    route.__name__ = f"{name}_job"
    route.__doc__ = f"{name.capitalize()} the job."
    return route


for _name in ("confirm", "pause", "resume", "cancel"):
    router.add_api_route(f"/{{job_id}}/{_name}", _action(_name), methods=["POST"], response_model=JobPublic)


@router.post("/{job_id}/stop", response_model=JobPublic)
def stop_job(job_id: JobId, service: Service, _: Auth) -> JobPublic:
    """Live jobs: end the cycle and record the final state as a measurement (one point per foot);
    the job ends completed when every foot was read, else incomplete/failed. 409 for other kinds."""
    _call(service.runner.stop_job, job_id)
    return service.repo.job(job_id)


@router.post("/{job_id}/soft-foot", response_model=JobPublic)
def soft_foot(job_id: JobId, body: SoftFootRequest, service: Service, _: Auth) -> JobPublic:
    """Live jobs: the guided soft-foot check of one foot (prompt: loosen its bolt -> confirm ->
    reading -> prompt: tighten -> confirm); the result is the foot's soft_foot_mm in the LiveState.
    422 for an unknown label, 409 when the job is not a running live job or a check is under way."""
    _call(service.runner.soft_foot, job_id, body.label)
    return service.repo.job(job_id)


@router.get("/{job_id}/live", response_model=LiveState)
def get_live(job_id: JobId, service: Service) -> dict:
    """Live jobs: every foot's height, deviation, shim, tolerance flag and age (ages from the job
    clock), the cycle time and the reference plane. 404 before the job's first update, 409 for
    other kinds of job."""
    job = _call(service.repo.job, job_id)
    if job.kind != "live":
        raise HTTPException(status.HTTP_409_CONFLICT, f"job {job_id} is a {job.kind} job, not a live job")
    doc = live_document(job, service.runner.live.get(job_id), service.runner.job_time_s(job_id))
    if doc is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id} has no live state yet ({job.state})")
    return doc


@router.get("/{job_id}/points", response_model=list[PointPublic])
def get_points(job_id: JobId, service: Service) -> list[PointPublic]:
    return _call(service.repo.points, job_id)


@router.get("/{job_id}/results")
def get_results(job_id: JobId, service: Service,
                tolerance_mm: Annotated[float | None, Query(gt=0, le=1e6)] = None) -> dict:
    job = _call(service.repo.job, job_id)
    tol = tolerance_mm if tolerance_mm is not None else job.spec.tolerance_mm
    return {"job_id": job_id, "state": job.state, "tolerance_mm": tol,
            **job_results(service.repo.points(job_id), tol, **job_inputs(job))}


@router.get("/{job_id}/traces")
def get_traces(job_id: JobId, service: Service, point: Annotated[int | None, Query(ge=0, le=100000)] = None) -> dict:
    _call(service.repo.job, job_id)
    return {"job_id": job_id, "point": point, "documents": service.repo.documents(job_id, point)}


@router.get("/{job_id}/export")
def export(job_id: JobId, service: Service, format: Literal["csv", "json"] = "json"):
    job = _call(service.repo.job, job_id)
    points = service.repo.points(job_id)
    if format == "csv":
        text = csv_text(list(PointPublic.model_fields), (p.model_dump() for p in points))
        return PlainTextResponse(text, media_type="text/csv",
                                 headers={"Content-Disposition": f'attachment; filename="job-{job_id}.csv"'})
    return {"job": job.model_dump(), "points": [p.model_dump() for p in points],
            "readings": service.repo.readings(job_id),
            "results": job_results(points, job.spec.tolerance_mm, **job_inputs(job))}
