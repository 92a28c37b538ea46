"""Sim-to-real diagnosis over the API: the same inputs as ``laseralign diagnose`` (a log as CSV
text, the model document, optionally a validation log); the report and its plots are kept under
``var/reports/<name>`` where the console's Reports screen shows them."""

from __future__ import annotations

import tempfile
from pathlib import Path

from fastapi import APIRouter, HTTPException, status
from pydantic import BaseModel, ConfigDict, Field

from api_schema.diagnosis import DiagnosisReport
from backend.analysis.diagnosis import diagnose
from backend.api.deps import Auth

router = APIRouter(prefix="/api/v1", tags=["diagnosis"])
REPORTS = Path("var") / "reports"


class DiagnoseRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    log_csv: str = Field(min_length=1, max_length=50_000_000, description="the measured log, CSV with a header row")
    model: dict = Field(description="the model document (kind dc_motor_gear or linear_axis)")
    validate_csv: str | None = Field(default=None, max_length=50_000_000, description="a separate validation log")
    report_name: str = Field(default="latest", pattern=r"^[A-Za-z0-9_-]{1,64}$",
                             description="folder under var/reports for the JSON report and the PNG plots")


@router.post("/diagnose", response_model=DiagnosisReport)
def post_diagnose(body: DiagnoseRequest, _: Auth) -> DiagnosisReport:
    """Runs the diagnosis (seconds to minutes: it fits every effect of the catalog)."""
    out = REPORTS / body.report_name
    with tempfile.TemporaryDirectory() as d:
        log = Path(d, "log.csv")
        log.write_text(body.log_csv)
        val = None
        if body.validate_csv is not None:
            val = Path(d, "validate.csv")
            val.write_text(body.validate_csv)
        try:
            rep = diagnose(log, body.model, val, out_dir=out)
        except (ValueError, KeyError) as exc:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None
    (out / "diagnosis.json").write_text(rep.model_dump_json(indent=2))
    return rep
