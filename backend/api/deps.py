"""Route dependencies: the service container, bearer-token auth for writes."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

_bearer = HTTPBearer(auto_error=False, description="token from `laseralign token create`")


def get_service(request: Request):
    return request.app.state.service


def require_token(request: Request,
                  creds: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> str:
    """Every write needs ``Authorization: Bearer <token>``."""
    if creds is None or creds.scheme.lower() != "bearer":
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing bearer token (Authorization: Bearer <token>)",
                            headers={"WWW-Authenticate": "Bearer"})
    if not request.app.state.service.repo.token_valid(creds.credentials):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "unknown or revoked token",
                            headers={"WWW-Authenticate": "Bearer"})
    return creds.credentials


Service = Annotated[object, Depends(get_service)]
Auth = Annotated[str, Depends(require_token)]

MAX_ID = 2**62  # SQLite INTEGER is 64-bit signed
JobId = Annotated[int, Path(ge=1, le=MAX_ID, description="job id")]
