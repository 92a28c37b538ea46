"""Route table (written once) and its two executors, httpx.Client and httpx.AsyncClient."""

from __future__ import annotations

import asyncio
import json
import time
from dataclasses import dataclass, field
from typing import Any

import httpx
from pydantic import BaseModel, TypeAdapter

from api_schema.automation import DeliveryPublic, WebhookCreate, WebhookPublic, WebhooksPublic
from api_schema.jobs import FINAL_STATES, GridPoint, JobCreate, JobPublic, JobsPublic, PointPublic
from api_schema.live import LiveFoot, LiveState, SoftFootRequest
from api_schema.sim import SimAdjust, SimAdjustDisc, SimAdjustFoot
from api_schema.workbench import (
    AssetCreate,
    AssetPublic,
    AssetsPublic,
    CompareResult,
    EvaluateRequest,
    MergeRequest,
)


class ApiError(Exception):
    """A 4xx/5xx answer; ``status_code`` and the service's ``detail``."""

    def __init__(self, status_code: int, detail: Any, method: str, path: str):
        self.status_code, self.detail = status_code, detail
        super().__init__(f"{method} {path} -> {status_code}: {detail}")


class Unauthorized(ApiError):
    """401: missing, unknown or revoked token."""


class NotFoundError(ApiError):
    """404: no such job, webhook, point…"""


class Conflict(ApiError):
    """409: the state does not allow it (a finished job), or an Idempotency-Key reused with another body."""


class Invalid(ApiError):
    """422: the body or a query parameter failed validation; ``detail`` names the field."""


_ERRORS = {401: Unauthorized, 404: NotFoundError, 409: Conflict, 422: Invalid}


@dataclass
class Call:
    """One request, described: pure data, executed by either client."""

    method: str
    path: str
    params: dict | None = None
    body: Any = None
    headers: dict = field(default_factory=dict)
    model: Any = None  # a pydantic model / TypeAdapter type for the answer; None: JSON; "text"; "bytes"

    def request_kwargs(self) -> dict:
        kw: dict = {"params": {k: v for k, v in (self.params or {}).items() if v is not None} or None,
                    "headers": self.headers or None}
        if isinstance(self.body, BaseModel):
            kw["content"] = self.body.model_dump_json()
            kw["headers"] = {**(self.headers or {}), "Content-Type": "application/json"}
        elif self.body is not None:
            kw["json"] = self.body
        return kw

    def parse(self, r: httpx.Response):
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail", r.text)
            except (ValueError, AttributeError):
                detail = r.text
            raise _ERRORS.get(r.status_code, ApiError)(r.status_code, detail, self.method, self.path)
        if self.model == "text":
            return r.text
        if self.model == "bytes":
            return r.content
        if r.status_code == 204:
            return None
        data = r.json()
        return data if self.model is None else TypeAdapter(self.model).validate_python(data)


def _idem(key: str | None) -> dict:
    return {"Idempotency-Key": key} if key else {}


