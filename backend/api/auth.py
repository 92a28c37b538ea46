"""Who is asking (issue 14 item 5): bearer tokens for REST automation, browser sessions opened by a
one-time login link, roles, CSRF for cookie writes, the Origin of WebSocket upgrades.

- ``AuthState`` holds the one-time login links (``/?login=TOKEN``, the Jupyter convention), the
  browser sessions they open and the in-memory token of the 3D view; all in memory, hashed.
- ``AuthMiddleware`` (pure ASGI) works out the principal of every HTTP request and WebSocket
  upgrade (``scope["state"]["principal"]``), exchanges a login link for the session cookies,
  refuses a WebSocket whose Origin is another site, and beyond loopback refuses every request
  without a principal except the console's page and static files (which hold no data).
- Roles are enforced per route by ``backend.api.deps`` (viewer < operator < admin).

Cookies: ``laseralign_session`` (HttpOnly, SameSite=Strict, Secure under TLS) and
``laseralign_csrf`` (readable by the console's JavaScript, which echoes it in ``X-CSRF-Token``
on every write: double submit, checked against the session's own value)."""

from __future__ import annotations

import hashlib
import json
import secrets
import time
from dataclasses import dataclass
from http.cookies import SimpleCookie
from urllib.parse import parse_qs, urlencode, urlsplit

from fastapi import APIRouter, Request, Response, status

ROLES = ("viewer", "operator", "admin")
SESSION_COOKIE = "laseralign_session"
CSRF_COOKIE = "laseralign_csrf"
CSRF_HEADER = "X-CSRF-Token"
PUBLIC_PREFIXES = ("/ui/",)
PUBLIC_PATHS = ("/", "/favicon.ico")


def rank(role: str) -> int:
    return ROLES.index(role)


