"""Turns live documents into webhook events and delivers them (issue 15).

The dispatcher subscribes to the service's broadcaster like any WebSocket client. A job document
whose state differs from the last one seen for that job is the event ``job.<state>``; a health
document (``{"type": "health", "status": "degraded" | "ok"}``) that changes the status is
``device.degraded`` / ``device.ok``. Each subscribed webhook gets its own delivery task: a POST of
the signed EventDocument, retried after each delay of ``retry_delays_s`` on a non-2xx answer or an
unreachable URL, every attempt written to the delivery log. Deliveries never block a job: the
runner only publishes, and a failing receiver only fills the log.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
import uuid
from datetime import UTC, datetime

import httpx

from api_schema.automation import EventDocument
from backend.webhooks.signing import DELIVERY_HEADER, EVENT_HEADER, SIGNATURE_HEADER, sign

log = logging.getLogger("laseralign.webhooks")
EVENT_DOC_TYPES = frozenset({"job", "health"})  # the live documents that can start an event


def event_of(doc: dict, last: dict) -> tuple[str, dict] | None:
    """(event name, key data) for a live document that starts an event, else None. ``last`` keeps
    the previous state per job and the previous health status (updated in place). Pure."""
    kind = doc.get("type")
    if kind == "job" and "job_id" in doc and "state" in doc:
        key = ("job", doc["job_id"])
        if last.get(key) == doc["state"]:
            return None
        last[key] = doc["state"]
        return f"job.{doc['state']}", {"job_id": doc["job_id"]}
    if kind == "health" and doc.get("status") in ("degraded", "ok"):
        if last.get("health", "ok") == doc["status"]:
            return None
        last["health"] = doc["status"]
        return f"device.{doc['status']}", doc
    return None


class WebhookDispatcher:
    def __init__(self, store, repo, broadcaster, retry_delays_s=(1.0, 5.0, 30.0, 120.0, 600.0),
                 timeout_s: float = 5.0, transport: httpx.AsyncBaseTransport | None = None):
        self.store = store
        self.repo = repo
        self.broadcaster = broadcaster
        self.retry_delays_s = tuple(retry_delays_s)
        self.timeout_s = timeout_s
        self._transport = transport
        self._last: dict = {}
        self._queue = None
        self._pump_task: asyncio.Task | None = None
        self._deliveries: set[asyncio.Task] = set()
        self._client: httpx.AsyncClient | None = None

    async def start(self) -> None:
        self._client = httpx.AsyncClient(timeout=self.timeout_s, transport=self._transport,
                                         headers={"User-Agent": "laseralign-webhooks"})
        self._queue = self.broadcaster.subscribe(types=EVENT_DOC_TYPES)
        self._pump_task = asyncio.create_task(self._pump(), name="webhook-pump")

    async def stop(self, flush_s: float = 2.0) -> None:
        """Stop reading events; give the deliveries in flight ``flush_s`` to finish, then cancel."""
        if self._pump_task is not None:
            # documents already published (a job's final state) still become events
            with contextlib.suppress(asyncio.QueueEmpty):
                while True:
                    self._handle(self._queue.get_nowait())
            self._pump_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pump_task
            self.broadcaster.unsubscribe(self._queue)
        if self._deliveries:
            _, pending = await asyncio.wait(self._deliveries, timeout=flush_s)
            for t in pending:
                t.cancel()
            await asyncio.gather(*pending, return_exceptions=True)
        if self._client is not None:
            await self._client.aclose()

    async def _pump(self) -> None:
        while True:
            doc = await self._queue.get()
            self._handle(doc)

    def _handle(self, doc: dict) -> None:
        found = event_of(doc, self._last)
        if found is not None:
            task = asyncio.create_task(self._fan_out(*found))
            self._deliveries.add(task)
            task.add_done_callback(self._deliveries.discard)

    async def _fan_out(self, event: str, key: dict) -> None:
        subs = await asyncio.to_thread(self.store.subscribers, event)
        if not subs:
            return
        if event.startswith("job."):
            job = await asyncio.to_thread(self.repo.job, key["job_id"])
            data = job.model_dump(mode="json")
        else:
            data = key
        await asyncio.gather(*(self._deliver(wid, url, secret, event, data) for wid, url, secret in subs))

    async def _deliver(self, webhook_id: int, url: str, secret: str, event: str, data: dict) -> None:
        doc = EventDocument(delivery_id=uuid.uuid4().hex, event=event, webhook_id=webhook_id,
                            created_at=datetime.now(UTC).isoformat(timespec="milliseconds"), data=data)
        body = doc.model_dump_json().encode()
        headers = {"Content-Type": "application/json", SIGNATURE_HEADER: sign(body, secret),
                   DELIVERY_HEADER: doc.delivery_id, EVENT_HEADER: event}
        for attempt in range(1, len(self.retry_delays_s) + 2):
            t0 = time.monotonic()
            code, error = None, None
            try:
                r = await self._client.post(url, content=body, headers=headers)
                code = r.status_code
                ok = 200 <= code < 300
                if not ok:
                    error = f"receiver answered {code}"
            except httpx.HTTPError as exc:
                ok, error = False, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            delay = None if ok or attempt > len(self.retry_delays_s) else self.retry_delays_s[attempt - 1]
            await asyncio.to_thread(self.store.log_attempt, webhook_id, doc.delivery_id, event, attempt,
                                    status_code=code, ok=ok, error=error, duration_s=time.monotonic() - t0,
                                    next_retry_s=delay)
            if delay is None:
                if not ok:
                    log.warning("webhook %s: %s not delivered after %d attempts (%s)", webhook_id, event,
                                attempt, error)
                return
            await asyncio.sleep(delay)
