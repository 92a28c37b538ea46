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

from .quant import reading_changes


@dataclass(frozen=True)
class Log:
    """A measured log: named float columns of equal length, made of one or more runs.

    ``runs``: half-open sample ranges [start, stop) of the runs, in order and covering the log
    (None: one run). Inside a run ``t_s`` is strictly increasing and uniformly sampled; nothing
    that filters, differentiates, warms up or splits into blocks may cross a run boundary.
    ``warnings``: what was found while reading (e.g. a glued log split into runs)."""

    columns: dict[str, np.ndarray]
    source: str = "log"
    runs: tuple[tuple[int, int], ...] | None = None
    warnings: tuple[str, ...] = ()

    @property
    def run_ranges(self) -> list[tuple[int, int]]:
        return list(self.runs) if self.runs else [(0, len(self))]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t_s"])

    @property
    def dt_s(self) -> float:
        t = self.columns["t_s"]
        d = np.concatenate([np.diff(t[a:b]) for a, b in self.run_ranges if b - a > 1])
        return float(np.median(d))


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


MIN_RUN_SAMPLES = 50
JUMP_FACTOR = 25.0  # a position step this many times the 99th percentile of |steps| is a jump


def find_runs(t: np.ndarray, pos: np.ndarray | None, source: str,
              start: int = 0) -> tuple[list[tuple[int, int]], list[str]]:
    """Run boundaries inside one file: time going backwards (a restart), a gap in time (a step
    over 1.5 sampling periods), or a jump of the position (a restart at another angle: a step
    JUMP_FACTOR times the 99th percentile of the steps). A repeated time stamp is an error with
    the row named (row numbers count data rows from 1, as a spreadsheet after the header)."""
    dt = np.diff(t)
    dup = np.flatnonzero(dt == 0)
    if dup.size:
        k = int(dup[0])
        raise ValueError(f"{source}: time t_s is not strictly increasing at row {k + 1} "
                         f"({t[k]} -> {t[k + 1]})")
    pos_dt = dt[dt > 0]
    med = float(np.median(pos_dt)) if pos_dt.size else 0.0
    cuts: dict[int, str] = {}
    for k in np.flatnonzero(dt < 0):
        cuts[int(k) + 1] = f"time goes back from {t[k]:g} to {t[k + 1]:g} s"
    for k in np.flatnonzero(dt > 1.5 * med):
        cuts.setdefault(int(k) + 1, f"time jumps from {t[k]:g} to {t[k + 1]:g} s")
    if pos is not None and len(pos) > 10:
        d = np.abs(np.diff(pos))
        # the reference is the 99th percentile of the reading's *changes*: a coarse encoder's
        # reading changes in fewer than 1 % of the samples, and a percentile over all steps then
        # falls between 0 and one count, which made every count a "jump" (sixth session: a 24-count
        # head encoder, fresh seed 472 case 10, split into 46-sample runs and refused)
        # (with fewer than 200 changes the 99th percentile would be the jump itself: their median)
        moved = reading_changes(pos)
        ref = float(np.percentile(moved, 99 if moved.size >= 200 else 50)) if moved.size else 0.0
        if ref > 0:
            for k in np.flatnonzero(d > JUMP_FACTOR * ref):
                cuts.setdefault(int(k) + 1, f"position jumps from {pos[k]:.6g} to {pos[k + 1]:.6g}")
    edges = [0, *sorted(cuts), len(t)]
    runs = [(start + a, start + b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    warnings = [f"{source}: {why} at row {k}; the log is split into runs there" for k, why in sorted(cuts.items())]
    for a, b in runs:
        if b - a < MIN_RUN_SAMPLES:
            raise ValueError(f"{source}: run at rows {a - start}..{b - start - 1} has only {b - a} samples "
                             f"(at least {MIN_RUN_SAMPLES} are needed); check the log around row {a - start}")
        d = np.diff(t[a - start:b - start])
        if med > 0 and np.min(d) < 0.5 * med:
            k = int(np.argmin(d)) + a - start
            raise ValueError(f"{source}: sampling is not uniform at row {k + 1} (dt {np.min(d):.3g} s, "
                             f"typical {med:.3g} s)")
    return runs, warnings


def check_log(log: Log, required: tuple[str, ...], position_column: str | None = None) -> Log:
    """Clear errors for missing columns and NaNs; time restarts, gaps and position jumps inside
    one file split it into runs (with a warning), a repeated time stamp is refused with its row."""
    missing = [c for c in required if c not in log.columns]
    if missing:
        raise ValueError(f"{log.source}: missing column(s) {', '.join(missing)}; "
                         f"present: {', '.join(log.columns) or 'none'}")
    n = len(log.columns[required[0]])
    if n < MIN_RUN_SAMPLES:
        raise ValueError(f"{log.source}: only {n} samples; at least {MIN_RUN_SAMPLES} are needed")
    for c in required:
        bad = np.flatnonzero(~np.isfinite(log.columns[c]))
        if bad.size:
            raise ValueError(f"{log.source}: column {c} has {bad.size} NaN/inf value(s), first at row {bad[0]}")
    pos = log.columns.get(position_column) if position_column else None
    runs, warns = [], list(log.warnings)
    for a, b in log.run_ranges:
        r, w = find_runs(log.columns["t_s"][a:b], None if pos is None else pos[a:b], log.source, start=a)
        runs += r
        warns += w
    return Log(columns=log.columns, source=log.source, runs=tuple(runs) if len(runs) > 1 else None,
               warnings=tuple(warns))


def concat_logs(logs: list[Log]) -> Log:
    """Several runs (files) as one log with run boundaries; the columns they all have are kept."""
    if len(logs) == 1:
        return logs[0]
    common = [c for c in logs[0].columns if all(c in lg.columns for lg in logs)]
    dts = [lg.dt_s for lg in logs]
    for lg, dt in zip(logs, dts, strict=True):
        if abs(dt - dts[0]) > 0.01 * dts[0]:
            raise ValueError(f"{lg.source} is sampled at {dt:g} s, {logs[0].source} at {dts[0]:g} s: "
                             "the runs of one diagnosis must share the sampling period")
    runs, off = [], 0
    for lg in logs:
        runs += [(a + off, b + off) for a, b in lg.run_ranges]
        off += len(lg)
    cols = {c: np.concatenate([lg.columns[c] for lg in logs]) for c in common}
    return Log(columns=cols, source=" + ".join(lg.source for lg in logs), runs=tuple(runs),
               warnings=tuple(w for lg in logs for w in lg.warnings))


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
