"""Re-evaluation of a job from its stored readings (issue 14, item 2): POST evaluates and keeps the
evaluation with the job, GET lists them. The job's own points and result never change. And the merge
of jobs measured from several transmitter stations (item 1)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from api_schema.workbench import EvaluateRequest, MergeRequest
from backend.api.deps import Auth, JobId, Service
from backend.api.idempotency import IdempotencyKey, idempotent
from backend.jobs.evaluate import EvaluationError, evaluate_job
from backend.jobs.results import job_inputs
from backend.jobs.stations import MergeError, merge_stations
from backend.storage.repo import NotFound
from backend.storage.workbench import Workbench

router = APIRouter(prefix="/api/v1/jobs", tags=["evaluations"])


def _job(service, job_id: int):
    try:
        return service.repo.job(job_id)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None


def evaluation_of(service, job_id: int, req: EvaluateRequest) -> dict:
    """The evaluation document of a request (not stored); 404 unknown job, 422 what cannot be evaluated."""
    job = _job(service, job_id)
    tol = req.tolerance_mm if req.tolerance_mm is not None else job.spec.tolerance_mm
    try:
        doc = evaluate_job(service.repo.points(job_id), service.repo.readings(job_id), req, tol, **job_inputs(job))
    except EvaluationError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None
    return {"job_id": job_id, "state": job.state, **doc}


@router.post("/{job_id}/evaluate", status_code=status.HTTP_201_CREATED,
             responses={409: {"description": "Idempotency-Key reused with another body"}})
def evaluate(job_id: JobId, body: EvaluateRequest, service: Service, _: Auth, idempotency_key: IdempotencyKey = None):
    """Evaluate the job again from its stored readings, without re-measuring: points excluded, the
    sigma rule's outliers listed (and left out), another reference or tolerance. Returns the result
    document of GET /jobs/{id}/results plus `flatness_mm` of `reference` at the top level; kept as an
    evaluation of the job (`evaluation_id`)."""
    def create() -> dict:
        doc = evaluation_of(service, job_id, body)
        return Workbench(service.repo.sessions).add_evaluation(job_id, body.model_dump(), doc)

    return idempotent(service.idempotency, idempotency_key, f"POST /api/v1/jobs/{job_id}/evaluate", body, create)


@router.get("/{job_id}/evaluations")
def evaluations(job_id: JobId, service: Service) -> dict:
    """Every evaluation kept with the job, oldest first."""
    try:
        data = Workbench(service.repo.sessions).evaluations(job_id)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    return {"job_id": job_id, "data": data, "count": len(data)}


merge_router = APIRouter(prefix="/api/v1/stations", tags=["evaluations"])


@merge_router.post("/merge")
def merge(body: MergeRequest, service: Service) -> dict:
    """Merge jobs measured from several transmitter stations through their common points (by label):
    each station's tilt and offset by least squares, the merged heights, the merge residuals and the
    minimum-zone flatness of the merged map. Nothing is stored."""
    stations = []
    for job_id in body.jobs:
        _job(service, job_id)
        stations.append((job_id, service.repo.points(job_id)))
    try:
        return merge_stations(stations)
    except MergeError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None
