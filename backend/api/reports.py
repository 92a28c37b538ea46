"""The job report as a PDF rendered on the server (issue 14, item 4)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Request, status
from fastapi.responses import Response

from api_schema.flatness import FlatnessReference
from backend.api.deps import MAX_ID, JobId, Service
from backend.jobs.results import job_inputs, job_results
from backend.storage.repo import NotFound
from backend.storage.workbench import Workbench

router = APIRouter(prefix="/api/v1/jobs", tags=["reports"])


@router.get("/{job_id}/report.pdf", response_class=Response,
            responses={200: {"content": {"application/pdf": {}}, "description": "the report"}})
def report_pdf(job_id: JobId, request: Request, service: Service, reference: FlatnessReference = "minimum-zone",
               evaluation: Annotated[int | None, Query(ge=1, le=MAX_ID, description="report this evaluation "
                                                       "of the job instead of its own result")] = None) -> Response:
    """Asset, date, operator, instrument and settings, pattern, method, reference, tolerance, verdict,
    flatness with its expanded uncertainty, deviation map with its colour scale, point table,
    exclusions and evaluations, drift."""
    try:
        job = service.repo.job(job_id)
        wb = Workbench(service.repo.sessions)
        evaluations = wb.evaluations(job_id)
        asset = wb.asset(job.spec.asset_id) if job.spec.asset_id is not None else None
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    points = service.repo.points(job_id)
    if evaluation is not None:
        chosen = next((e for e in evaluations if e["evaluation_id"] == evaluation), None)
        if chosen is None:
            raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id} has no evaluation {evaluation}")
        result, reference = chosen, chosen["reference"]
    else:
        result = {"tolerance_mm": job.spec.tolerance_mm,
                  **job_results(points, job.spec.tolerance_mm, **job_inputs(job))}
    from backend.reports.pdf import job_report_pdf  # lazy: reportlab and matplotlib load on first report

    pdf = job_report_pdf({"job": job, "asset": asset, "points": points, "result": result, "reference": reference,
                          "evaluation_id": evaluation, "evaluations": evaluations,
                          "instrument": {"device": request.app.state.settings.device},
                          "generated_at": datetime.now(UTC).isoformat(timespec="seconds")})
    return Response(pdf, media_type="application/pdf",
                    headers={"Content-Disposition": f'inline; filename="job-{job_id}-report.pdf"'})
