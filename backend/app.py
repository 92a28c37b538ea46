"""FastAPI application factory. The lifespan owns the service container (storage, devices,
job runner, stream) and closes it in reverse order."""

from __future__ import annotations

from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from backend.api import (
    assets,
    devices,
    diagnosis,
    evaluate,
    health,
    jobs,
    reports,
    sim,
    stream,
    tokens,
    ui,
    viser_proxy,
    webhooks,
)
from backend.api import auth as auth_routes
from backend.api.auth import AuthMiddleware, AuthState
from backend.api.headers import SecurityHeaders
from backend.jobs.devices import open_node, service_devices
from backend.jobs.runner import JobError
from backend.plans.jobs import job_plan
from backend.plans.recheck import reboot_recheck
from backend.service import Service
from backend.settings import Settings
from backend.storage.automation import IdempotencyConflict
from backend.storage.repo import NotFound


def create_app(settings: Settings | None = None, devices_factory=None, plan_factory=None,
               auth: AuthState | None = None) -> FastAPI:
    settings = settings or Settings()
    auth = auth or AuthState(settings)  # `serve` passes its own: it printed the login link

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        service = Service(settings, devices_factory or service_devices, plan_factory or job_plan, open_node,
                          recheck_factory=reboot_recheck)
        await service.start()
        app.state.service = service
        try:
            yield
        finally:
            await service.stop()

    app = FastAPI(title="laseralign", version="0.1.0", lifespan=lifespan,
                  description="Automated laser alignment and flatness measurement")
    app.state.settings = settings
    app.state.auth = auth
    app.add_middleware(AuthMiddleware, auth=auth)  # who is asking; beyond loopback, reads too
    app.add_middleware(SecurityHeaders)  # outermost: the headers are on the auth middleware's answers too

    @app.exception_handler(NotFound)
    async def _not_found(request: Request, exc: NotFound):
        return JSONResponse({"detail": str(exc)}, status_code=404)

    @app.exception_handler(JobError)
    async def _conflict(request: Request, exc: JobError):
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(IdempotencyConflict)
    async def _idempotency_conflict(request: Request, exc: IdempotencyConflict):
        return JSONResponse({"detail": str(exc)}, status_code=409)

    for r in (health.router, devices.router, jobs.router, sim.router, stream.router, diagnosis.router, ui.router,
              webhooks.router, auth_routes.router, tokens.router,
              viser_proxy.router):
        app.include_router(r)
    # the flatness workbench (issue 14)
    for r in (evaluate.router, evaluate.merge_router, assets.router, reports.router):
        app.include_router(r)
    return app
