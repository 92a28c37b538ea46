"""``laseralign openapi [--check]``: export the service's OpenAPI document to
api_schema/openapi.json (``--check`` exits 1 when the committed copy is stale)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

OPENAPI_PATH = Path(__file__).resolve().parents[2] / "api_schema" / "openapi.json"


def openapi_text() -> str:
    from backend.app import create_app

    return json.dumps(create_app().openapi(), indent=1, sort_keys=True) + "\n"


def _run(args) -> int:
    text = openapi_text()
    if args.check:
        current = OPENAPI_PATH.read_text() if OPENAPI_PATH.exists() else ""
        if current != text:
            print(f"{OPENAPI_PATH} is stale: run `laseralign openapi`", file=sys.stderr)
            return 1
        return 0
    OPENAPI_PATH.write_text(text)
    print(f"wrote {OPENAPI_PATH}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("openapi", help="export the OpenAPI document into api_schema/")
    p.add_argument("--check", action="store_true", help="fail if api_schema/openapi.json is stale")
    p.set_defaults(func=_run)
