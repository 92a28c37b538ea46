"""Live documents to WebSocket clients: job events, telemetry. Each client has its own bounded
queue; a slow client loses its oldest documents and is told how many (never silently)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

router = APIRouter(prefix="/api/v1", tags=["stream"])


class Broadcaster:
    def __init__(self, maxsize: int = 20000):
        self.maxsize = maxsize
        self._clients: set[asyncio.Queue] = set()

    def publish(self, doc: dict) -> None:
        for q in list(self._clients):
            if q.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    q.get_nowait()
                q.dropped = getattr(q, "dropped", 0) + 1
            q.put_nowait(doc)

    def subscribe(self) -> asyncio.Queue:
        q: asyncio.Queue = asyncio.Queue(self.maxsize)
        self._clients.add(q)
        return q

    def unsubscribe(self, q: asyncio.Queue) -> None:
        self._clients.discard(q)

    @property
    def clients(self) -> int:
        return len(self._clients)


@router.websocket("/stream")
async def stream(ws: WebSocket) -> None:
    """Every live document (``{"type": "job" | "telemetry" | ...}``) as JSON text frames."""
    await ws.accept()
    broadcaster: Broadcaster = ws.app.state.service.broadcaster
    q = broadcaster.subscribe()
    try:
        while True:
            doc = await q.get()
            dropped = getattr(q, "dropped", 0)
            if dropped:
                q.dropped = 0
                await ws.send_json({"type": "dropped", "count": dropped})
            await ws.send_json(doc)
    except WebSocketDisconnect:
        pass
    finally:
        broadcaster.unsubscribe(q)