def _h(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


@dataclass(frozen=True)
class Principal:
    role: str
    via: str  # "bearer" | "session" | "internal"
    csrf: str | None = None  # the session's CSRF value (cookie sessions only)


class AuthState:
    """Login links, sessions and the 3D view's internal token. ``clock`` is passed in for tests."""

    def __init__(self, settings, clock=time.monotonic):
        self.settings = settings
        self.clock = clock
        self._links: dict[str, str] = {}  # sha256(link token) -> role; removed when used
        self._sessions: dict[str, tuple[str, str, float]] = {}  # sha256(sid) -> (role, csrf, expires)
        self.internal_token = secrets.token_urlsafe(32)  # the 3D view started by `serve` (operator)

    def new_login_link(self, role: str = "admin") -> str:
        token = secrets.token_urlsafe(32)
        self._links[_h(token)] = role
        return token

    def redeem(self, token: str) -> tuple[str, str, str] | None:
        """(session id, csrf, role) for an unused link, which is then spent; None otherwise."""
        role = self._links.pop(_h(token), None)
        if role is None:
            return None
        sid, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(24)
        self._sessions[_h(sid)] = (role, csrf, self.clock() + self.settings.session_ttl_s)
        return sid, csrf, role

    def session(self, sid: str) -> Principal | None:
        entry = self._sessions.get(_h(sid))
        if entry is None:
            return None
        role, csrf, expires = entry
        if self.clock() > expires:
            self._sessions.pop(_h(sid), None)
            return None
        return Principal(role, "session", csrf)

    def end_session(self, sid: str) -> None:
        self._sessions.pop(_h(sid), None)

    def principal(self, headers: dict[str, str], repo) -> Principal | None:
        """Bearer first (automation), then the session cookie."""
        authz = headers.get("authorization", "")
        if authz[:7].lower() == "bearer ":
            token = authz[7:].strip()
            if token and secrets.compare_digest(token, self.internal_token):
                return Principal("operator", "internal")
            role = repo.token_role(token) if token else None
            return Principal(role, "bearer") if role else None
        sid = _cookies(headers).get(SESSION_COOKIE)
        return self.session(sid) if sid else None


def _cookies(headers: dict[str, str]) -> dict[str, str]:
    c = SimpleCookie()
    try:
        c.load(headers.get("cookie", ""))
    except Exception:  # a malformed Cookie header: no cookies
        return {}
    return {k: m.value for k, m in c.items()}


def origin_allowed(headers: dict[str, str], secure: bool) -> bool:
    """A WebSocket upgrade from a browser carries Origin: it must be this service's own origin.
    Clients that are not browsers send none (they authenticate with a bearer token instead)."""
    origin = headers.get("origin")
    if origin is None:
        return True
    o = urlsplit(origin)
    return o.scheme == ("https" if secure else "http") and o.netloc.lower() == headers.get("host", "").lower()


class AuthMiddleware:
    def __init__(self, app, auth: AuthState):
        self.app = app
        self.auth = auth

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        path = scope.get("path", "")
        secure = scope.get("scheme") in ("https", "wss")
        if scope["type"] == "http" and path == "/" and "login" in parse_qs(scope.get("query_string", b"").decode(
                "latin-1"), keep_blank_values=True):
            return await self._login(scope, send, secure)
        repo = scope["app"].state.service.repo
        principal = self.auth.principal(headers, repo)
        scope.setdefault("state", {})["principal"] = principal
        if scope["type"] == "websocket" and not origin_allowed(headers, secure):
            return await send({"type": "websocket.close", "code": 1008, "reason": "cross-origin WebSocket refused"})
        public = path in PUBLIC_PATHS or path.startswith(PUBLIC_PREFIXES)
        if principal is None and self.auth.settings.beyond_loopback and not public:
            if scope["type"] == "websocket":
                return await send({"type": "websocket.close", "code": 1008, "reason": "authentication required"})
            return await _plain(send, 401, {"detail": "authentication required beyond loopback: a bearer token "
                                            "or the session of the login link that `laseralign serve` printed"},
                                [(b"www-authenticate", b"Bearer")])
        return await self.app(scope, receive, send)

    async def _login(self, scope, send, secure: bool):
        q = parse_qs(scope.get("query_string", b"").decode("latin-1"), keep_blank_values=True)
        token = (q.pop("login", [""]) or [""])[0]
        got = self.auth.redeem(token) if token else None
        if got is None:
            return await _plain(send, 403, {"detail": "this login link is unknown or was already used: "
                                            "restart `laseralign serve` (it prints a new one) or use a bearer token"})
        sid, csrf, _role = got
        flags = "; Path=/; SameSite=Strict" + ("; Secure" if secure else "")
        rest = urlencode({k: v[0] for k, v in q.items()})
        await send({"type": "http.response.start", "status": 303, "headers": [
            (b"location", ("/?" + rest if rest else "/").encode()),
            (b"cache-control", b"no-store"), (b"referrer-policy", b"no-referrer"),
            (b"set-cookie", f"{SESSION_COOKIE}={sid}; HttpOnly{flags}".encode()),
            (b"set-cookie", f"{CSRF_COOKIE}={csrf}{flags}".encode()),
            (b"content-length", b"0")]})
        await send({"type": "http.response.body", "body": b""})


async def _plain(send, code: int, body: dict, extra: list | None = None):
    data = json.dumps(body).encode()
    await send({"type": "http.response.start", "status": code, "headers": [
        (b"content-type", b"application/json"), (b"content-length", str(len(data)).encode()), *(extra or [])]})
    await send({"type": "http.response.body", "body": data})


# ---- the session as the console sees it -----------------------------------------------------------
router = APIRouter(prefix="/api/v1/auth", tags=["auth"])


@router.get("/session")
def get_session(request: Request) -> dict:
    """Who this request is: ``role`` (null when anonymous on loopback: reads only), ``via``
    (bearer, session, internal) and whether the service is bound beyond loopback."""
    p = request.scope.get("state", {}).get("principal")
    return {"role": p.role if p else None, "via": p.via if p else None,
            "beyond_loopback": request.app.state.settings.beyond_loopback}


@router.post("/logout", status_code=status.HTTP_204_NO_CONTENT)
def logout(request: Request) -> Response:
    """Ends the browser session of this cookie (a bearer token is unaffected)."""
    sid = request.cookies.get(SESSION_COOKIE)
    if sid:
        request.app.state.auth.end_session(sid)
    r = Response(status_code=status.HTTP_204_NO_CONTENT)
    r.delete_cookie(SESSION_COOKIE, path="/")
    r.delete_cookie(CSRF_COOKIE, path="/")
    return r
