"""Security headers (issue 14, item 6), as a plain ASGI middleware: every HTTP response says
``X-Content-Type-Options: nosniff``; the console (``/`` and ``/ui/...``) is served with a strict
Content-Security-Policy: scripts, styles and connections only from this origin, no inline script or
inline handlers, no plugins, and no framing by another site (``frame-ancestors 'none'``). A label
that slips into HTML as markup therefore still cannot run script."""

from __future__ import annotations

CONSOLE_CSP = "; ".join([
    "default-src 'self'",
    "script-src 'self'",
    "style-src 'self'",
    "img-src 'self' data: blob:",
    "connect-src 'self'",
    "font-src 'self'",
    "object-src 'none'",
    "base-uri 'none'",
    "form-action 'self'",
    "frame-ancestors 'none'",
])
COMMON = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]
CONSOLE = [(b"content-security-policy", CONSOLE_CSP.encode()), (b"x-frame-options", b"DENY")]
# the 3D view proxied under /viser/ (issue 14 item 5) is framed by the console only; its page is viser's
# own build (inline script), so it gets no script policy, but no other site may frame its buttons
VISER = [(b"content-security-policy", b"frame-ancestors 'self'"), (b"x-frame-options", b"SAMEORIGIN")]


def is_console(path: str) -> bool:
    return path == "/" or path.startswith("/ui/")


class SecurityHeaders:
    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        extra = COMMON + (CONSOLE if is_console(path) else VISER if path.startswith("/viser") else [])

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                names = {k.lower() for k, _ in message.get("headers", [])}
                message["headers"] = list(message.get("headers", [])) + [(k, v) for k, v in extra if k not in names]
            await send(message)

        await self.app(scope, receive, send_with_headers)
