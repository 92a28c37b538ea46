"""``diagnose(log, model, validate=None, ...) -> DiagnosisReport``: the pure entry point the CLI
and the API endpoint call. Deterministic (no wall clock, no random draws); plots are written
only when ``out_dir`` is given."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from api_schema.diagnosis import TRANSMITTER_LOG_COLUMNS, DcMotorGearModel, DiagnosisReport, LinearAxisModel

from .logio import Log, check_log, concat_logs, log_from_arrays, parse_model, read_log, read_model


def _one_log(x, required: tuple[str, ...], position: str | None, k: int) -> Log:
    if isinstance(x, Log):
        log = x
    elif isinstance(x, str | Path):
        log = read_log(x)
    elif isinstance(x, dict):
        log = log_from_arrays(x, source=f"run {k + 1}")
    else:
        raise ValueError(f"unsupported log input of type {type(x).__name__}")
    return check_log(log, required, position)


def _as_log(x, required: tuple[str, ...], position: str | None = None) -> Log:
    """One log or several runs (a list or tuple of paths, Logs or dicts of arrays): each run is
    checked (and split where time or position jumps) and the runs are joined with boundaries."""
    items = list(x) if isinstance(x, list | tuple) else [x]
    if not items:
        raise ValueError("no log given")
    return concat_logs([_one_log(it, required, position, k) for k, it in enumerate(items)])


def _as_model(m) -> DcMotorGearModel | LinearAxisModel:
    if isinstance(m, DcMotorGearModel | LinearAxisModel):
        return m
    if isinstance(m, str | Path):
        return read_model(m)
    if isinstance(m, dict):
        return parse_model(m)
    raise ValueError(f"unsupported model input of type {type(m).__name__}")


def required_columns(model) -> tuple[str, ...]:
    """Columns a log must have; ``current_a`` of a transmitter log is optional (what it alone
    identifies is then reported as not identified)."""
    if isinstance(model, DcMotorGearModel):
        motion = model.speed_column or "theta_rad"
        return tuple(c for c in TRANSMITTER_LOG_COLUMNS if c not in ("current_a", "theta_rad")) + (motion,)
    motion = model.position_column if model.position_column else model.speed_column
    return tuple(dict.fromkeys(("t_s", model.input_column, motion)))


def position_column(model) -> str | None:
    if isinstance(model, DcMotorGearModel):
        return None if model.speed_column else "theta_rad"
    return model.position_column


def _with_position(log: Log, speed_col: str, pos_col: str) -> Log:
    """The position as the integral of the speed column, from 0 in each run."""
    from scipy.integrate import cumulative_trapezoid

    t, w = log["t_s"], log[speed_col]
    pos = np.concatenate([cumulative_trapezoid(w[a:b], t[a:b], initial=0.0) for a, b in log.run_ranges])
    return Log(columns={**log.columns, pos_col: pos}, source=log.source, runs=log.runs, warnings=log.warnings)


def _prepare(log: Log, model) -> Log:
    if isinstance(model, DcMotorGearModel) and model.speed_column:
        return _with_position(log, model.speed_column, "theta_rad")
    if isinstance(model, LinearAxisModel) and not model.position_column:
        return _with_position(log, model.speed_column, "_position_from_speed")
    return log


def diagnose(log, model, validate=None, *, out_dir: str | Path | None = None, horizon: int = 50,
             block_s: float | None = None, n_pairs: int = 4, nested: bool = True,
             progress: Callable[[str], None] = lambda s: None) -> DiagnosisReport:
    """Diagnose the sim-to-real gap of ``model`` on ``log`` (path, Log or dict of arrays, or a
    list of them: several runs). ``validate``: separate log(s) to score on; otherwise time blocks
    of ``log`` inside each run (``nested``: fit / choice / fit / test, the shrink of the chosen
    model reported on the test blocks as well).

    BLAS runs on one thread meanwhile: the fit makes thousands of tiny matrix exponentials and
    least-squares steps, for which OpenBLAS's thread pool costs more than it gives (a benchmark
    case took 16 s instead of 7 s on 2 idle cores), and parallel diagnoses already use the cores."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _diagnose(log, model, validate, out_dir=out_dir, horizon=horizon, block_s=block_s,
                         n_pairs=n_pairs, nested=nested, progress=progress)


def _diagnose(log, model, validate, *, out_dir, horizon, block_s, n_pairs, nested, progress) -> DiagnosisReport:
    model = _as_model(model)
    req = required_columns(model)
    pos = position_column(model)
    log = _prepare(_as_log(log, req, pos), model)
    vlog = _prepare(_as_log(validate, req, pos), model) if validate is not None else None
    if isinstance(model, LinearAxisModel) and not model.position_column:
        model = model.model_copy(update={"position_column": "_position_from_speed"})
        speed_only = True
    else:
        speed_only = isinstance(model, DcMotorGearModel) and bool(model.speed_column)
    if isinstance(model, DcMotorGearModel) and vlog is not None and \
            ("current_a" in log.columns) != ("current_a" in vlog.columns):
        raise ValueError("the log and the validation log must both have current_a, or both lack it")
    if vlog is not None and abs(vlog.dt_s - log.dt_s) > 0.01 * log.dt_s:
        raise ValueError(f"validation log is sampled at {vlog.dt_s:g} s, the log at {log.dt_s:g} s")
    if isinstance(model, DcMotorGearModel):
        from .motor_diagnose import diagnose_motor

        report, plot_data = diagnose_motor(log, model, vlog, horizon=horizon, block_s=block_s or 1.0,
                                           n_pairs=n_pairs, nested=nested, speed_only=speed_only,
                                           progress=progress)
    else:
        from .axis import diagnose_axis

        report, plot_data = diagnose_axis(log, model, vlog, block_s=block_s or 2.0, nested=nested,
                                          progress=progress)
        if speed_only:
            report["not_identified"] = ["encoder_quantization: the log has a speed column, no position readings "
                                        "to read an encoder grid from"]
            report["quantization"] = {"found": "no", "reason": "no position readings (speed_column)"}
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
