"""``laseralign serve``: run the service (default: simulated transmitter, SQLite, 127.0.0.1)."""

from __future__ import annotations

import subprocess
import sys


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

    from backend.app import create_app
    from backend.settings import Settings

    overrides = {k: v for k, v in {"host": args.host, "port": args.port, "device": args.device,
                                   "db_url": args.db, "sim_floor": args.sim_floor}.items() if v is not None}
    settings = Settings(**overrides)
    _log_to_stderr()
    print(f"laseralign API: http://{settings.host}:{settings.port}/api/v1/health", flush=True)
    print(f"OpenAPI docs:   http://{settings.host}:{settings.port}/docs", flush=True)
    print(f"Console:        http://{settings.host}:{settings.port}/", flush=True)
    view = None if args.no_viser else _start_viser(settings)
    try:
        uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info",
                    timeout_graceful_shutdown=1)
    finally:
        if view is not None:
            view.terminate()
            try:
                view.wait(timeout=5)
            except subprocess.TimeoutExpired:
                view.kill()
    return 0


def _start_viser(settings):
    """The viser 3D/trace view beside the API, in its own process: it is a client of the public API
    (frontend sits above backend, so it is started, not imported). Always bound to 127.0.0.1."""
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    cmd = [sys.executable, "-m", "frontend.viser_view", "--api", f"http://{host}:{settings.port}",
           "--host", "127.0.0.1", "--port", str(settings.viser_port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    print(f"3D view:        http://127.0.0.1:{settings.viser_port}/", flush=True)
    return proc


def register(sub) -> None:
    p = sub.add_parser("serve", help="start the service")
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--device", default=None, help="sim, or a serial URL")
    p.add_argument("--db", default=None, help="database URL (default sqlite:///var/laseralign.sqlite)")
    p.add_argument("--sim-floor", default=None, choices=("clean", "workshop", "factory"),
                   help="simulated floor disturbances (docs/measurement.md; env LASERALIGN_SIM_FLOOR)")
    p.add_argument("--no-viser", action="store_true", help="do not start the viser 3D view beside the API")
    p.set_defaults(func=_serve)
