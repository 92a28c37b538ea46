"""The operator console: the tablet page at ``/`` and its static assets (all served from this
machine, no CDN), plus thin read-only UI-support routes that call existing pure functions:
grid preview (backend/jobs/grids.py), step metrics (sim/control/metrics.py), the alignment
trace of a point, reports found on disk (diagnosis, localization feasibility), and, on the
simulator only, the simulated operator's hands for a prompt the operator confirms.

The frontend package is not imported here (frontend sits above backend in the layers): its
files are only read from disk."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, status
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field

from api_schema.jobs import Grid, GridPoint
from backend.api.deps import JobId, Service
from backend.jobs.grids import grid_points
from backend.storage.repo import NotFound
from sim.control.metrics import step_metrics

ROOT = Path(__file__).resolve().parents[2]
STATIC = ROOT / "frontend" / "static"
REPORT_DIRS = {"img": ROOT / "docs" / "img", "var": Path("var") / "reports"}

router = APIRouter(tags=["ui"])


# ---- the console ------------------------------------------------------------------------------
@router.get("/", include_in_schema=False)
def console() -> FileResponse:
    return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})


@router.get("/ui/{path:path}", include_in_schema=False)
def asset(path: str) -> FileResponse:
    f = (STATIC / path).resolve()
    if not f.is_file() or STATIC.resolve() not in f.parents:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no asset {path}")
    return FileResponse(f, headers={"Cache-Control": "no-cache"})


class UiConfig(BaseModel):
    device: str
    simulated: bool = Field(description="the default device is the simulator (sim truth and sim operator exist)")
    viser_url: str = Field(description="the 3D/trace view `laseralign serve` starts, proxied on this origin")
    version: str = "0.1.0"


@router.get("/api/v1/ui/config", response_model=UiConfig)
def ui_config(request: Request, service: Service) -> UiConfig:
    s = request.app.state.settings
    return UiConfig(device=s.device, simulated=service.world() is not None, viser_url="/viser/")


# ---- grid preview -----------------------------------------------------------------------------
class GridPreview(BaseModel):
    grid: Grid = Field(description="the JobCreate.grid to preview")


@router.post("/api/v1/ui/grid-preview", response_model=list[GridPoint])
def grid_preview(body: GridPreview) -> list[GridPoint]:
    """The points of a grid in measuring order, exactly as a job will create them (no side effects)."""
    return grid_points(body.grid)


# ---- step metrics and alignment traces -------------------------------------------------------
# a captured step: finite samples of a physical size (beyond these ITAE = int t |e| dt overflows a
# float; a schemathesis input of 1e308 s made it inf, returned as null with a RuntimeWarning)
TraceTime = Annotated[float, Field(allow_inf_nan=False, ge=-1e9, le=1e9)]
TraceValue = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]


class StepMetricsIn(BaseModel):
    t_s: list[TraceTime] = Field(min_length=3, description="sample times, s (finite, |t| <= 1e9)")
    theta_rad: list[TraceValue] = Field(min_length=3, description="head angle, rad (finite, |theta| <= 1e6)")
    theta_ref_final_rad: TraceValue
    theta0_rad: TraceValue
    voltage_v: list[TraceValue] | None = None
    t_step_s: TraceTime | None = None


def _clean(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


@router.post("/api/v1/ui/step-metrics")
def metrics(body: StepMetricsIn) -> dict:
    """Overshoot, rise 10-90 %, settling (2 % and +-50 urad), steady-state error, ITAE, peak voltage of
    a captured step (sim/control/metrics.step_metrics). A pure computation: nothing is written."""
    if len(body.t_s) != len(body.theta_rad):
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, "t_s and theta_rad differ in length")
    try:
        return _clean(step_metrics(body.t_s, body.theta_rad, body.theta_ref_final_rad, body.theta0_rad,
                                   voltage_v=body.voltage_v, t_step_s=body.t_step_s))
    except ValueError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from None


def alignment_step(t_s: np.ndarray, ref: np.ndarray, min_step_rad: float = 1e-4) -> tuple[int, int] | None:
    """Where the point's final alignment step starts: the last sample at which the setpoint jumps
    (by more than ``min_step_rad``) onto the value it then holds to the end; returns (start index,
    index of the last sample before it). None when the setpoint never settles into a hold."""
    if len(ref) < 3:
        return None
    final = ref[-1]
    off = np.flatnonzero(np.abs(ref - final) > 1e-9)
    if len(off) == 0:
        return None
    i = int(off[-1]) + 1  # first sample of the final hold
    if i >= len(ref) - 2:
        return None
    # walk back over a ramp (a profiled move) to the last sample where the setpoint was still
    j = i - 1
    while j > 0 and abs(ref[j] - ref[j - 1]) > 1e-9:
        j -= 1
    if abs(final - ref[j]) < min_step_rad:
        return None
    return j, max(j - 1, 0)


@router.get("/api/v1/ui/jobs/{job_id}/alignment")
def alignment(job_id: JobId, service: Service, point: Annotated[int, Query(ge=0, le=100000)]) -> dict:
    """The full-rate trace of one point's alignment (telemetry and PSD streams of its documents)
    with rise, overshoot and settling of its final setpoint step."""
    try:
        docs = service.repo.documents(job_id, point)
    except NotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from None
    tel = next((d for d in docs if d.get("kind") == "event" and d.get("stream") == "telemetry"), None)
    psd = next((d for d in docs if d.get("kind") == "event" and d.get("stream") == "psd"), None)
    stop = next((d for d in docs if d.get("kind") == "stop"), None)
    if tel is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"job {job_id} has no trace for point {point}")
    out = {"job_id": job_id, "point": point, "telemetry": {k: tel[k] for k in
           ("t_s", "theta_rad", "theta_ref_rad", "voltage_v", "current_a")},
           "psd": {k: psd[k] for k in ("t_arrival_s", "h_mm", "v_mm")} if psd else None,
           "stop": stop, "step": None, "metrics": None}
    t, th, ref = (np.asarray(tel[k], dtype=float) for k in ("t_s", "theta_rad", "theta_ref_rad"))
    found = alignment_step(t, ref)
    if found is not None:
        j, before = found
        step = {"t_step_s": float(t[j]), "theta0_rad": float(th[before]), "theta_ref_final_rad": float(ref[-1])}
        out["step"] = step
        try:
            out["metrics"] = _clean(step_metrics(t, th, step["theta_ref_final_rad"], step["theta0_rad"],
                                                 voltage_v=np.asarray(tel["voltage_v"])[t >= t[j]],
                                                 t_step_s=step["t_step_s"]))
        except ValueError:
            out["metrics"] = None
    return out


# ---- reports on disk --------------------------------------------------------------------------
def _reports() -> list[dict]:
    out = []
    for key, d in REPORT_DIRS.items():
        if not d.is_dir():
            continue
        for f in sorted(d.rglob("*")):
            if f.suffix.lower() in (".png", ".json", ".svg") and f.is_file():
                rel = f.relative_to(d).as_posix()
                name = f.stem.lower()
                kind = ("diagnosis" if "diagnos" in rel.lower() else
                        "feasibility" if "feasib" in name or "localiz" in name else "figure")
                out.append({"name": rel, "kind": kind, "format": f.suffix.lower()[1:],
                            "url": f"/api/v1/ui/reports/{key}/{rel}"})
    return out


@router.get("/api/v1/ui/reports")
def reports() -> dict:
    """Reports that exist on this machine: the figures in docs/img (localization feasibility maps,
    reference-rig figures) and diagnosis reports written with `laseralign diagnose --out var/reports/...`."""
    return {"reports": _reports()}


@router.get("/api/v1/ui/reports/{key}/{path:path}", include_in_schema=False)
def report_file(key: str, path: str) -> FileResponse:
    base = REPORT_DIRS.get(key)
    if base is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no report folder {key}")
    f = (base / path).resolve()
    if not f.is_file() or base.resolve() not in f.parents:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no report {path}")
    return FileResponse(f)


