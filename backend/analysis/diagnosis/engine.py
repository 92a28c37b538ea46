"""``diagnose(log, model, validate=None, ...) -> DiagnosisReport``: the pure entry point the CLI
and the API endpoint call. Deterministic (no wall clock, no random draws); plots are written
only when ``out_dir`` is given."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from api_schema.diagnosis import TRANSMITTER_LOG_COLUMNS, DcMotorGearModel, DiagnosisReport, LinearAxisModel

from .logio import Log, check_log, log_from_arrays, parse_model, read_log, read_model


def _as_log(x, required: tuple[str, ...]) -> Log:
    if isinstance(x, Log):
        log = x
    elif isinstance(x, str | Path):
        log = read_log(x)
    elif isinstance(x, dict):
        log = log_from_arrays(x)
    else:
        raise ValueError(f"unsupported log input of type {type(x).__name__}")
    return check_log(log, required)


def _as_model(m) -> DcMotorGearModel | LinearAxisModel:
    if isinstance(m, DcMotorGearModel | LinearAxisModel):
        return m
    if isinstance(m, str | Path):
        return read_model(m)
    if isinstance(m, dict):
        return parse_model(m)
    raise ValueError(f"unsupported model input of type {type(m).__name__}")


def required_columns(model) -> tuple[str, ...]:
    if isinstance(model, DcMotorGearModel):
        return TRANSMITTER_LOG_COLUMNS
    return tuple(dict.fromkeys(("t_s", model.input_column, model.position_column)))


def diagnose(log, model, validate=None, *, out_dir: str | Path | None = None, horizon: int = 50,
             block_s: float | None = None, n_pairs: int = 4,
             progress: Callable[[str], None] = lambda s: None) -> DiagnosisReport:
    """Diagnose the sim-to-real gap of ``model`` on ``log`` (path, Log or dict of arrays).
    ``validate``: a separate log to score on; otherwise alternating time blocks of ``log``."""
    model = _as_model(model)
    req = required_columns(model)
    log = _as_log(log, req)
    vlog = _as_log(validate, req) if validate is not None else None
    if vlog is not None and abs(vlog.dt_s - log.dt_s) > 0.01 * log.dt_s:
        raise ValueError(f"validation log is sampled at {vlog.dt_s:g} s, the log at {log.dt_s:g} s")
    if isinstance(model, DcMotorGearModel):
        from .motor_diagnose import diagnose_motor

        report, plot_data = diagnose_motor(log, model, vlog, horizon=horizon, block_s=block_s or 2.0,
                                           n_pairs=n_pairs, progress=progress)
    else:
        from .axis import diagnose_axis

        report, plot_data = diagnose_axis(log, model, vlog, block_s=block_s or 2.0, progress=progress)
    rep = DiagnosisReport(**report)
    if out_dir is not None:
        from .plots import write_plots

        paths = write_plots(plot_data, rep, Path(out_dir))
        rep = rep.model_copy(update={"plots": [str(p) for p in paths]})
    return rep


def to_jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x
