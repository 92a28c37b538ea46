"""CSV for spreadsheets, safe against CSV injection (OWASP "CSV Injection"): a text cell that starts
with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return would be read as a formula by Excel,
LibreOffice or Sheets, so it gets a leading single quote and is shown as the text it is. Numbers are
written as numbers (a negative height is data, not a formula); only strings are neutralised."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence

FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def neutralise(value):
    """A cell value as a spreadsheet will read it literally."""
    if isinstance(value, str) and value.startswith(FORMULA_START):
        return "'" + value
    return value


def csv_text(fields: Sequence[str], rows: Iterable[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore")
    w.writeheader()
    for row in rows:
        w.writerow({k: neutralise(v) for k, v in row.items()})
    return buf.getvalue()
