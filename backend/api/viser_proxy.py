"""The viser 3D view inside the console: ``/viser/`` proxies the view that `laseralign serve` starts
on 127.0.0.1:viser_port (HTTP for its page, WebSocket for its scene), so the tablet reaches it on
the console's own origin and port, over the same TLS and with the same session (issue 14 item 5).

The view's own buttons command the API with the operator token `serve` handed it, so beyond
loopback the proxy needs an operator (a viewer's session could otherwise confirm or cancel a job
through it). The frontend package is not imported: the view is another process, reached over HTTP."""

from __future__ import annotations

import asyncio
import contextlib
import urllib.error
import urllib.request

from fastapi import APIRouter, HTTPException, Request, WebSocket, status
from fastapi.responses import Response
from starlette.websockets import WebSocketDisconnect

from backend.api.auth import rank

router = APIRouter(tags=["ui"])
HOP_HEADERS = ("content-type", "content-encoding", "cache-control")


def _allowed(conn) -> bool:
    p = conn.scope.get("state", {}).get("principal")
    if p is None:
        return not conn.app.state.settings.beyond_loopback  # on loopback as before: open
    return rank(p.role) >= rank("operator")


def _upstream(conn, path: str, scheme: str) -> str:
    return f"{scheme}://127.0.0.1:{conn.app.state.settings.viser_port}/{path}"


def _get(url: str, accept_encoding: str) -> tuple[int, dict, bytes]:
    req = urllib.request.Request(url, headers={"Accept-Encoding": accept_encoding})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, {k.lower(): v for k, v in r.headers.items()}, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, {"content-type": "text/plain"}, exc.read()


@router.get("/viser", include_in_schema=False)
@router.get("/viser/{path:path}", include_in_schema=False)
async def viser_http(request: Request, path: str = "") -> Response:
    if not _allowed(request):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "the 3D view needs the operator role (its buttons run jobs)")
    if request.url.path == "/viser":
        return Response(status_code=307, headers={"Location": "/viser/"})
    try:
        code, headers, body = await asyncio.to_thread(_get, _upstream(request, path, "http"),
                                                      request.headers.get("accept-encoding", ""))
    except (urllib.error.URLError, OSError, TimeoutError):
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE,
                            "the 3D view is not running (serve was started with --no-viser?)") from None
    return Response(body, status_code=code, headers={k: v for k, v in headers.items() if k in HOP_HEADERS})


@router.websocket("/viser")
@router.websocket("/viser/{path:path}")
async def viser_ws(ws: WebSocket, path: str = "") -> None:
    """The view's scene stream, frame for frame in both directions (binary msgpack and text)."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    if not _allowed(ws):
        await ws.close(code=1008, reason="the 3D view needs the operator role")
        return
    wanted = [p.strip() for p in ws.headers.get("sec-websocket-protocol", "").split(",") if p.strip()]
    try:
        upstream = await connect(_upstream(ws, path, "ws"), subprotocols=wanted or None, max_size=50 * 1024 * 1024,
                                 compression=None, open_timeout=5)
    except (OSError, TimeoutError, ConnectionClosed):
        await ws.close(code=1011, reason="the 3D view is not running")
        return
    await ws.accept(subprotocol=upstream.subprotocol)

    async def down() -> None:  # view -> browser
        async for msg in upstream:
            await (ws.send_bytes(msg) if isinstance(msg, bytes) else ws.send_text(msg))

    async def up() -> None:  # browser -> view
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            await upstream.send(msg["bytes"] if msg.get("bytes") is not None else msg.get("text", ""))

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await upstream.close()
        with contextlib.suppress(RuntimeError, WebSocketDisconnect, ConnectionClosed):
            await ws.close()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, ConnectionClosed, RuntimeError):
                await t
