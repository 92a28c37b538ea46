"""Diagnosis of a generic one-axis machine (model kind ``linear_axis``) in the force domain.

Nominal model: the inverse dynamic model force = M qdd + Fv qd + offset, estimated by IDIM-LS
as in Janot, Gautier & Brunot 2019 (EMPS benchmark): zero-phase 4th-order Butterworth on the
position (``position_filter_hz``), central differences, first ``drop_start_samples`` dropped,
every column low-pass filtered and decimated by ``decimation``, ordinary least squares. The
metric is their relative error 100 ||y - y_hat|| / ||y|| on held-out rows.

The simulator's catalog maps to force-domain terms, each fitted jointly with the free nominal
parameters (grid parameters chosen on the fit rows only):

coulomb_friction Fc sign(qd); stribeck_friction (Fc + (Fs - Fc) exp(-(qd/vs)^2)) sign(qd);
viscous_mismatch / inertia_mismatch / current_sensor_offset: Fv / M / offset freed (no change
when the model file leaves them to be fitted anyway); input_deadzone d sign(y_nominal);
input_saturation: fit on the input clipped at L; input_delay: input leads the regressors by d
samples; backlash: regressors from the position through a play operator of width w;
encoder_quantization: the position grid is detected and reported (the filtered derivatives do not
depend on it, so it cannot change the force prediction); cogging_torque: a sin(2 pi q / P) +
b cos(2 pi q / P) for a grid of periods P.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import lsq_linear
from scipy.signal import butter, decimate, filtfilt

from api_schema.diagnosis import EffectResult, GapReport, HeldOutSplit, LinearAxisModel, PairResult
from sim.effects import CATALOG

from . import gap as G
from .axis_guards import choose_filter_hz, moving_rows, require_motion
from .quant import quantization_evidence
from .ranking import alike_warnings, rank, verdict
from .split import NESTED_PATTERN, indices, run_blocks

METRIC = "relative_force_error_percent"


def play(q: np.ndarray, width: float) -> np.ndarray:
    """Backlash (play) operator: the load follows once the motor is half a width away."""
    out = np.empty_like(q)
    ql, h = q[0], 0.5 * width
    for k, qm in enumerate(q):
        if qm - ql > h:
            ql = qm - h
        elif ql - qm > h:
            ql = qm + h
        out[k] = ql
    return out


class AxisData:
    """Full-rate filtered position and input of one log, and the decimated IDIM columns.

    Every filter, derivative, drop of the first samples and decimation is applied to each run
    on its own (``log.run_ranges``), then the runs are joined: nothing crosses a run boundary.
    ``runs``: the run ranges in the decimated row index."""

    def __init__(self, log, model: LinearAxisModel, filter_hz: float | None = None):
        self.model = model
        self.dt_s = log.dt_s
        self.filter_hz = (model.position_filter_hz or 100.0) if filter_hz is None else filter_hz
        fs = 1.0 / self.dt_s
        if self.filter_hz >= 0.5 * fs:
            raise ValueError(f"position_filter_hz {self.filter_hz} is above the Nyquist rate {0.5 * fs}")
        self.b, self.a = butter(4, self.filter_hz / (0.5 * fs))
        self.full_runs = log.run_ranges
        self.q_raw = log[model.position_column]
        self.q_f = np.concatenate([self._filt(self.q_raw[a:b]) for a, b in self.full_runs])
        self.y_full = model.input_scale * log[model.input_column]
        self.t_full = log["t_s"]
        sizes = [len(self._dec_one(np.zeros(b - a))) for a, b in self.full_runs]
        if min(sizes) < 10:
            raise ValueError(f"{log.source}: a run is too short for drop_start_samples "
                             f"{model.drop_start_samples} and decimation {model.decimation}")
        edges = np.concatenate([[0], np.cumsum(sizes)])
        self.runs = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]

    def _filt(self, x: np.ndarray) -> np.ndarray:
        pad = min(3 * max(len(self.a), len(self.b)), len(x) - 1)
        return filtfilt(self.b, self.a, x, padlen=pad)

    def _dec_one(self, x: np.ndarray) -> np.ndarray:
        x = x[self.model.drop_start_samples:]
        d = self.model.decimation
        return decimate(x, d, axis=0, zero_phase=True) if d > 1 else x

    def _dec(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([self._dec_one(x[a:b]) for a, b in self.full_runs], axis=0)

    def per_run(self, fn, q: np.ndarray) -> np.ndarray:
        return np.concatenate([fn(q[a:b]) for a, b in self.full_runs])

    def columns(self, q: np.ndarray | None = None, shift: int = 0) -> dict[str, np.ndarray]:
        q = self.q_f if q is None else q
        mats = []
        for a, b in self.full_runs:
            qr = q[a:b]
            qd = np.gradient(qr, self.dt_s)
            qdd = np.gradient(qd, self.dt_s)
            pos = qr
            if shift:
                qd, qdd, pos = (np.concatenate([x[shift:], np.repeat(x[-1], shift)]) for x in (qd, qdd, pos))
            mats.append(self._dec_one(np.column_stack([qdd, qd, np.sign(qd), np.ones_like(qd), pos])))
        d = np.concatenate(mats, axis=0)
        return {"qdd": d[:, 0], "qd": d[:, 1], "sign": d[:, 2], "one": d[:, 3], "q": d[:, 4]}

    @property
    def y(self) -> np.ndarray:
        if not hasattr(self, "_y"):
            self._y = self._dec(self.y_full)
        return self._y

    @property
    def t_s(self) -> np.ndarray:
        if self.model.decimation == 1:
            return self._dec(self.t_full)
        return np.concatenate([self.t_full[a:b][self.model.drop_start_samples::self.model.decimation]
                               [:rb - ra] for (a, b), (ra, rb) in zip(self.full_runs, self.runs, strict=True)])


BASE = (("qdd", "mass_kg"), ("qd", "viscous_friction_n_s_per_m"), ("one", "offset_n"))
FREES = {"inertia_mismatch": "mass_kg", "viscous_mismatch": "viscous_friction_n_s_per_m",
         "current_sensor_offset": "offset_n"}


def _design(cols, model: LinearAxisModel, extra: dict[str, np.ndarray], free_extra: str | None = None):
    """Regressor matrix of the free parameters, and the known part to subtract from y."""
    names, mats = [], []
    known = np.zeros(len(cols["qd"]))
    if model.known_load_sin_n:
        known += model.known_load_sin_n * np.sin(cols["q"] + model.known_load_zero)
    for col, par in BASE:
        val = getattr(model, par)
        if val is None or par == free_extra:
            names.append(par)
            mats.append(cols[col])
        else:
            known += val * cols[col]
    for k, v in extra.items():
        names.append(k)
        mats.append(v)
    return names, np.column_stack(mats) if mats else np.zeros((len(known), 0)), known


NON_NEGATIVE = ("mass_kg", "viscous_friction_n_s_per_m", "coulomb_n")


def _ols(x, y, rows, names=()):
    """Least squares; mass, viscous friction and Coulomb friction are constrained to >= 0
    (a physically impossible fit is not reported: the bound holds instead and is flagged)."""
    theta, *_ = np.linalg.lstsq(x[rows], y[rows], rcond=None)
    neg = [k for k, n in enumerate(names) if n in NON_NEGATIVE and theta[k] < 0]
    if neg:
        lo = np.array([0.0 if n in NON_NEGATIVE else -np.inf for n in names])
        theta = lsq_linear(x[rows], y[rows], bounds=(lo, np.full(len(names), np.inf))).x
    r = y[rows] - x[rows] @ theta
    dof = max(len(rows) - x.shape[1], 1)
    cov = (r @ r / dof) * np.linalg.pinv(x[rows].T @ x[rows])
    return theta, np.sqrt(np.clip(np.diag(cov), 0, None))


class AxisCandidate:
    """One force-domain hypothesis: fitted on fit rows, predicts the input on any AxisData."""

    def __init__(self, name, grid, extra_fn, shift=0, q_fn=None, target_fn=None, free_extra=None):
        self.name, self.grid, self.extra_fn = name, grid, extra_fn
        self.shift_fn = shift if callable(shift) else (lambda g: shift)
        self.q_fn, self.target_fn, self.free_extra = q_fn, target_fn, free_extra


def _candidates(fit: AxisData, nominal_pred: np.ndarray, model) -> dict[str, AxisCandidate]:
    vmax = float(np.max(np.abs(fit.columns()["qd"])))
    ymax = float(np.max(np.abs(fit.y)))
    return {
        "coulomb_friction": AxisCandidate("coulomb_friction", [None], lambda c, g, d: {"coulomb_n": c["sign"]}),
        "stribeck_friction": AxisCandidate(
            "stribeck_friction", list(np.geomspace(0.002, 0.5, 16) * vmax),
            lambda c, g, d: {"coulomb_n": c["sign"], "stribeck_extra_n": np.exp(-(c["qd"] / g) ** 2) * c["sign"]}),
        "viscous_mismatch": AxisCandidate("viscous_mismatch", [None], lambda c, g, d: {},
                                          free_extra="viscous_friction_n_s_per_m"),
        "inertia_mismatch": AxisCandidate("inertia_mismatch", [None], lambda c, g, d: {}, free_extra="mass_kg"),
        "current_sensor_offset": AxisCandidate("current_sensor_offset", [None], lambda c, g, d: {},
                                               free_extra="offset_n"),
        "input_deadzone": AxisCandidate("input_deadzone", [None],
                                        lambda c, g, d: {"deadzone_n": np.sign(d.nominal_pred)}),
        "input_saturation": AxisCandidate("input_saturation", list(np.linspace(0.7, 1.0, 13) * ymax),
                                          lambda c, g, d: {}, target_fn=lambda y, g: np.clip(y, -g, g)),
        "input_delay": AxisCandidate("input_delay", list(range(0, 11)), lambda c, g, d: {}, shift=lambda g: g),
        "backlash": AxisCandidate("backlash", list(np.geomspace(1e-6, 1e-2, 13) * max(np.ptp(fit.q_f), 1e-12)),
                                  lambda c, g, d: {}, q_fn=lambda d, g: d.per_run(lambda x: play(x, g), d.q_f)),
        "encoder_quantization": AxisCandidate("encoder_quantization", [None], lambda c, g, d: {}),
        "cogging_torque": AxisCandidate(
            "cogging_torque", list(np.geomspace(1e-3, 0.3, 40) * max(np.ptp(fit.q_f), 1e-12)),
            lambda c, g, d: {"cog_sin_n": np.sin(2 * np.pi * c["q"] / g), "cog_cos_n": np.cos(2 * np.pi * c["q"] / g)}),
    }


def _predict(cand: AxisCandidate, g, data: AxisData, model, theta, names, extra_base=None) -> np.ndarray:
    q = cand.q_fn(data, g) if cand.q_fn else None
    cols = data.columns(q, cand.shift_fn(g))
    extra = dict(extra_base(cols, data) if extra_base else {})
    extra.update(cand.extra_fn(cols, g, data))
    _, x, known = _design(cols, model, extra, cand.free_extra)
    return known + x @ theta


def _fit(cand, data: AxisData, rows, model, extra_base=None):
    best = None
    for g in cand.grid:
        q = cand.q_fn(data, g) if cand.q_fn else None
        cols = data.columns(q, cand.shift_fn(g))
        extra = dict(extra_base(cols, data) if extra_base else {})
        extra.update(cand.extra_fn(cols, g, data))
        names, x, known = _design(cols, model, extra, cand.free_extra)
        target = cand.target_fn(data.y, g) if cand.target_fn else data.y
        theta, std = _ols(x, target - known, rows, names)
        err = float(np.linalg.norm(data.y[rows] - (known + x @ theta)[rows]))
        if best is None or err < best[0]:
            best = (err, g, theta, std, names)
    return best


def rel_err(y, yhat, rows) -> float:
    return float(100 * np.linalg.norm(y[rows] - yhat[rows]) / np.linalg.norm(y[rows]))


def _params(cand, g, theta, std, names, data) -> tuple[dict, dict]:
    p = {n: float(v) for n, v in zip(names, theta, strict=True)}
    u = {n: float(s) for n, s in zip(names, std, strict=True)}
    if g is not None:
        key = {"stribeck_friction": "stribeck_velocity_m_s", "input_saturation": "limit_n",
               "input_delay": "delay_s", "backlash": "width_m", "cogging_torque": "period_m"}[cand.name]
        p[key] = float(g * data.dt_s) if cand.name == "input_delay" else float(g)
    if cand.name == "stribeck_friction":
        p["static_n"] = p["coulomb_n"] + p.pop("stribeck_extra_n")
        u["static_n"] = float(np.hypot(u.pop("stribeck_extra_n"), u["coulomb_n"]))
    if cand.name == "cogging_torque":
        p["amplitude_n"] = float(np.hypot(p.pop("cog_sin_n"), p.pop("cog_cos_n")))
        u.pop("cog_sin_n"), u.pop("cog_cos_n")
    if cand.name == "encoder_quantization":
        d = np.abs(np.diff(data.q_raw))
        d = d[d > 0]
        qmin = float(np.min(d)) if d.size else 0.0
        on = float(np.mean(np.abs(d / qmin - np.round(d / qmin)) < 0.01)) if qmin > 0 else 0.0
        p["quantum_m"] = qmin if on > 0.95 else 0.0
    return p, u


def _block_t(y, pa, pb, rows, block: int = 50) -> float:
    """Paired t over blocks of held-out rows of (SSE with a) - (SSE with b)."""
    ea, eb = (y[rows] - pa[rows]) ** 2, (y[rows] - pb[rows]) ** 2
    n = len(rows) // block
    if n < 3:
        return 0.0
    d = (ea[:n * block] - eb[:n * block]).reshape(n, block).sum(axis=1)
    sd = float(np.std(d, ddof=1))
    return float(np.mean(d) / sd * np.sqrt(n)) if sd > 0 else 0.0


def _test(y, pred, p0, rows) -> dict:
    if not len(rows):
        return {}
    e1, e0 = rel_err(y, pred, rows), rel_err(y, p0, rows)
    return {"error_after_test": e1, "shrink_test": 1 - e1 / e0}


def diagnose_axis(log, model: LinearAxisModel, validate=None, *, block_s: float = 2.0, nested: bool = True,
                  progress: Callable[[str], None] = lambda s: None) -> tuple[dict, dict]:
    filter_note = {}
    if model.position_filter_hz is None:
        progress("diagnose: choosing the position filter cutoff")
        hz, filter_note = choose_filter_hz(log, model, block_s)
        model = model.model_copy(update={"position_filter_hz": hz})
    require_motion(log, model)
    fit_d = AxisData(log, model)
    score_d = AxisData(validate, model) if validate is not None else fit_d
    n_fit = len(fit_d.y)
    test_ranges: list[tuple[int, int]] = []
    if validate is not None:
        fit_ranges, score_ranges = fit_d.runs, score_d.runs
        split = dict(kind="validation_log", block_s=None, score_source="validation_log")
    else:
        n_lab = len(NESTED_PATTERN) if nested else 2
        block = max(min(int(round(block_s / (fit_d.dt_s * model.decimation))), n_fit // n_lab), 20)
        blocks = run_blocks(fit_d.runs, block, NESTED_PATTERN if nested else ("fit", "score"))
        fit_ranges, score_ranges = blocks["fit"], blocks["choice" if nested else "score"]
        test_ranges = blocks.get("test", [])
        split = dict(kind="nested_blocks" if nested else "alternating_blocks",
                     block_s=block * fit_d.dt_s * model.decimation, score_source="log")
    fit_rows, score_rows, test_rows = indices(fit_ranges), indices(score_ranges), indices(test_ranges)
    n_still = 0
    if model.exclude_standstill:
        mv_fit, mv_score = moving_rows(fit_d), moving_rows(score_d)
        if np.mean(mv_fit) < 0.05:
            raise ValueError(f"{log.source}: the position hardly moves ({100 * np.mean(mv_fit):.1f} % of the rows "
                             "move): a log without motion identifies nothing; excite the axis")
        n_still = int(np.count_nonzero(~mv_fit[fit_rows]) + np.count_nonzero(~mv_score[score_rows]))
        fit_rows = fit_rows[mv_fit[fit_rows]]
        score_rows, test_rows = score_rows[mv_score[score_rows]], test_rows[mv_score[test_rows]]
    split_model = HeldOutSplit(fit_ranges=fit_ranges, score_ranges=score_ranges, test_ranges=test_ranges,
                               n_fit=len(fit_rows), n_score=len(score_rows), n_test=len(test_rows),
                               runs=fit_d.runs, **split)
    nominal = AxisCandidate("nominal", [None], lambda c, g, d: {})
    _, _, th0, _, names0 = _fit(nominal, fit_d, fit_rows, model)
    for d in {id(fit_d): fit_d, id(score_d): score_d}.values():
        d.nominal_pred = _predict(nominal, None, d, model, th0, names0)
    y = score_d.y
    p0 = score_d.nominal_pred
    e0 = rel_err(y, p0, score_rows)
    e0_fit = rel_err(fit_d.y, fit_d.nominal_pred, fit_rows)
    cols = score_d.columns()
    scale = float(np.sqrt(np.mean(y[score_rows] ** 2)))
    masks = G.regime_masks(cols["qd"], y, cols["qdd"], score_d.dt_s * model.decimation)
    masks.update(G.position_masks(cols["q"]))
    r0 = 100 * (y - p0) / scale
    reg0 = G.regime_errors(r0[score_rows], score_rows, masks)
    cands = _candidates(fit_d, fit_d.nominal_pred, model)
    results, preds, fits, deltas = [], {}, {}, {}
    for name in CATALOG:
        progress(f"diagnose: fitting {name}")
        cand = cands[name]
        err_fit, g, theta, std, names = _fit(cand, fit_d, fit_rows, model)
        pred = _predict(cand, g, score_d, model, theta, names)
        preds[name], fits[name] = pred, (g, theta, names, err_fit)
        e1 = rel_err(y, pred, score_rows)
        r1 = 100 * (y - pred) / scale
        deltas[name] = (r0 - r1)[score_rows]
        tf = _test(y, pred, p0, test_rows)
        params, unc = _params(cand, g, theta, std, names, fit_d)
        note = ""
        if cand.free_extra and getattr(model, cand.free_extra) is None:
            note = f"{cand.free_extra} is fitted in the nominal model already"
        if name == "encoder_quantization":
            note = "position grid detected; the filtered derivatives do not depend on it"
        at_zero = [n for n, v in params.items() if n in NON_NEGATIVE and v == 0.0]
        if at_zero:
            note = (note + "; " if note else "") + f"{', '.join(at_zero)} held at 0 (the free fit was negative)"
        results.append(EffectResult(name=name, params=params, uncertainty=unc, error_before=e0, error_after=e1,
                                    shrink=1 - e1 / e0, per_signal={"force": (e0, e1)},
                                    per_regime={k: (reg0[k], v) for k, v in
                                                G.regime_errors(r1[score_rows], score_rows, masks).items()
                                                if k in reg0}, note=note, **tf))
    ranked = rank(results)
    first = ranked[0].name
    pairs, pair_pred = [], {}
    fc = cands[first]
    if fc.q_fn is None and fc.shift_fn(0) == 0 and fc.target_fn is None and fc.free_extra is None:
        g1 = fits[first][0]

        def base(c, d, fc=fc, g1=g1):
            return fc.extra_fn(c, g1, d)

        for name in CATALOG:
            if name == first:
                continue
            cand = cands[name]
            err_fit, g, theta, std, names = _fit(cand, fit_d, fit_rows, model, extra_base=base)
            pred = _predict(cand, g, score_d, model, theta, names, extra_base=base)
            pair_pred[(first, name)] = pred
            e1 = rel_err(y, pred, score_rows)
            pars = _params(cand, g, theta, std, names, fit_d)[0]
            pairs.append(PairResult(names=(first, name), params={first: ranked[0].params, name: pars},
                                    error_before=e0, error_after=e1, shrink=1 - e1 / e0,
                                    significance=_block_t(y, preds[first], pred, score_rows),
                                    **_test(y, pred, p0, test_rows)))
    pairs.sort(key=lambda p: p.error_after)
    pairs = pairs[:3]
    t_first = _block_t(y, p0, preds[first], score_rows)
    found, explained, shrink = verdict(ranked, pairs, significance=t_first)
    warnings, advice = alike_warnings(deltas, ranked)
    warnings = list(log.warnings) + (list(validate.warnings) if validate is not None else []) + warnings
    fin = pair_pred[tuple(found)] if len(found) == 2 else (preds[found[0]] if found else p0)
    shrink_test = _test(y, fin, p0, test_rows).get("shrink_test", shrink)
    r_fin = 100 * (y - fin) / scale
    signal = G.signal_gap(r0[score_rows], score_rows, len(y), score_d.dt_s * model.decimation, masks, y,
                          short_error=e0)
    worst = G.worst_regimes({"force": signal})
    summary = (f"nominal linear model: relative force error {e0:.3g} % held out ({e0_fit:.3g} % on the fit rows); "
               f"worst regimes: {', '.join(worst) if worst else 'none stands out'}")
    unexplained = ""
    if not explained:
        rr = G.regime_errors(r_fin[score_rows], score_rows, masks)
        ef = rel_err(y, fin, score_rows)
        hot = [f"{k} ({v / ef:.2f}x)" for k, v in sorted(rr.items(), key=lambda kv: -kv[1]) if v > 1.2 * ef]
        what = "nothing in the catalog explains it" if not found else f"{' + '.join(found)} explains only part of it"
        unexplained = (f"{what} (best held-out shrink {ranked[0].shrink:.2f}, t = {t_first:.1f}); the remaining "
                       f"error lies in: {', '.join(hot) if hot else 'all regimes alike (noise-like)'}")
    coul = next(e for e in results if e.name == "coulomb_friction")
    coul_fit = float(100 * fits["coulomb_friction"][3] / np.linalg.norm(fit_d.y[fit_rows]))
    reference = {"position_filter_hz": float(model.position_filter_hz), "standstill_rows_excluded": float(n_still),
                 **{f"filter_choice_error_percent_at_{k}_hz": v for k, v in filter_note.items()},
                 "nominal_fit_error_percent": e0_fit, "nominal_held_out_error_percent": e0,
                 "coulomb_fit_error_percent": coul_fit, "coulomb_held_out_error_percent": coul.error_after}
    report = dict(metric=METRIC, metric_description=(
        "100 ||y - y_hat|| / ||y|| of the input force predicted by the inverse dynamic model (IDIM-LS, "
        f"{model.position_filter_hz:g} Hz zero-phase Butterworth, decimation {model.decimation}), on held-out rows"),
        model_kind="linear_axis", split=split_model,
        gap=GapReport(signals={"force": signal}, worst_regimes=worst, summary=summary), effects=ranked,
        pairs=pairs, found=found, explained=explained, unexplained=unexplained, warnings=warnings,
        advice=advice, reference=reference, shrink_test=shrink_test, significance=t_first,
        quantization=quantization_evidence(fit_d.q_raw, log.run_ranges, unit="position unit"))
    plot_data = dict(kind="linear_axis", t_s=score_d.t_s[score_rows], speed=cols["qd"][score_rows], idx=score_rows,
                     before={"force": r0[score_rows]}, after={"force": r_fin[score_rows]}, found=found,
                     scales={"force": scale / 100}, measured={"force": y[score_rows]})
    return report, plot_data
