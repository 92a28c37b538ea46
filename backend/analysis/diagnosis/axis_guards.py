"""Guards of the force-domain (``linear_axis``) diagnosis, issue 12: a log without motion is
refused, standstill rows are found, and the position filter cutoff is chosen from the data."""

from __future__ import annotations

import numpy as np

from api_schema.diagnosis import LinearAxisModel

from .split import indices, run_blocks

FILTER_GRID_HZ = (2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0, 50.0, 80.0, 100.0, 150.0, 250.0)


def moving_rows(data) -> np.ndarray:
    """Rows of an AxisData whose |speed| is at least 1 % of its 99th percentile."""
    qd = np.abs(data.columns()["qd"])
    return qd >= 0.01 * max(float(np.percentile(qd, 99)), 1e-300)


def require_motion(log, model: LinearAxisModel) -> None:
    """A log whose position moves less than 20 times its own noise (or reading step) in every
    run carries no dynamics: refused, it identifies nothing."""
    q = log[model.position_column]
    moved, floor = 0.0, 0.0
    for a, b in log.run_ranges:
        d = np.diff(q[a:b])
        nz = np.abs(d[d != 0])
        noise = float(np.std(np.diff(q[a:b], 2))) / np.sqrt(6)  # white noise through a second difference
        floor = max(floor, noise, float(np.min(nz)) if nz.size else 0.0)
        moved = max(moved, float(np.ptp(q[a:b])))
    if moved <= 20 * floor:
        raise ValueError(f"{log.source}: the position moves by {moved:.3g} at most, under 20 times its noise or "
                         f"reading step ({floor:.3g}): a log without motion identifies nothing; excite the axis")


def choose_filter_hz(log, model: LinearAxisModel, block_s: float) -> tuple[float, dict[str, float]]:
    """The position filter cutoff with the lowest held-out error of the nominal model, on
    alternating blocks of the fit log only (a validation log is never used to choose it)."""
    fs = 1.0 / log.dt_s
    grid = [f for f in FILTER_GRID_HZ if f < 0.45 * fs] or [0.2 * fs]
    from .axis import AxisCandidate, AxisData, _fit, _predict, rel_err

    nominal = AxisCandidate("nominal", [None], lambda c, g, d: {})
    errs = {}
    for f in grid:
        d = AxisData(log, model, filter_hz=f)
        block = max(int(round(block_s / (d.dt_s * model.decimation))), 20)
        b = run_blocks(d.runs, min(block, max(len(d.y) // 2, 1)), ("fit", "score"))
        fr, sr = indices(b["fit"]), indices(b["score"])
        if model.exclude_standstill:
            mv = moving_rows(d)
            fr, sr = fr[mv[fr]], sr[mv[sr]]
        _, _, th, _, names = _fit(nominal, d, fr, model)
        errs[f"{f:g}"] = rel_err(d.y, _predict(nominal, None, d, model, th, names), sr)
    best = min(errs, key=errs.get)
    return float(best), errs
