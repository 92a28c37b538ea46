"""Route dependencies: the service container; roles (viewer < operator < admin) and CSRF.

Who is asking is worked out once per request by ``backend.api.auth.AuthMiddleware`` (a bearer
token, or the browser session of the login link). Reads on loopback stay open; beyond loopback the
middleware already refused anonymous requests. Writes need a principal whose role is high enough;
a write authenticated by the session cookie must also echo the CSRF value in ``X-CSRF-Token``."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from backend.api.auth import CSRF_HEADER, ROLES, Principal, rank

_bearer = HTTPBearer(auto_error=False, description="token from `laseralign token create`")
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


def get_service(request: Request):
    return request.app.state.service


def require_role(role: str):
    """A dependency: the request's principal has at least ``role``; cookie writes carry the CSRF header."""
    if role not in ROLES:
        raise ValueError(role)

    def dep(request: Request, creds: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> Principal:
        p: Principal | None = request.scope.get("state", {}).get("principal")
        if p is None:
            detail = ("unknown or revoked token" if creds is not None else
                      "missing bearer token (Authorization: Bearer <token>) or login session")
            raise HTTPException(status.HTTP_401_UNAUTHORIZED, detail, headers={"WWW-Authenticate": "Bearer"})
        if rank(p.role) < rank(role):
            raise HTTPException(status.HTTP_403_FORBIDDEN, f"this needs the {role} role; the {p.via} has {p.role}")
        if p.via == "session" and request.method not in SAFE_METHODS:
            sent = request.headers.get(CSRF_HEADER, "")
            if not (sent and p.csrf and secrets.compare_digest(sent, p.csrf)):
                raise HTTPException(status.HTTP_403_FORBIDDEN, f"missing or wrong {CSRF_HEADER} header "
                                    "(a write with the session cookie must echo the laseralign_csrf cookie)")
        return p

    dep.__name__ = f"require_{role}"
    return dep


Service = Annotated[object, Depends(get_service)]
Auth = Annotated[Principal, Depends(require_role("operator"))]  # run jobs (the default for writes)
Admin = Annotated[Principal, Depends(require_role("admin"))]  # devices, tokens, webhooks
Viewer = Annotated[Principal, Depends(require_role("viewer"))]  # an authenticated read

MAX_ID = 2**62  # SQLite INTEGER is 64-bit signed
JobId = Annotated[int, Path(ge=1, le=MAX_ID, description="job id")]
