"""The ``laseralign`` command line. Each sub-command lives in its own module of this package
and exposes ``register(subparsers)``; add new ones to COMMANDS."""

from __future__ import annotations

import argparse
import importlib
import sys

# ``diagnose`` registers both diagnose and diagnose-benchmark; ``stations`` registers merge-stations
COMMANDS = ["bench", "serve", "token", "cert", "openapi", "flatness", "shims", "stations", "diagnose", "emulate"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="laseralign", description="Automated laser alignment and flatness")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"backend.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"laseralign {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
