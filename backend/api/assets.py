"""Assets (the machine bed, surface plate or floor being measured) and their history (issue 14,
item 3): create, list, get with the asset's jobs over time and their flatness, compare two jobs."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, status

from api_schema.workbench import AssetCreate, AssetJob, AssetPublic, AssetsPublic, CompareAlign, CompareResult
from backend.api.deps import MAX_ID, Auth, Service
from backend.api.idempotency import IdempotencyKey, idempotent
from backend.jobs.compare import CompareError, compare_points
from backend.jobs.results import job_inputs, job_results
from backend.storage.repo import NotFound
from backend.storage.workbench import Workbench

router = APIRouter(prefix="/api/v1/assets", tags=["assets"])
AssetId = Annotated[int, Path(ge=1, le=MAX_ID, description="asset id")]


def _404(fn, *args):
    try:
        return fn(*args)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None


def job_summary(service, job_id: int) -> AssetJob:
    job = service.repo.job(job_id)
    res = job_results(service.repo.points(job_id), job.spec.tolerance_mm, **job_inputs(job))
    refs = res.get("references", {})
    mz, ls = refs.get("minimum-zone"), refs.get("least-squares")
    return AssetJob(id=job.id, state=job.state, created_at=job.created_at, n_measured=res["n_measured"],
                    flatness_mm=mz["flatness_mm"] if mz else None,
                    least_squares_flatness_mm=ls["flatness_mm"] if ls else None,
                    tolerance_mm=job.spec.tolerance_mm, passed=mz["passed"] if mz else None)


def asset_public(service, asset_id: int) -> AssetPublic:
    wb = Workbench(service.repo.sessions)
    a = _404(wb.asset, asset_id)
    return AssetPublic(**a, jobs=[job_summary(service, j) for j in wb.asset_job_ids(asset_id)])


@router.post("", response_model=AssetPublic, status_code=status.HTTP_201_CREATED,
             responses={409: {"description": "Idempotency-Key reused with another body"}})
def create_asset(body: AssetCreate, service: Service, _: Auth, idempotency_key: IdempotencyKey = None):
    def create() -> dict:
        asset_id = Workbench(service.repo.sessions).create_asset(body.name, body.description)
        return asset_public(service, asset_id).model_dump(mode="json")

    return idempotent(service.idempotency, idempotency_key, "POST /api/v1/assets", body, create)


@router.get("", response_model=AssetsPublic)
def list_assets(service: Service, limit: Annotated[int, Query(ge=1, le=500)] = 100,
                offset: Annotated[int, Query(ge=0, le=MAX_ID)] = 0) -> AssetsPublic:
    rows, count = Workbench(service.repo.sessions).assets(limit, offset)
    return AssetsPublic(data=[asset_public(service, r["id"]) for r in rows], count=count)


@router.get("/{asset_id}", response_model=AssetPublic)
def get_asset(asset_id: AssetId, service: Service) -> AssetPublic:
    """The asset with its jobs over time (oldest first) and their flatness (minimum zone)."""
    return asset_public(service, asset_id)


def _ref_points(text: str | None) -> list[int] | None:
    if text is None or text == "":
        return None
    try:
        refs = [int(v) for v in text.split(",")]
    except ValueError:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"ref_points must be three point indices "
                            f"i,j,k; got {text!r}") from None
    if len(refs) != 3 or len(set(refs)) != 3:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"ref_points must be three different point "
                            f"indices i,j,k; got {text!r}")
    return refs


@router.get("/{asset_id}/compare", response_model=CompareResult)
def compare(asset_id: AssetId, service: Service,
            from_job: Annotated[int, Query(ge=1, le=MAX_ID)], to_job: Annotated[int, Query(ge=1, le=MAX_ID)],
            align: CompareAlign = "none",
            ref_points: Annotated[str | None, Query(max_length=100, description="align=ref-points: i,j,k of "
                                                    "from_job (default: the largest triangle)")] = None,
            match_mm: Annotated[float, Query(gt=0, le=1e5, description="position matching radius")] = 50.0,
            ) -> CompareResult:
    """The point-by-point difference of two of the asset's jobs (to minus from), matched by label or
    position; `align=none` keeps both in their own laser frames (same setup), `least-squares` and
    `ref-points` remove tilt and offset first (a new setup)."""
    wb = Workbench(service.repo.sessions)
    _404(wb.asset, asset_id)
    owned = wb.asset_job_ids(asset_id)
    for name, job_id in (("from_job", from_job), ("to_job", to_job)):
        _404(service.repo.job, job_id)
        if job_id not in owned:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT,
                                f"{name} {job_id} is not a job of asset {asset_id}")
    try:
        doc = compare_points(service.repo.points(from_job), service.repo.points(to_job), align,
                             _ref_points(ref_points), match_mm)
    except CompareError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None
    return CompareResult(asset_id=asset_id, from_job=from_job, to_job=to_job, **doc)