class Routes:
    """Every route of the API, each as a ``Call`` handed to ``self._run`` (sync or async)."""

    def _run(self, call: Call):  # pragma: no cover - provided by the executors
        raise NotImplementedError

    # ---- service and devices -----------------------------------------------------------
    def health(self) -> dict:
        return self._run(Call("GET", "/api/v1/health"))

    def devices(self) -> dict:
        return self._run(Call("GET", "/api/v1/devices"))

    def connect_device(self, device: str, name: str = "default") -> dict:
        return self._run(Call("POST", "/api/v1/devices/connect", body={"device": device, "name": name}))

    # ---- jobs ----------------------------------------------------------------------------
    def create_job(self, spec: JobCreate | dict, idempotency_key: str | None = None) -> JobPublic:
        body = spec if isinstance(spec, JobCreate) else JobCreate.model_validate(spec)
        return self._run(Call("POST", "/api/v1/jobs", body=body, headers=_idem(idempotency_key), model=JobPublic))

    def jobs(self, limit: int = 100, offset: int = 0) -> JobsPublic:
        return self._run(Call("GET", "/api/v1/jobs", params={"limit": limit, "offset": offset}, model=JobsPublic))

    def job(self, job_id: int) -> JobPublic:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}", model=JobPublic))

    def confirm(self, job_id: int) -> JobPublic:
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/confirm", model=JobPublic))

    def pause(self, job_id: int) -> JobPublic:
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/pause", model=JobPublic))

    def resume(self, job_id: int) -> JobPublic:
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/resume", model=JobPublic))

    def cancel(self, job_id: int) -> JobPublic:
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/cancel", model=JobPublic))

    def points(self, job_id: int) -> list[PointPublic]:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/points", model=list[PointPublic]))

    def results(self, job_id: int, tolerance_mm: float | None = None) -> dict:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/results", params={"tolerance_mm": tolerance_mm}))

    def traces(self, job_id: int, point: int | None = None) -> dict:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/traces", params={"point": point}))

    def export_json(self, job_id: int) -> dict:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/export", params={"format": "json"}))

    def export_csv(self, job_id: int) -> str:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/export", params={"format": "csv"}, model="text"))

    def report_pdf(self, job_id: int, reference: str = "minimum-zone", evaluation: int | None = None) -> bytes:
        """The signed-off report, rendered by the service (PDF bytes)."""
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/report.pdf",
                              params={"reference": reference, "evaluation": evaluation}, model="bytes"))

    # ---- live levelling jobs (issue 13, docs/levelling.md) ---------------------------------
    def create_live_job(self, feet: list[LiveFoot | dict], tolerance_mm: float | None = None,
                        reference: str = "minimum-shim", idempotency_key: str | None = None,
                        **spec: Any) -> JobPublic:
        """``POST /jobs`` of kind "live": one detector per foot, the transmitter cycling between them.
        ``spec`` takes any other JobCreate field (shim_set_mm, duration_s, unattended, transmitter_x_mm...)."""
        body = JobCreate(kind="live", feet=[f if isinstance(f, LiveFoot) else LiveFoot.model_validate(f)
                                            for f in feet],
                         tolerance_mm=tolerance_mm, reference=reference, **spec)
        return self.create_job(body, idempotency_key=idempotency_key)

    def live(self, job_id: int) -> LiveState:
        """The live job's state now: per foot height, deviation, shim, in_tolerance and the age of the value."""
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/live", model=LiveState))

    def stop(self, job_id: int) -> JobPublic:
        """End a live job: its final state is recorded as a measurement (one point per foot)."""
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/stop", model=JobPublic))

    def soft_foot(self, job_id: int, label: str) -> JobPublic:
        """Start the guided soft-foot check of one foot (prompts in LiveState.soft_foot; ``confirm`` each)."""
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/soft-foot", body=SoftFootRequest(label=label),
                              model=JobPublic))

    # ---- workbench: re-evaluation, assets, stations ---------------------------------------
    def evaluate(self, job_id: int, request: EvaluateRequest | dict | None = None,
                 idempotency_key: str | None = None) -> dict:
        body = request if isinstance(request, EvaluateRequest) else EvaluateRequest.model_validate(request or {})
        return self._run(Call("POST", f"/api/v1/jobs/{job_id}/evaluate", body=body,
                              headers=_idem(idempotency_key)))

    def evaluations(self, job_id: int) -> dict:
        return self._run(Call("GET", f"/api/v1/jobs/{job_id}/evaluations"))

    def create_asset(self, name: str, description: str = "", idempotency_key: str | None = None) -> AssetPublic:
        return self._run(Call("POST", "/api/v1/assets", body=AssetCreate(name=name, description=description),
                              headers=_idem(idempotency_key), model=AssetPublic))

    def assets(self, limit: int = 100, offset: int = 0) -> AssetsPublic:
        return self._run(Call("GET", "/api/v1/assets", params={"limit": limit, "offset": offset},
                              model=AssetsPublic))

    def asset(self, asset_id: int) -> AssetPublic:
        return self._run(Call("GET", f"/api/v1/assets/{asset_id}", model=AssetPublic))

    def compare(self, asset_id: int, from_job: int, to_job: int, align: str = "none",
                ref_points: str | None = None, match_mm: float | None = None) -> CompareResult:
        return self._run(Call("GET", f"/api/v1/assets/{asset_id}/compare", model=CompareResult,
                              params={"from_job": from_job, "to_job": to_job, "align": align,
                                      "ref_points": ref_points, "match_mm": match_mm}))

    def merge_stations(self, request: MergeRequest | dict) -> dict:
        body = request if isinstance(request, MergeRequest) else MergeRequest.model_validate(request)
        return self._run(Call("POST", "/api/v1/stations/merge", body=body))

    # ---- diagnosis -----------------------------------------------------------------------
    def diagnose(self, request: dict) -> dict:
        """POST /diagnose with the body of docs/diagnosis.md (logs, model)."""
        return self._run(Call("POST", "/api/v1/diagnose", body=request))

    # ---- webhooks ------------------------------------------------------------------------
    def create_webhook(self, url: str, events: list[str], secret: str,
                       idempotency_key: str | None = None) -> WebhookPublic:
        body = WebhookCreate(url=url, events=events, secret=secret)
        return self._run(Call("POST", "/api/v1/webhooks", body=body, headers=_idem(idempotency_key),
                              model=WebhookPublic))

    def webhooks(self) -> WebhooksPublic:
        return self._run(Call("GET", "/api/v1/webhooks", model=WebhooksPublic))

    def webhook(self, webhook_id: int) -> WebhookPublic:
        return self._run(Call("GET", f"/api/v1/webhooks/{webhook_id}", model=WebhookPublic))

    def delete_webhook(self, webhook_id: int) -> None:
        return self._run(Call("DELETE", f"/api/v1/webhooks/{webhook_id}"))

    def deliveries(self, webhook_id: int, limit: int = 200) -> list[DeliveryPublic]:
        return self._run(Call("GET", f"/api/v1/webhooks/{webhook_id}/deliveries", params={"limit": limit},
                              model=list[DeliveryPublic]))

    # ---- simulator only (404 on real hardware) -------------------------------------------
    def sim_truth(self, job_id: int | None = None) -> dict:
        return self._run(Call("GET", "/api/v1/sim/truth", params={"job_id": job_id}))

    def sim_adjust(self, adjust: SimAdjustDisc | SimAdjustFoot | dict) -> dict:
        """Raise (or lower) a disc of the simulated floor, or a foot of a live job."""
        body = adjust if isinstance(adjust, SimAdjustDisc | SimAdjustFoot) else TypeAdapter(SimAdjust).validate_python(
            adjust)
        return self._run(Call("POST", "/api/v1/sim/adjust", body=body))

    def sim_adjust_foot(self, job_id: int, label: str, delta_mm: float) -> dict:
        """Raise (delta > 0) or lower a foot of a live job: a jack screw turned, a shim added."""
        return self._run(Call("POST", "/api/v1/sim/adjust",
                              body=SimAdjustFoot(job_id=job_id, label=label, delta_mm=delta_mm)))

    def sim_step_response(self, step_rad: float = 0.4, duration_s: float = 4.0) -> dict:
        return self._run(Call("GET", "/api/v1/sim/step-response",
                              params={"step_rad": step_rad, "duration_s": duration_s}))

    # ---- console helpers (used by the tablet page; stable but UI-shaped) ------------------
    def ui_config(self) -> dict:
        return self._run(Call("GET", "/api/v1/ui/config"))

    def ui_grid_preview(self, grid: dict) -> list[GridPoint]:
        """The points a job with this ``JobCreate.grid`` would measure, in order."""
        return self._run(Call("POST", "/api/v1/ui/grid-preview", body={"grid": grid}, model=list[GridPoint]))

    def ui_alignment(self, job_id: int, point: int) -> dict:
        return self._run(Call("GET", f"/api/v1/ui/jobs/{job_id}/alignment", params={"point": point}))

    def ui_reports(self) -> Any:
        return self._run(Call("GET", "/api/v1/ui/reports"))

    def ui_step_metrics(self, body: dict) -> dict:
        return self._run(Call("POST", "/api/v1/ui/step-metrics", body=body))


