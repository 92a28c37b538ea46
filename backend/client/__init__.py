"""A small typed client of the laseralign REST API (issue 15), sync and async, built on httpx and
the service's own api_schema models (no hand-copied shapes).

    from backend.client import Client
    with Client("http://127.0.0.1:8000", token="...") as c:
        job = c.create_job(JobCreate(kind="flatness_grid", grid=..., unattended=True), idempotency_key="run-42")
        job = c.wait(job.id)                    # polls until a final state
        print(c.results(job.id)["minimum_zone"]["flatness_mm"])

``AsyncClient`` has the same methods as coroutines. Errors are ``ApiError`` subclasses named by
status: ``Unauthorized`` (401), ``NotFoundError`` (404), ``Conflict`` (409), ``Invalid`` (422).
This package imports only api_schema, httpx and websockets (an import-linter contract).
"""

from backend.client.core import (
    ApiError,
    AsyncClient,
    Client,
    Conflict,
    Invalid,
    NotFoundError,
    Unauthorized,
)

__all__ = ["ApiError", "AsyncClient", "Client", "Conflict", "Invalid", "NotFoundError", "Unauthorized"]
