"""Webhooks: register, list, get, delete; each one's delivery log (issue 15)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, Query, Response, status

from api_schema.automation import DeliveryPublic, WebhookCreate, WebhookPublic, WebhooksPublic
from backend.api.deps import MAX_ID, Admin, Service
from backend.api.idempotency import IdempotencyKey, idempotent

router = APIRouter(prefix="/api/v1/webhooks", tags=["webhooks"])
WebhookId = Annotated[int, Path(ge=1, le=MAX_ID, description="webhook id")]


def _get(service, webhook_id: int) -> dict:
    hook = service.webhook_store.get(webhook_id)
    if hook is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"webhook {webhook_id} does not exist")
    return hook


@router.post("", response_model=WebhookPublic, status_code=status.HTTP_201_CREATED,
             responses={409: {"description": "Idempotency-Key reused with another body"}})
def create_webhook(body: WebhookCreate, service: Service, _: Admin, idempotency_key: IdempotencyKey = None):
    """Events are POSTed to ``url`` signed with ``secret`` (``X-Laseralign-Signature: sha256=…``)."""
    return idempotent(service.idempotency, idempotency_key, "POST /api/v1/webhooks", body,
                      lambda: service.webhook_store.create(body.url, list(body.events), body.secret))


@router.get("", response_model=WebhooksPublic)
def list_webhooks(service: Service, _: Admin) -> WebhooksPublic:
    hooks = service.webhook_store.list()
    return WebhooksPublic(data=hooks, count=len(hooks))


@router.get("/{webhook_id}", response_model=WebhookPublic)
def get_webhook(webhook_id: WebhookId, service: Service, _: Admin) -> dict:
    return _get(service, webhook_id)


@router.delete("/{webhook_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_webhook(webhook_id: WebhookId, service: Service, _: Admin) -> Response:
    if not service.webhook_store.delete(webhook_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"webhook {webhook_id} does not exist")
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/{webhook_id}/deliveries", response_model=list[DeliveryPublic])
def get_deliveries(webhook_id: WebhookId, service: Service, _: Admin,
                   limit: Annotated[int, Query(ge=1, le=1000)] = 200) -> list[dict]:
    """Every attempt, newest first (a delivery retried keeps its delivery_id)."""
    _get(service, webhook_id)
    return service.webhook_store.deliveries(webhook_id, limit)
