"""Diagnosis of a ``dc_motor_gear`` log: gap of the nominal model, per-effect fits ranked on
held-out segments, pairs, warnings. Returns the report and the arrays the plots need."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from api_schema.diagnosis import DcMotorGearModel, EffectResult, GapReport, HeldOutSplit, PairResult
from sim.effects import CATALOG

from . import gap as G
from .motor import MotorData, Predictor, combined_error, drive_from_model, scored_indices, segment_starts, smooth_speed
from .motor_fit import EffectFitter
from .ranking import alike_warnings, rank, verdict
from .split import alternating_blocks

METRIC = "short_horizon_nrmse"
METRIC_DESCRIPTION = (
    "sqrt((nrmse_theta^2 + nrmse_current^2)/2) of {h}-sample ({hs:g} s) predictions re-initialised from "
    "the log ({w}-sample warm-up on measured voltage); theta normalised by its RMS motion within a horizon, "
    "current by its RMS; on held-out data")


def _errs(pred: Predictor, effects, starts) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    rt, ri = pred.residuals(effects, starts)
    return (combined_error(rt, ri), float(np.sqrt(np.mean(rt**2))), float(np.sqrt(np.mean(ri**2))), rt, ri)


def segment_t(res_a, res_b, horizon: int) -> float:
    """Paired t statistic over held-out segments of (SSE with a) - (SSE with b)."""
    sa = (res_a[0] ** 2 + res_a[1] ** 2).reshape(-1, horizon).sum(axis=1)
    sb = (res_b[0] ** 2 + res_b[1] ** 2).reshape(-1, horizon).sum(axis=1)
    d = sa - sb
    sd = float(np.std(d, ddof=1))
    return float(np.mean(d) / sd * np.sqrt(len(d))) if sd > 0 else 0.0


def _regime_pairs(before: dict[str, float], after: dict[str, float]) -> dict[str, tuple[float, float]]:
    return {k: (before[k], after[k]) for k in before if k in after}


def _combined_regimes(rt, ri, idx, masks) -> dict[str, float]:
    r = np.sqrt(0.5 * (rt**2 + ri**2))
    return G.regime_errors(r, idx, masks)


def diagnose_motor(log, model: DcMotorGearModel, validate=None, *, horizon: int = 50, warmup: int = 25,
                   block_s: float = 2.0, n_pairs: int = 4,
                   progress: Callable[[str], None] = lambda s: None) -> tuple[dict, dict]:
    drive = drive_from_model(model)
    data = MotorData.from_log(log)
    fit_pred = Predictor(data, drive, horizon=horizon, warmup=warmup)
    if validate is not None:
        vdata = MotorData.from_log(validate)
        score_pred = Predictor(vdata, drive, horizon=horizon, warmup=warmup)
        fit_ranges, score_ranges = [(0, len(data))], [(0, len(vdata))]
        split = dict(kind="validation_log", block_s=None, score_source="validation_log")
    else:
        score_pred = fit_pred
        block = max(int(round(block_s / data.dt_s)), 2 * (horizon + warmup) + 30)
        fit_ranges, score_ranges = alternating_blocks(len(data), block)
        split = dict(kind="alternating_blocks", block_s=block * data.dt_s, score_source="log")
    fit_starts = segment_starts(fit_ranges, horizon, warmup)
    score_starts = segment_starts(score_ranges, horizon, warmup)
    if len(fit_starts) < 4 or len(score_starts) < 4:
        raise ValueError("log too short for a held-out diagnosis: need several seconds of data")
    split_model = HeldOutSplit(fit_ranges=fit_ranges, score_ranges=score_ranges,
                               n_fit=len(fit_starts) * horizon, n_score=len(score_starts) * horizon, **split)
    sd = score_pred.data
    idx = scored_indices(score_starts, horizon)
    speed = smooth_speed(sd.theta_rad, sd.dt_s)
    masks = G.regime_masks(speed, sd.voltage_v, np.gradient(speed, sd.dt_s), sd.dt_s)

    e0, e0t, e0i, r0t, r0i = _errs(score_pred, (), score_starts)
    reg0 = _combined_regimes(r0t, r0i, idx, masks)
    fitter = EffectFitter(fit_pred, fit_starts)
    singles, fits, deltas, after_res = [], {}, {}, {}
    for k, name in enumerate(CATALOG):
        progress(f"diagnose: fitting {name} ({k + 1}/{len(CATALOG)})")
        fit = fitter.fit_single(name)
        fits[name] = fit
        e1, e1t, e1i, r1t, r1i = _errs(score_pred, fit.effects, score_starts)
        deltas[name] = np.concatenate([r0t - r1t, r0i - r1i])
        after_res[name] = (r1t, r1i)
        singles.append(EffectResult(
            name=name, params={k2: v for k2, v in fit.params[name].items() if k2 != "name"},
            uncertainty=fit.uncertainty.get(name, {}), error_before=e0, error_after=e1, shrink=1 - e1 / e0,
            per_signal={"theta_rad": (e0t, e1t), "current_a": (e0i, e1i)},
            per_regime=_regime_pairs(reg0, _combined_regimes(r1t, r1i, idx, masks)),
            note="" if fit.effects else "not identifiable from this log (no grid found)"))
    ranked = rank(singles)
    # Pairs by forward selection: the second effect is fitted on top of the best single (its
    # grids searched again), the three best seconds (fit-set error) are then refitted jointly.
    first = ranked[0].name
    seconds = []
    for name in CATALOG if n_pairs > 1 else ():
        if name != first and fits[first].effects:
            progress(f"diagnose: fitting {name} on top of {first}")
            seconds.append(fitter.fit_single(name, base=fits[first].effects))
    seconds = sorted((f for f in seconds if f.effects), key=lambda f: f.fit_error)[:n_pairs - 1]
    pairs, pair_res = [], {}
    for sec in seconds:
        b = sec.names[0]
        progress(f"diagnose: joint fit of {first} + {b}")
        fit = fitter.fit_pair(fits[first], sec)
        e1, _, _, r1t, r1i = _errs(score_pred, fit.effects, score_starts)
        pair_res[(first, b)] = (r1t, r1i)
        pairs.append(PairResult(names=(first, b), params={n: {k2: v for k2, v in p.items() if k2 != "name"}
                                                          for n, p in fit.params.items()},
                                error_before=e0, error_after=e1, shrink=1 - e1 / e0,
                                significance=segment_t(after_res[first], (r1t, r1i), horizon)))
    pairs.sort(key=lambda p: p.error_after)
    found, explained, shrink = verdict(ranked, pairs)
    warnings, advice = alike_warnings(deltas, ranked)

    # ---- the gap of the nominal model
    progress("diagnose: residual analysis")
    one = Predictor(sd, drive, horizon=1, warmup=warmup)
    one_starts = segment_starts(score_ranges, 1, warmup)
    o_t, o_i = one.residuals((), one_starts)
    o_idx = scored_indices(one_starts, 1)
    replay = score_pred.replay(())
    rep_t = float(np.sqrt(np.mean((replay["theta_rad"] - sd.theta_rad) ** 2)) / max(np.std(sd.theta_rad), 1e-12))
    rep_i = float(np.sqrt(np.mean((replay["current_a"] - sd.current_a) ** 2)) / score_pred.scale_current_a)
    signals = {
        "theta_rad": G.signal_gap(r0t, idx, len(sd), sd.dt_s, masks, sd.voltage_v, o_t, sd.voltage_v[o_idx - 1],
                                  short_error=e0t, replay_error=rep_t),
        "current_a": G.signal_gap(r0i, idx, len(sd), sd.dt_s, masks, sd.voltage_v, o_i, sd.voltage_v[o_idx - 1],
                                  short_error=e0i, replay_error=rep_i),
    }
    worst = G.worst_regimes(signals)
    summary = (f"nominal model: short-horizon nrmse theta {e0t:.3g}, current {e0i:.3g}; open-loop replay "
               f"theta error {rep_t:.3g} of its spread (drifts), current {rep_i:.3g}; "
               f"worst regimes: {', '.join(worst) if worst else 'none stands out'}")
    fin = pair_res.get(tuple(found)) if len(found) == 2 else after_res[found[0]]
    unexplained = ""
    if not explained:
        rr = _combined_regimes(fin[0], fin[1], idx, masks)
        e_fin = combined_error(*fin)
        hot = [f"{k} ({v / e_fin:.2f}x)" for k, v in sorted(rr.items(), key=lambda kv: -kv[1]) if v > 1.2 * e_fin]
        unexplained = (f"no catalog effect explains the gap (best held-out shrink {shrink:.2f}); the remaining "
                       f"error lies in: {', '.join(hot) if hot else 'all regimes alike (noise-like)'}")
    report = dict(metric=METRIC, metric_description=METRIC_DESCRIPTION.format(
        h=horizon, hs=horizon * data.dt_s, w=warmup), model_kind="dc_motor_gear", split=split_model,
        gap=GapReport(signals=signals, worst_regimes=worst, summary=summary), effects=ranked, pairs=pairs,
        found=found, explained=explained, unexplained=unexplained, warnings=warnings, advice=advice)
    plot_data = dict(kind="dc_motor_gear", t_s=sd.t_s[idx], speed=speed[idx], idx=idx,
                     before={"theta_rad": r0t, "current_a": r0i}, after={"theta_rad": fin[0], "current_a": fin[1]},
                     found=found, scales={"theta_rad": score_pred.scale_theta_rad,
                                          "current_a": score_pred.scale_current_a},
                     measured={"theta_rad": sd.theta_rad[idx], "current_a": sd.current_a[idx]})
    return report, plot_data
