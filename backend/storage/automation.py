"""Storage for automation (issue 15): idempotency keys of create-POSTs, webhooks and their
delivery log. Each public method is one transaction."""

from __future__ import annotations

import json
import threading
from datetime import UTC, datetime, timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import sessionmaker

from backend.storage.models import DeliveryRow, IdempotencyRow, WebhookRow

IDEMPOTENCY_TTL = timedelta(hours=24)


def _now() -> datetime:
    return datetime.now(UTC)


def _iso(t: datetime) -> str:
    return t.isoformat(timespec="milliseconds")


class IdempotencyConflict(ValueError):
    """The key was used before with another body (mapped to 409 by the routes)."""


class IdempotencyStore:
    """Keys kept 24 h. ``run`` returns the stored answer for a key seen with the same body, runs
    ``create`` once otherwise; a lock makes check-then-create atomic within the service."""

    def __init__(self, sessions: sessionmaker):
        self.sessions = sessions
        self._lock = threading.Lock()

    def run(self, scope: str, key: str, body_sha256: str, create) -> tuple[int, dict, bool]:
        """-> (status_code, response document, replayed)."""
        with self._lock:
            now = _now()
            with self.sessions.begin() as s:
                s.execute(delete(IdempotencyRow).where(IdempotencyRow.created_at < _iso(now - IDEMPOTENCY_TTL)))
                row = s.scalar(select(IdempotencyRow).where(IdempotencyRow.scope == scope, IdempotencyRow.key == key))
                if row is not None:
                    if row.body_sha256 != body_sha256:
                        raise IdempotencyConflict(
                            f"Idempotency-Key {key!r} was used for {scope} with another body at {row.created_at}; "
                            "use a new key for a new request")
                    return row.status_code, json.loads(row.response_json), True
            status_code, doc = create()
            with self.sessions.begin() as s:
                s.add(IdempotencyRow(scope=scope, key=key, body_sha256=body_sha256, status_code=status_code,
                                     response_json=json.dumps(doc), created_at=_iso(now)))
            return status_code, doc, False


class WebhookStore:
    def __init__(self, sessions: sessionmaker):
        self.sessions = sessions

    @staticmethod
    def _public(r: WebhookRow) -> dict:
        return {"id": r.id, "url": r.url, "events": json.loads(r.events_json), "created_at": r.created_at}

    def create(self, url: str, events: list[str], secret: str) -> dict:
        with self.sessions.begin() as s:
            row = WebhookRow(url=url, events_json=json.dumps(events), secret=secret, created_at=_iso(_now()))
            s.add(row)
            s.flush()
            return self._public(row)

    def list(self) -> list[dict]:
        with self.sessions() as s:
            return [self._public(r) for r in s.scalars(select(WebhookRow).where(WebhookRow.active)
                                                       .order_by(WebhookRow.id))]

    def get(self, webhook_id: int) -> dict | None:
        with self.sessions() as s:
            r = s.get(WebhookRow, webhook_id)
            return self._public(r) if r is not None and r.active else None

    def delete(self, webhook_id: int) -> bool:
        """Deactivate (the delivery log is kept); False when there is no such webhook."""
        with self.sessions.begin() as s:
            r = s.get(WebhookRow, webhook_id)
            if r is None or not r.active:
                return False
            r.active = False
            return True

    def subscribers(self, event: str) -> list[tuple[int, str, str]]:
        """(id, url, secret) of every active webhook subscribed to ``event`` (or to ``*``)."""
        with self.sessions() as s:
            rows = s.scalars(select(WebhookRow).where(WebhookRow.active))
            return [(r.id, r.url, r.secret) for r in rows if {event, "*"} & set(json.loads(r.events_json))]

    def log_attempt(self, webhook_id: int, delivery_id: str, event: str, attempt: int, *, status_code: int | None,
                    ok: bool, error: str | None, duration_s: float, next_retry_s: float | None) -> None:
        with self.sessions.begin() as s:
            s.add(DeliveryRow(webhook_id=webhook_id, delivery_id=delivery_id, event=event, attempt=attempt,
                              at=_iso(_now()), status_code=status_code, ok=ok, error=error,
                              duration_s=duration_s, next_retry_s=next_retry_s))

    def deliveries(self, webhook_id: int, limit: int = 200) -> list[dict]:
        with self.sessions() as s:
            rows = s.scalars(select(DeliveryRow).where(DeliveryRow.webhook_id == webhook_id)
                             .order_by(DeliveryRow.id.desc()).limit(limit))
            return [{"delivery_id": r.delivery_id, "event": r.event, "attempt": r.attempt, "at": r.at,
                     "status_code": r.status_code, "ok": r.ok, "error": r.error, "duration_s": r.duration_s,
                     "next_retry_s": r.next_retry_s} for r in rows]
