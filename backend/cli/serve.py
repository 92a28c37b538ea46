"""``laseralign serve``: run the service (default: simulated transmitter, SQLite, 127.0.0.1).

Beyond loopback (``--host 0.0.0.0`` or any non-loopback address) it serves HTTPS with ``--tls-cert``
and ``--tls-key`` and refuses plain HTTP unless ``--insecure-lan``; it prints a one-time login link
that opens an admin browser session (backend/api/auth.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def check_transport(settings) -> str | None:
    """The one-line reason the service must not start with these settings, or None."""
    if bool(settings.tls_cert) != bool(settings.tls_key):
        return "--tls-cert and --tls-key go together"
    for f in (settings.tls_cert, settings.tls_key):
        if f and not Path(f).is_file():
            return f"TLS file {f} does not exist (make a pair with `laseralign cert create`)"
    if settings.beyond_loopback and not settings.tls and not settings.insecure_lan:
        return (f"refusing plain HTTP on {settings.host} (beyond loopback): give --tls-cert FILE --tls-key FILE "
                "(`laseralign cert create` makes a self-signed pair) or --insecure-lan")
    return None


def _log_to_stderr() -> None:
    """The service's own messages (job shutdown and clean-up) beside uvicorn's, in its format."""
    import logging

    handler = logging.StreamHandler()
    handler.setFormatter(logging.Formatter("%(levelname)-9s %(name)s: %(message)s"))
    logger = logging.getLogger("backend")
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)


def _serve(args) -> int:
    import uvicorn

    from backend.api.auth import AuthState
    from backend.app import create_app
    from backend.settings import Settings

    overrides = {k: v for k, v in {"host": args.host, "port": args.port, "device": args.device,
                                   "db_url": args.db, "tls_cert": args.tls_cert, "tls_key": args.tls_key,
                                   "sim_floor": args.sim_floor, "sim_detectors": args.sim_detectors}.items()
                 if v is not None}
    if args.insecure_lan:
        overrides["insecure_lan"] = True
    from pydantic import ValidationError

    try:
        settings = Settings(**overrides)
    except ValidationError as exc:  # e.g. --sim-detectors 9, LASERALIGN_SIM_DETECTORS=0: one line naming it
        problems = "; ".join(f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors())
        print(f"laseralign serve: error: {problems}", file=sys.stderr)
        return 2
    problem = check_transport(settings)
    if problem:
        print(f"laseralign serve: error: {problem}", file=sys.stderr)
        return 2
    _log_to_stderr()
    from backend.factory import parse_device_setting

    try:
        parse_device_setting(settings.device)  # a malformed setting is a one-line error, not a traceback
    except ValueError as exc:
        print(f"laseralign serve: {exc}", file=sys.stderr)
        return 2
    auth = AuthState(settings)
    scheme = "https" if settings.tls else "http"
    shown = _shown_host(settings.host)
    base = f"{scheme}://{shown}:{settings.port}"
    print(f"laseralign API: {base}/api/v1/health", flush=True)
    print(f"OpenAPI docs:   {base}/docs", flush=True)
    print(f"Console:        {base}/", flush=True)
    print(f"Login link (one use, opens an admin session): {base}/?login={auth.new_login_link()}", flush=True)
    view = None if args.no_viser else _start_viser(settings, auth, scheme)
    tls = {"ssl_certfile": settings.tls_cert, "ssl_keyfile": settings.tls_key} if settings.tls else {}
    try:
        uvicorn.run(create_app(settings, auth=auth), host=settings.host, port=settings.port, log_level="info",
                    timeout_graceful_shutdown=1, ws_per_message_deflate=False, **tls)
    finally:
        if view is not None:
            view.terminate()
            try:
                view.wait(timeout=5)
            except subprocess.TimeoutExpired:
                view.kill()
    return 0


def _shown_host(host: str) -> str:
    """The address to print in links: the machine's name when bound to every interface."""
    if host in ("0.0.0.0", "::"):
        import socket

        return socket.gethostname()
    return f"[{host}]" if ":" in host else host


def _start_viser(settings, auth, scheme: str):
    """The viser 3D/trace view beside the API, in its own process: it is a client of the public API
    (frontend sits above backend, so it is started, not imported). Always bound to 127.0.0.1; it
    reads and commands with an in-memory operator token handed over in its environment (never shown)."""
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    cmd = [sys.executable, "-m", "frontend.viser_view", "--api", f"{scheme}://{host}:{settings.port}",
           "--host", "127.0.0.1", "--port", str(settings.viser_port), "--exit-with-stdin"]
    env = {**os.environ, "LASERALIGN_TOKEN": auth.internal_token}
    if settings.tls:
        env["LASERALIGN_CA_FILE"] = str(settings.tls_cert)
    # its stdin is a pipe held by this process: it exits when the pipe closes, so it never outlives the
    # service (SIGTERM ends serve inside uvicorn, before the clean-up below; kill -9 runs none)
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env)
    print(f"3D view:        http://127.0.0.1:{settings.viser_port}/ (on this machine)", flush=True)
    return proc


def register(sub) -> None:
    p = sub.add_parser("serve", help="start the service")
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1; beyond loopback needs TLS)")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--device", default=None, help="sim, or a serial URL")
    p.add_argument("--db", default=None, help="database URL (default sqlite:///var/laseralign.sqlite)")
    p.add_argument("--tls-cert", default=None, metavar="FILE", help="PEM certificate: serve HTTPS")
    p.add_argument("--tls-key", default=None, metavar="FILE", help="PEM private key of --tls-cert")
    p.add_argument("--insecure-lan", action="store_true",
                   help="allow plain HTTP beyond loopback (tokens and cookies travel in clear)")
    p.add_argument("--sim-floor", default=None, choices=("clean", "workshop", "factory"),
                   help="simulated floor disturbances (docs/measurement.md; env LASERALIGN_SIM_FLOOR)")
    p.add_argument("--sim-detectors", type=int, default=None, metavar="N",
                   help="detectors of the simulator, 1..8 (default 1; env LASERALIGN_SIM_DETECTORS)")
    p.add_argument("--no-viser", action="store_true", help="do not start the viser 3D view beside the API")
    p.set_defaults(func=_serve)
