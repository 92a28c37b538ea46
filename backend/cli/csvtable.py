"""Reading the small CSV tables of the CLIs (points, feet, stations): a header naming the columns
(any order, extra columns ignored), numeric cells checked one by one. Every problem is a
ValueError naming the row (0-based, header not counted) and its line, and the column."""

from __future__ import annotations

import csv
import math
from pathlib import Path


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_table(path: str | Path, required: tuple[str, ...], optional: tuple[str, ...] = (), *,
               text_columns: tuple[str, ...] = ("label",), row_name: str = "data row",
               what: str = "points") -> list[dict]:
    """Rows as dicts: float for every required/optional numeric column present, str for the text
    columns present. ``row_name`` names a row in errors ("data row 3 (line 5)")."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such {what} file: {path}")
    with path.open(newline="") as fh:
        lines = [(n, row) for n, row in enumerate(csv.reader(fh), start=1) if any(c.strip() for c in row)]
    if not lines:
        raise ValueError(f"{path} is empty: expected a header {','.join(required)}")
    header = [c.strip() for c in lines[0][1]]
    if all(_is_number(c) for c in header):
        raise ValueError(f"{path} has no header row: the first line must name {','.join(required)}")
    for name in required:
        if name not in header:
            raise ValueError(f"{path}: missing column {name!r} (header has: {', '.join(header)})")
    numeric = [c for c in (*required, *optional) if c in header]
    texts = [c for c in text_columns if c in header]
    rows = []
    for k, (line, cells) in enumerate(lines[1:]):
        where = f"{row_name} {k} (line {line})"
        if len(cells) != len(header):
            raise ValueError(f"{where} has {len(cells)} cells but the header has {len(header)}")
        row: dict = {name: cells[header.index(name)].strip() for name in texts}
        for name in numeric:
            text = cells[header.index(name)].strip()
            try:
                v = float(text)
            except ValueError:
                raise ValueError(f"non-numeric value {text!r} in column {name}, {where}") from None
            if not math.isfinite(v):
                raise ValueError(f"{'NaN' if math.isnan(v) else 'infinite'} value in column {name}, {where}")
            row[name] = v
        rows.append(row)
    return rows
