"""Safe retries of create-POSTs (issue 15): ``Idempotency-Key: <any unique string>``.

The same key with the same body (compared as canonical JSON of the validated body, so spacing and
key order do not matter) returns the first answer, with ``Idempotent-Replayed: true``; the same
key with another body is a 409. Keys are scoped to the route and kept 24 h."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Annotated

from fastapi import Header
from fastapi.responses import JSONResponse
from pydantic import BaseModel

IdempotencyKey = Annotated[str | None, Header(
    alias="Idempotency-Key", min_length=1, max_length=255,
    description="retry-safe creation: the same key and body return the first answer (kept 24 h)")]


def body_sha256(body: BaseModel | dict) -> str:
    doc = body.model_dump(mode="json") if isinstance(body, BaseModel) else body
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def idempotent(store, key: str | None, scope: str, body: BaseModel | dict, create: Callable[[], dict],
               status_code: int = 201):
    """Run ``create`` (returning the response document) once per key; without a key, just run it."""
    if key is None:
        return JSONResponse(create(), status_code=status_code)
    code, doc, replayed = store.run(scope, key, body_sha256(body), lambda: (status_code, create()))
    return JSONResponse(doc, status_code=code, headers={"Idempotent-Replayed": "true"} if replayed else None)
