"""What the long-running commands share: ``--json`` (one clean JSON document on stdout) and
``--quiet`` (no progress for a person on stderr)."""

from __future__ import annotations

import sys


def add_output_flags(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def progress(args):
    if getattr(args, "quiet", False):
        return lambda s: None
    return lambda s: print(s, file=sys.stderr, flush=True)
