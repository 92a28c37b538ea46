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
    log_csv: str | list[str] = Field(description="the measured log, CSV with a header row; or a list of them, "
                                     "one per run (fitted together, nothing crosses a run boundary)")
    model: dict = Field(description="the model document (kind dc_motor_gear or linear_axis)")
    validate_csv: str | list[str] | None = Field(default=None, description="separate validation log(s)")
    report_name: str = Field(default="latest", pattern=r"^[A-Za-z0-9_-]{1,64}$",
                             description="folder under var/reports for the JSON report and the PNG plots")


MAX_CSV_CHARS = 50_000_000


def _write_runs(d: Path, stem: str, csv: str | list[str]) -> list[Path]:
    texts = [csv] if isinstance(csv, str) else list(csv)
    if not texts or any(not t for t in texts):
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"{stem}_csv: an empty log")
    if sum(len(t) for t in texts) > MAX_CSV_CHARS:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"{stem}_csv: more than {MAX_CSV_CHARS} characters")
    paths = []
    for k, t in enumerate(texts):
        p = d / f"{stem}_run{k + 1}.csv"
        p.write_text(t)
        paths.append(p)
    return paths


@router.post("/diagnose", response_model=DiagnosisReport)
def post_diagnose(body: DiagnoseRequest, _: Auth) -> DiagnosisReport:
    """Runs the diagnosis (seconds to minutes: it fits every effect of the catalog)."""
    out = REPORTS / body.report_name
    with tempfile.TemporaryDirectory() as d:
        log = _write_runs(Path(d), "log", body.log_csv)
        val = _write_runs(Path(d), "validate", body.validate_csv) if body.validate_csv is not None else None
        try:
            rep = diagnose(log, body.model, val, out_dir=out)
        except (ValueError, KeyError) as exc:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None
    (out / "diagnosis.json").write_text(rep.model_dump_json(indent=2))
    return rep
