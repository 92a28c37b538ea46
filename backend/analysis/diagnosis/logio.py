"""Reading and checking the inputs of a diagnosis: measured logs and model files.

Every problem is reported as a ``ValueError`` that names the file, the column or the field, so
the CLI and the API can show it unchanged.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from api_schema.diagnosis import MODEL_FILE_ADAPTER, DcMotorGearModel, LinearAxisModel


@dataclass(frozen=True)
class Log:
    """A measured log: named float columns of equal length, ``t_s`` strictly increasing."""

    columns: dict[str, np.ndarray]
    source: str = "log"

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t_s"])

    @property
    def dt_s(self) -> float:
        return float(np.median(np.diff(self.columns["t_s"])))


def _columns_from_json(doc, source: str) -> dict[str, list]:
    if isinstance(doc, dict) and "columns" in doc:
        return dict(doc["columns"])
    if isinstance(doc, list):  # event documents of a recorded job
        events = [d.get("doc", d) for d in doc if isinstance(d, dict)]
        events = [e for e in events if isinstance(e.get("data"), dict)]
        if not events:
            raise ValueError(f"{source}: no event documents with 'data' found")
        keys = list(events[0]["data"])
        cols = {k: [e["data"].get(k, float("nan")) for e in events] for k in keys}
        if "t_s" not in cols and all("time" in e for e in events):
            t0 = events[0]["time"]
            cols["t_s"] = [e["time"] - t0 for e in events]
        return cols
    raise ValueError(f"{source}: JSON trace must be {{'columns': {{...}}}} or a list of event documents")


def read_log(path: str | Path) -> Log:
    """Read a CSV log (header row) or a JSON trace recorded by a job."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"log file not found: {path}")
    if path.suffix.lower() == ".json":
        cols = _columns_from_json(json.loads(path.read_text()), str(path))
    else:
        with path.open(newline="") as fh:
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise ValueError(f"{path}: empty file") from None
            rows = [r for r in reader if r]
        if any(len(r) != len(header) for r in rows):
            bad = next(i for i, r in enumerate(rows) if len(r) != len(header))
            raise ValueError(f"{path}: row {bad + 2} has {len(rows[bad])} fields, header has {len(header)}")
        cols = {h: [r[i] for r in rows] for i, h in enumerate(header)}
    out: dict[str, np.ndarray] = {}
    for name, values in cols.items():
        try:
            out[name] = np.array([float(v) if v != "" else np.nan for v in values], dtype=float)
        except (TypeError, ValueError):
            continue  # non-numeric column (e.g. an ISO time stamp): not usable, dropped
    return Log(columns=out, source=str(path))


def check_log(log: Log, required: tuple[str, ...]) -> Log:
    """Clear errors for missing columns, NaNs and non-monotonic time; returns the log with only
    finite required columns checked (optional columns may hold gaps)."""
    missing = [c for c in required if c not in log.columns]
    if missing:
        raise ValueError(f"{log.source}: missing column(s) {', '.join(missing)}; "
                         f"present: {', '.join(log.columns) or 'none'}")
    n = len(log.columns[required[0]])
    if n < 50:
        raise ValueError(f"{log.source}: only {n} samples; at least 50 are needed")
    for c in required:
        bad = np.flatnonzero(~np.isfinite(log.columns[c]))
        if bad.size:
            raise ValueError(f"{log.source}: column {c} has {bad.size} NaN/inf value(s), first at row {bad[0]}")
    dt = np.diff(log.columns["t_s"])
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"{log.source}: time t_s is not strictly increasing at row {k + 1} "
                         f"({log.columns['t_s'][k]} -> {log.columns['t_s'][k + 1]})")
    med = np.median(dt)
    if np.max(dt) > 1.5 * med or np.min(dt) < 0.5 * med:
        raise ValueError(f"{log.source}: sampling is not uniform (dt from {dt.min():.3g} to {dt.max():.3g} s)")
    return log


def log_from_arrays(columns: dict[str, np.ndarray], source: str = "log") -> Log:
    return Log(columns={k: np.asarray(v, dtype=float) for k, v in columns.items()}, source=source)


def parse_model(doc: dict, source: str = "model") -> DcMotorGearModel | LinearAxisModel:
    """Validate a model document; unknown fields (e.g. a wrong unit suffix) are errors."""
    if not isinstance(doc, dict) or "kind" not in doc:
        raise ValueError(f"{source}: model file must be a JSON object with a 'kind' field "
                         "('dc_motor_gear' or 'linear_axis')")
    try:
        return MODEL_FILE_ADAPTER.validate_python(doc)
    except ValidationError as exc:
        msgs = []
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"][1:]) or str(err["loc"])
            if err["type"] == "extra_forbidden":
                msgs.append(f"unknown field {field!r} (wrong unit? fields carry SI units in their "
                            f"names, e.g. resistance_ohm, inductance_h)")
            else:
                msgs.append(f"{field}: {err['msg']}")
        raise ValueError(f"{source}: invalid model file: " + "; ".join(msgs)) from None


def read_model(path: str | Path) -> DcMotorGearModel | LinearAxisModel:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
    return parse_model(doc, str(path))