def _ws_url(base_url: str) -> str:
    return base_url.replace("https://", "wss://", 1).replace("http://", "ws://", 1).rstrip("/") + "/api/v1/stream"


class Client(Routes):
    """Synchronous client. ``wait`` polls; ``wait_ws`` follows the WebSocket stream instead."""

    def __init__(self, base_url: str, token: str | None = None, timeout_s: float = 30.0,
                 transport: httpx.BaseTransport | None = None):
        self.base_url = base_url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout_s, transport=transport)

    def _run(self, call: Call):
        return call.parse(self.http.request(call.method, call.path, **call.request_kwargs()))

    def wait(self, job_id: int, timeout_s: float = 3600.0, poll_s: float = 0.5) -> JobPublic:
        """The job once it is in a final state (completed, incomplete, failed, cancelled)."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = self.job(job_id)
            if job.state in FINAL_STATES:
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job.state} after {timeout_s} s")
            time.sleep(poll_s)

    def wait_live(self, job_id: int, until, timeout_s: float = 600.0, poll_s: float = 0.5) -> LiveState:
        """Poll a live job until ``until(LiveState)`` is true (e.g. ``lambda s: s.cycles >= 2``); a job
        that ends first returns its last state."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                state = self.live(job_id)
            except NotFoundError:  # no foot read yet (404 before the first update); a missing job raises below
                self.job(job_id)
                state = None
            if state is not None and (until(state) or state.state in FINAL_STATES):
                return state
            if time.monotonic() > deadline:
                raise TimeoutError(f"live job {job_id}: condition not met after {timeout_s} s")
            time.sleep(poll_s)

    def wait_ws(self, job_id: int, timeout_s: float = 3600.0) -> JobPublic:
        """Like ``wait`` but told by the stream's job documents instead of polling."""
        from websockets.sync.client import connect

        deadline = time.monotonic() + timeout_s
        with connect(_ws_url(self.base_url)) as ws:
            job = self.job(job_id)  # after subscribing: a final state cannot slip between the two
            while job.state not in FINAL_STATES:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"job {job_id} still {job.state} after {timeout_s} s")
                doc = json.loads(ws.recv(timeout=left))
                if doc.get("type") == "job" and doc.get("job_id") == job_id and doc.get("state") in FINAL_STATES:
                    job = self.job(job_id)
            return job

    def close(self) -> None:
        self.http.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class AsyncClient(Routes):
    """The same routes as coroutines, on httpx.AsyncClient."""

    def __init__(self, base_url: str, token: str | None = None, timeout_s: float = 30.0,
                 transport: httpx.AsyncBaseTransport | None = None):
        self.base_url = base_url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.AsyncClient(base_url=self.base_url, headers=headers, timeout=timeout_s,
                                      transport=transport)

    async def _run(self, call: Call):
        return call.parse(await self.http.request(call.method, call.path, **call.request_kwargs()))

    async def wait(self, job_id: int, timeout_s: float = 3600.0, poll_s: float = 0.5) -> JobPublic:
        deadline = time.monotonic() + timeout_s
        while True:
            job = await self.job(job_id)
            if job.state in FINAL_STATES:
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job.state} after {timeout_s} s")
            await asyncio.sleep(poll_s)

    async def wait_live(self, job_id: int, until, timeout_s: float = 600.0, poll_s: float = 0.5) -> LiveState:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                state = await self.live(job_id)
            except NotFoundError:  # no foot read yet
                await self.job(job_id)
                state = None
            if state is not None and (until(state) or state.state in FINAL_STATES):
                return state
            if time.monotonic() > deadline:
                raise TimeoutError(f"live job {job_id}: condition not met after {timeout_s} s")
            await asyncio.sleep(poll_s)

    async def aclose(self) -> None:
        await self.http.aclose()

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.aclose()
