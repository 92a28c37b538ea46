"""Automation shapes (issue 15): webhooks, their deliveries and the event document POSTed to them."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

WebhookEvent = Literal[
    "job.queued", "job.running", "job.waiting_for_operator", "job.waiting_for_device", "job.paused",
    "job.completed", "job.incomplete", "job.failed", "job.cancelled",
    "device.degraded", "device.ok", "*",
]
WEBHOOK_EVENTS: tuple[str, ...] = WebhookEvent.__args__  # type: ignore[attr-defined]


class WebhookCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    url: str = Field(min_length=8, max_length=2000, description="http(s) URL the events are POSTed to")
    events: list[WebhookEvent] = Field(min_length=1, max_length=len(WEBHOOK_EVENTS),
                                       description='event names, or "*" for every event')
    secret: str = Field(min_length=8, max_length=500, description="key of the HMAC-SHA256 signature")

    @field_validator("url")
    @classmethod
    def _http_url(cls, v: str) -> str:
        if not (v.startswith("http://") or v.startswith("https://")):
            raise ValueError("url must start with http:// or https://")
        return v


class WebhookPublic(BaseModel):
    """A webhook as the API shows it: the secret is never returned."""

    id: int
    url: str
    events: list[str]
    created_at: str


class WebhooksPublic(BaseModel):
    data: list[WebhookPublic]
    count: int


class DeliveryPublic(BaseModel):
    """One attempt to deliver one event (a delivery is retried with the same delivery_id)."""

    delivery_id: str
    event: str
    attempt: int = Field(description="1 = first try")
    at: str
    status_code: int | None = Field(default=None, description="the receiver's HTTP status; null if unreachable")
    ok: bool
    error: str | None = None
    duration_s: float | None = None
    next_retry_s: float | None = Field(default=None, description="delay before the next attempt; null: no more")


class EventDocument(BaseModel):
    """The JSON body POSTed to a webhook. Header ``X-Laseralign-Signature: sha256=<hex HMAC-SHA256 of
    the raw body with the webhook's secret>``, ``X-Laseralign-Delivery: <delivery_id>``,
    ``X-Laseralign-Event: <event>``."""

    delivery_id: str
    event: str
    created_at: str
    webhook_id: int
    data: dict = Field(description="job.*: the job (JobPublic); device.*: the health document")
