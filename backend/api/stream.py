"""Live documents to WebSocket clients: job events, telemetry. Each client has its own bounded
queue; a slow client loses its oldest documents and is told how many (never silently).

A document is encoded to JSON once, however many clients read it. A client's handler ends as soon
as its connection closes (or the server shuts down), also while no document is flowing, so a
shutdown never waits for an idle stream.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

log = logging.getLogger(__name__)
router = APIRouter(prefix="/api/v1", tags=["stream"])


class Doc(dict):
    """A published document; its JSON text is made once and shared by every client."""

    __slots__ = ("_text",)

    def text(self) -> str:
        try:
            return self._text
        except AttributeError:
            self._text = json.dumps(self, separators=(",", ":"))
            return self._text


class Broadcaster:
    def __init__(self, maxsize: int = 20000):
        self.maxsize = maxsize
        self._clients: set[asyncio.Queue] = set()

    def publish(self, doc: dict) -> None:
        if not self._clients:
            return
        doc = Doc(doc)
        for q in list(self._clients):
            if q.types is not None and doc.get("type") not in q.types:
                continue
            if q.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    q.get_nowait()
                q.dropped = getattr(q, "dropped", 0) + 1
            q.put_nowait(doc)

    def subscribe(self, types: frozenset[str] | None = None) -> asyncio.Queue:
        """A queue of every published document, or only of those whose ``type`` is in ``types``
        (a listener that wants job events need not be woken by 500 Hz telemetry)."""
        q: asyncio.Queue = asyncio.Queue(self.maxsize)
        q.types = types
        self._clients.add(q)
        return q

    def unsubscribe(self, q: asyncio.Queue) -> None:
        self._clients.discard(q)

    @property
    def clients(self) -> int:
        return len(self._clients)


SEND_BURST = 8  # documents sent in a row before the loop gets a turn (a send that does not block never yields)


async def _send_all(ws: WebSocket, q: asyncio.Queue) -> None:
    sent = 0
    while True:
        if q.empty():  # q.get() waits: the loop gets its turn there
            sent = 0
        elif sent >= SEND_BURST:  # a backlog goes out in bursts, not in one long callback
            sent = 0
            await asyncio.sleep(0)
        doc = await q.get()
        sent += 1
        dropped = getattr(q, "dropped", 0)
        if dropped:
            q.dropped = 0
            await ws.send_text(json.dumps({"type": "dropped", "count": dropped}))
        await ws.send_text(doc.text() if isinstance(doc, Doc) else json.dumps(doc))


async def _until_closed(ws: WebSocket) -> None:
    while (await ws.receive())["type"] != "websocket.disconnect":
        pass  # the stream is one-way: anything a client sends is ignored


@router.websocket("/stream")
async def stream(ws: WebSocket) -> None:
    """Every live document (``{"type": "job" | "telemetry" | ...}``) as JSON text frames."""
    await ws.accept()
    broadcaster: Broadcaster = ws.app.state.service.broadcaster
    q = broadcaster.subscribe()
    tasks = [asyncio.create_task(_send_all(ws, q)), asyncio.create_task(_until_closed(ws))]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        broadcaster.unsubscribe(q)
        for t in tasks:
            t.cancel()
        await asyncio.wait(tasks)
        for t in tasks:  # a send to a closed connection fails: that is how a stream ends
            if not t.cancelled() and t.exception() is not None and not isinstance(t.exception(), WebSocketDisconnect):
                log.debug("stream client ended: %r", t.exception())
