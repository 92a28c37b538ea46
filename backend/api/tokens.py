"""Bearer tokens over the API (admin only): create one with a role (shown once), list them (names
and roles, never the secret), revoke one. The CLI's `laseralign token create` does the same."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path, Response, status
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import MAX_ID, Admin, Service

router = APIRouter(prefix="/api/v1/tokens", tags=["tokens"])
TokenId = Annotated[int, Path(ge=1, le=MAX_ID, description="token id")]


class TokenCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@ -]+$")
    role: Literal["viewer", "operator", "admin"] = "operator"


class TokenPublic(BaseModel):
    id: int
    name: str
    role: str = Field(description="viewer, operator or admin (a token from before roles: operator)")
    created_at: str


class TokenCreated(TokenPublic):
    token: str = Field(description="the bearer token: shown this once, stored only as its SHA-256")


@router.post("", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create_token(body: TokenCreate, service: Service, _: Admin) -> dict:
    token = service.repo.create_token(body.name, body.role)
    row = next(t for t in service.repo.tokens() if t["id"] == service.repo.token_id(token))
    return {**row, "token": token}


@router.get("", response_model=list[TokenPublic])
def list_tokens(service: Service, _: Admin) -> list[dict]:
    return service.repo.tokens()


@router.delete("/{token_id}", status_code=status.HTTP_204_NO_CONTENT)
def revoke_token(token_id: TokenId, service: Service, _: Admin) -> Response:
    if not service.repo.revoke_token(token_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"token {token_id} does not exist")
    return Response(status_code=status.HTTP_204_NO_CONTENT)
