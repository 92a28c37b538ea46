"""``laseralign serve``: run the service (default: simulated transmitter, SQLite, 127.0.0.1)."""

from __future__ import annotations


def _serve(args) -> int:
    import uvicorn

    from backend.app import create_app
    from backend.settings import Settings

    overrides = {k: v for k, v in {"host": args.host, "port": args.port, "device": args.device,
                                   "db_url": args.db}.items() if v is not None}
    settings = Settings(**overrides)
    print(f"laseralign API: http://{settings.host}:{settings.port}/api/v1/health", flush=True)
    print(f"OpenAPI docs:   http://{settings.host}:{settings.port}/docs", flush=True)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")
    return 0


def register(sub) -> None:
    p = sub.add_parser("serve", help="start the service")
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--device", default=None, help="sim, or a serial URL")
    p.add_argument("--db", default=None, help="database URL (default sqlite:///var/laseralign.sqlite)")
    p.set_defaults(func=_serve)
