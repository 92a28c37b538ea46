"""Diagnosis of a ``dc_motor_gear`` log: gap of the nominal model, per-effect fits ranked on
held-out segments, pairs, warnings. Returns the report and the arrays the plots need."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from api_schema.diagnosis import DcMotorGearModel, EffectResult, GapReport, HeldOutSplit, PairResult
from sim.effects import CATALOG

from . import gap as G
from .cogging import crawl_speed_rad_s, slow_share
from .detent import detent_evidence, law_beside_detent
from .motor import Predictor, combined_error, drive_from_model
from .motor_data import MotorData, scored_indices, segment_starts, smooth_speed
from .motor_fit import DRIVE_KEYS, EffectFitter, Fit, refit_drive, top_motor_speed_rad_s
from .offset import offset_evidence
from .quant import quantization_evidence, sparse_reading_note
from .ranking import (
    COGGING_PERIODS,
    DRIVE_LIKE,
    FRICTION_LAWS,
    OWN_TERM,
    PAIR_GAIN,
    SIGN_GAIN,
    SINGLE_T,
    absorbed_pairs,
    alike_warnings,
    excitation_advice,
    immaterial,
    other_friction_law,
    pair_objection_warnings,
    preferred_pair,
    rank,
    second_effect_objection,
    size_z,
    verdict,
)
from .split import NESTED_PATTERN, run_blocks

METRIC = "short_horizon_nrmse"
METRIC_DESCRIPTION = (
    "sqrt((nrmse_theta^2 + nrmse_current^2)/2) of {h}-sample ({hs:g} s) predictions re-initialised from "
    "the log ({w}-sample warm-up on measured voltage); theta normalised by its RMS motion within a horizon "
    "(at least 6 reading steps: motor.THETA_SCALE_STEPS), current by its RMS; on held-out data")


def _require_motion(theta: np.ndarray, runs, source: str) -> None:
    moved = max(float(np.ptp(theta[a:b])) for a, b in runs)
    steps = np.abs(np.diff(theta))
    if moved <= 0 or np.count_nonzero(steps) < 10:
        raise ValueError(f"{source}: the position does not move (range {moved:.3g}): a log without motion "
                         "identifies nothing; excite the drive (steps, ramps through zero speed)")


def _errs(pred: Predictor, effects, starts) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    rt, ri = pred.residuals(effects, starts)
    return (combined_error(rt, ri), float(np.sqrt(np.mean(rt**2))), float(np.sqrt(np.mean(ri**2))), rt, ri)


FOCUS_SHARE = 0.8
FOCUS_MIN = 6


def focused_log_ratios(res_a, res_b, horizon: int, focus: float | None = FOCUS_SHARE) -> np.ndarray:
    """Per held-out segment, log(SSE with a / SSE with b) (> 0 where b predicts better). The log
    ratio keeps a few segments with large errors (a reversal, a step) from swamping a consistent
    gain, which a t on the SSE differences would.

    ``focus``: only the segments where b's prediction differs from a's, those that hold this share
    of the squared prediction change sum((res_b - res_a)^2) (at least ``FOCUS_MIN``). An effect
    that acts in a few segments only (cogging where the motor crawls, play at reversals) changes
    nothing elsewhere, and there the log ratios are noise that drowns its gain; where it does act,
    a spurious effect is not consistently better. The selection reads the two models' predictions
    only, not which one is closer to the data."""
    sa = (res_a[0] ** 2 + res_a[1] ** 2).reshape(-1, horizon).sum(axis=1)
    sb = (res_b[0] ** 2 + res_b[1] ** 2).reshape(-1, horizon).sum(axis=1)
    eps = 1e-9 * max(float(np.mean(sa)), 1e-300)
    d = np.log((sa + eps) / (sb + eps))
    if focus is not None and len(d) > FOCUS_MIN:
        c = ((res_b[0] - res_a[0]) ** 2 + (res_b[1] - res_a[1]) ** 2).reshape(-1, horizon).sum(axis=1)
        order = np.argsort(-c)
        cum = np.cumsum(c[order])
        k = int(np.searchsorted(cum, focus * cum[-1])) + 1 if cum[-1] > 0 else len(d)
        d = d[order[:min(max(k, FOCUS_MIN), len(d))]]
    return d


def segment_t(res_a, res_b, horizon: int, focus: float | None = FOCUS_SHARE) -> float:
    """Paired t statistic over the held-out segments' log error ratios (``focused_log_ratios``):
    > 0 when b predicts better."""
    d = focused_log_ratios(res_a, res_b, horizon, focus)
    sd = float(np.std(d, ddof=1))
    return float(np.mean(d) / sd * np.sqrt(len(d))) if sd > 0 else 0.0


def every_segment_better(res_a, res_b, horizon: int) -> bool:
    """Whether b predicts better in every one of the (at least ``FOCUS_MIN``) focused segments: a
    sign test (one-sided p <= 2^-6 for six), which, unlike the t, a spread of large and small gains
    does not weaken (eleventh session: bench 1210/4, an input delay that removes 88 % of the refitted
    nominal model's error, log ratios 7.5, 4.0, 0.85, 0.61, 0.47, 0.18: t = 1.9)."""
    d = focused_log_ratios(res_a, res_b, horizon)
    return len(d) >= FOCUS_MIN and bool(np.all(d > 0))


def _regime_pairs(before: dict[str, float], after: dict[str, float]) -> dict[str, tuple[float, float]]:
    return {k: (before[k], after[k]) for k in before if k in after}


def _combined_regimes(rt, ri, idx, masks) -> dict[str, float]:
    r = np.sqrt(0.5 * (rt**2 + ri**2))
    return G.regime_errors(r, idx, masks)


def _test_fields(pred, effects, starts, e0) -> dict:
    if starts is None or not len(starts):
        return {}
    e1 = _errs(pred, effects, starts)[0]
    return {"error_after_test": e1, "shrink_test": 1 - e1 / e0}


N_REFINE = 4
N_FREE_DRIVE = {"encoder_quantization": 0}
CONTAINS = frozenset(FRICTION_LAWS)  # a Stribeck curve contains a Coulomb level


def _use(pred, fit) -> None:
    """Score with the drive refitted beside this fit's effects."""
    if fit.drive is not None:
        pred.drive = fit.drive


def _joint_fit(key, fits, fitter, score_pred, score_starts, base_drive, pair_res, pair_fx, pair_drive) -> None:
    """The joint fit of the pair ``key`` with the drive, unless the pair search has it already."""
    if key in pair_res or not (fits[key[0]].effects and fits[key[1]].effects):
        return
    fit = fitter.fit_pair(fits[key[0]], fits[key[1]])
    _use(score_pred, fit)
    pair_res[key] = _errs(score_pred, fit.effects, score_starts)[3:]
    pair_fx[key], pair_drive[key] = fit.effects, fit.drive
    score_pred.drive = base_drive


def _friction_beside_detent(found, fits, fitter, score_pred, score_starts, base_drive, after_res, pair_res,
                            pair_fx, pair_drive, warnings) -> list[str]:
    """With a detent torque established from the torque balance, a friction law the predictor chose
    as the lead must add beyond it: a detent that holds the motor and lets it go at its peak looks
    like breakaway friction to a short-horizon prediction (fifth session: cogging and Stribeck traded
    case by case). The lead is kept when, beside the cogging fit, it passes the second effect's test
    (t >= SINGLE_T over the segments it changes and a further PAIR_GAIN of the choice-block error);
    else it is dropped with a warning (sixth session: fresh 621/3 and 631/14, cogging alone reported
    as Stribeck + cogging)."""
    lead = found[0] if found else ""
    if lead not in FRICTION_LAWS or not (fits[lead].effects and fits["cogging_torque"].effects):
        return found
    key = (lead, "cogging_torque")
    _joint_fit(key, fits, fitter, score_pred, score_starts, base_drive, pair_res, pair_fx, pair_drive)
    cog = after_res["cogging_torque"]
    t = segment_t(cog, pair_res[key], score_pred.horizon)
    gain = 1.0 - combined_error(*pair_res[key]) / max(combined_error(*cog), 1e-300)
    if t >= SINGLE_T and gain >= PAIR_GAIN:
        return found
    warnings.append(f"{lead} dropped: beside the detent torque read off the torque balance it adds a further "
                    f"{100 * gain:.0f} % of the choice-block error with t = {t:.1f} (needs {100 * PAIR_GAIN:.0f} % "
                    f"and t >= {SINGLE_T:g}); a detent that holds the motor looks like breakaway friction")
    return [f for f in found if f != lead]


def _pair_named(pairs: list[PairResult], names: tuple[str, ...]) -> PairResult | None:
    """The fitted pair of these names, in this order (lead, second), or None."""
    return next((p for p in pairs if tuple(p.names) == tuple(names)), None)


def _replaced_law_beside_lead(found: list[str], replaced: bool, pairs: list[PairResult], objections: dict,
                              warnings: list[str]) -> list[str]:
    """A Coulomb level that the detent's friction-law veto (``law_beside_detent``) put in the place of a
    Stribeck curve the predictions chose as the *second* effect, beside a lead that is not a friction
    law, is kept only when that pair holds on its own: (lead, coulomb_friction) fitted jointly, not
    objected, with t >= SINGLE_T over the choice segments it changes. Otherwise neither law is
    supported — the torque balance shows no breakaway beside the detent, the predictions no level —
    and the friction is dropped with a warning: the curve was a stand-in for the detent's catch
    (fifteenth session, run CG: bench 2402/14 and 2411/8, a delay + cogging answered delay +
    Coulomb + cogging; the Stribeck stand-ins had kinetic levels of 1e-6 N m and less, the Coulomb
    pairs t = -5.8 and -2.6). A friction lead is judged by ``_friction_beside_detent``."""
    if not replaced or len(found) < 2 or found[0] in FRICTION_LAWS or "coulomb_friction" not in found[1:]:
        return found
    key = (found[0], "coulomb_friction")
    pair = _pair_named(pairs, key)
    if pair is not None and key not in objections and pair.significance >= SINGLE_T:
        return found
    t = "not fitted" if pair is None else f"t = {pair.significance:.1f}" + (" (objected)" if key in objections else "")
    warnings.append(f"coulomb_friction dropped: put in place of a Stribeck curve beside the detent torque, the pair "
                    f"{found[0]} + coulomb_friction does not hold on its own ({t}, needs >= {SINGLE_T:g}); the curve "
                    "was a stand-in for the detent's catch")
    return [f for f in found if f != "coulomb_friction"]


def _falling_friction_pair(first: str, leads: list[str], seconds: list[Fit], fits, fitter: EffectFitter, base_drive,
                           n_pairs: int, progress) -> list[tuple[Fit, str]]:
    """A Coulomb level beside a viscous *decrease* as the pair that competes with a Stribeck lead.

    Both describe a friction torque that falls with speed: thesis eq 4.16's decay
    (F_s - F_c) exp(-(w / w_s)^2) with a Stribeck velocity w_s near the log's top speed falls about
    linearly over the whole speed range, as a viscous coefficient below the model file's does
    beside a Coulomb level. Forward selection from the Stribeck lead never tries a viscous error
    on top of the Coulomb law (the curve has taken its slope already), so the pair of the other
    reading is fitted here, and competes on the choice blocks as every pair does (issue 12,
    fourteenth session: run CE's bench 2031/17, 2052/3 and gear 2142/3, Coulomb + a viscous
    factor 0.48-0.50 reported as a Stribeck curve; found with factors near 0.7). Returns
    (second-effect fit, lead) to add to the pair search; empty when it has the pair already."""
    if first != "stribeck_friction" or "coulomb_friction" not in leads or n_pairs <= 1 \
            or not fits["coulomb_friction"].effects or any(f.names[0] == "viscous_mismatch" for f in seconds):
        return []
    progress("diagnose: fitting viscous_mismatch on top of coulomb_friction")
    fitter.drive0 = fits["coulomb_friction"].drive or base_drive
    alt = fitter.fit_single("viscous_mismatch", base=fits["coulomb_friction"].effects)
    fitter.drive0 = base_drive
    return [(alt, "coulomb_friction")] if alt.effects else []


# the shape of a real breakaway (fourteenth session): a Stribeck velocity at most this share of the log's top
# motor speed and a static level at least this many times the Coulomb level. The twelfth session's runs CA-CC:
# Stribeck fits standing in for a Coulomb level had 0.27-1.0 of the top speed and 1.0-1.3 times the level, true
# breakaways found 0.004-0.077; the catalog's curves are 2.0-5.0 times their level
HUMP_VELOCITY_SHARE = 0.1
HUMP_STATIC_RATIO = 1.5


def hump_shape(params: dict, w_top_rad_s: float) -> bool:
    """Whether a fitted Stribeck curve (thesis eq 4.16) has a breakaway's shape: static >= HUMP_STATIC_RATIO x
    Coulomb, Stribeck velocity <= HUMP_VELOCITY_SHARE x the top motor speed."""
    c, st, v = (params.get(k) for k in ("coulomb_nm", "static_nm", "stribeck_velocity_rad_s"))
    if not all(isinstance(x, float) for x in (c, st, v)) or c <= 0:
        return False
    return st >= HUMP_STATIC_RATIO * c and v <= HUMP_VELOCITY_SHARE * w_top_rad_s


def _breakaway_by_shape(found: list[str], shrink: float, ranked: list[EffectResult], pairs: list[PairResult],
                        objections, w_top_rad_s: float) -> tuple[list[str], float, str]:
    """A Coulomb level in the verdict's answer gives way to the Stribeck curve in its place when that model
    predicts better on the choice blocks (beside the same second effect, itself not objected, with t >=
    SINGLE_T) and its curve has a breakaway's shape (``hump_shape``). The verdict's parsimony penalty
    (2 % of the error per free parameter) charges the curve two parameters more than the level: in run
    CF a true curve beside a coarse encoder (bench 2200/3) was fitted at its true levels and velocity
    (Coulomb 5.02e-5 vs 5.00e-5 N m, static 1.40e-4 vs 1.40e-4, 40 vs 29 rad/s) and predicted 2.7 %
    better than the Coulomb pair, which the penalty chose. A level that a curve merely stands in for
    has no such shape. Returns (found, shrink, warning or "")."""
    if "coulomb_friction" not in found[:2]:
        return found, shrink, ""
    head = found[:2]
    alt = tuple("stribeck_friction" if n == "coulomb_friction" else n for n in head)
    if len(head) == 1:
        now = next((e for e in ranked if e.name == "coulomb_friction"), None)
        cand = next((e for e in ranked if e.name == "stribeck_friction"), None)
        params = cand.params if cand is not None else {}
        ok = cand is not None
    else:
        now = _pair_named(pairs, tuple(head))
        cand = _pair_named(pairs, alt) if alt not in (objections or {}) else None
        params = cand.params.get("stribeck_friction", {}) if cand is not None else {}
        ok = cand is not None and cand.significance >= SINGLE_T
    if not (ok and now is not None and cand.error_after < now.error_after and hump_shape(params, w_top_rad_s)):
        return found, shrink, ""
    note = (f"coulomb_friction replaced by stribeck_friction: the curve predicts better (held-out error "
            f"{cand.error_after:.4g} against {now.error_after:.4g}) and has a breakaway's shape "
            f"({_curve_figures(params, w_top_rad_s)})")
    return [*alt, *found[2:]], cand.shrink, note


def _curve_figures(params: dict, w_top_rad_s: float) -> str:
    """A fitted Stribeck curve's shape in words: static against the Coulomb level, velocity against the top speed."""
    c, st, v = params["coulomb_nm"], params.get("static_nm", float("nan")), params["stribeck_velocity_rad_s"]
    return (f"static {st:.3g} N m = {st / c:.2f} x the Coulomb level, Stribeck velocity {v:.3g} rad/s = "
            f"{v / w_top_rad_s:.3f} of the top motor speed")


# how much worse than the curve the level may predict and still take its place (fifteenth session, on the
# friction + play cases of runs CD-CH: Coulomb pair / Stribeck pair held-out error 1.08-1.22 where the truth was a
# Coulomb level, 1.58-8.3 where it was a Stribeck curve)
LEVEL_ERROR_RATIO = 1.3
# a Stribeck velocity above this share of the top motor speed is no breakaway: the curve falls across the
# speed range (sixteenth session; the stand-in curves beside a play of bench 2220/14, 2400/14, 2421/11 and gear
# 2711/17 at 0.53-0.77 of the top speed, the three true curves the fifteenth session's form replaced at 0.11-0.145)
LEVEL_VELOCITY_SHARE = 0.3


def spans_speed_range(params: dict, w_top_rad_s: float) -> bool:
    """Whether a fitted Stribeck curve (thesis eq 4.16) is no breakaway but a level with a slope: a positive
    Coulomb level and a Stribeck velocity above LEVEL_VELOCITY_SHARE x the top motor speed."""
    c, v = params.get("coulomb_nm"), params.get("stribeck_velocity_rad_s")
    return isinstance(c, float) and isinstance(v, float) and c > 0 and v > LEVEL_VELOCITY_SHARE * w_top_rad_s


def _level_pair_holding(pairs: list[PairResult], names: tuple[str, ...], objections,
                        curve_error: float) -> PairResult | None:
    """The fitted pair of these names when it holds on its own in a curve's place: not objected, t >=
    SINGLE_T, its held-out error at most LEVEL_ERROR_RATIO x the curve's; None otherwise."""
    cand = _pair_named(pairs, names)
    if cand is None or tuple(names) in (objections or {}) or cand.significance < SINGLE_T \
            or cand.error_after > LEVEL_ERROR_RATIO * curve_error:
        return None
    return cand


def _level_without_breakaway(found: list[str], shrink: float, pairs: list[PairResult], objections,
                             w_top_rad_s: float) -> tuple[list[str], float, str]:
    """The other way of ``_breakaway_by_shape``, for a pair: a Stribeck curve in the verdict's pair whose
    fitted shape is no breakaway (a positive Coulomb level and a Stribeck velocity above
    LEVEL_VELOCITY_SHARE x the top motor speed: a friction that falls across the whole speed range, a
    Coulomb level with a slope) gives way to the Coulomb level beside the same second effect, when that
    pair holds on its own (fitted, not objected, t >= SINGLE_T) and predicts at most LEVEL_ERROR_RATIO x
    the curve's held-out error. The curve's two parameters more always predict a little better; beside a
    play they took up a slope a true Coulomb level does not have (fifteenth session: Coulomb + play answered
    Stribeck + play in bench 2220/14 of run CF, 2400/14 and 2421/11 of run CG, 2601/17 of run CH, the curves
    at static 1.05-2.8 x the level and 550-1180 rad/s, 7-18 % better than the level; the true curves beside a
    play of runs CD-CG at 10-107 rad/s, static 1.9-4.3 x, 37-88 % better). The fifteenth session's form
    (static < HUMP_STATIC_RATIO x the level *or* velocity > HUMP_VELOCITY_SHARE x top: the negation of
    ``hump_shape``) also fired on three true curves beside a saturation, at 0.11-0.145 of the top speed
    and 2.5-2.9 x the level (bench 2022/14, 2031/12, gear 2100/15): the velocity alone, with its own bar,
    is the sixteenth session's. Returns (found, shrink, warning or "")."""
    head = tuple(found[:2])
    if len(head) < 2 or "stribeck_friction" not in head:
        return found, shrink, ""
    now = _pair_named(pairs, head)
    params = now.params.get("stribeck_friction", {}) if now is not None else {}
    if not spans_speed_range(params, w_top_rad_s):
        return found, shrink, ""
    alt = tuple("coulomb_friction" if n == "stribeck_friction" else n for n in head)
    cand = _level_pair_holding(pairs, alt, objections, now.error_after)
    if cand is None:
        return found, shrink, ""
    other = alt[1] if alt[0] == "coulomb_friction" else alt[0]
    note = (f"stribeck_friction replaced by coulomb_friction: the fitted curve has no breakaway's shape "
            f"({_curve_figures(params, w_top_rad_s)}, above {LEVEL_VELOCITY_SHARE:g}), and the Coulomb level beside "
            f"{other} holds on its own (t = {cand.significance:.1f}; held-out error {cand.error_after:.4g} against "
            f"the curve's {now.error_after:.4g})")
    return [*alt, *found[2:]], cand.shrink, note


def _level_and_slope(found: list[str], shrink: float, ranked: list[EffectResult], pairs: list[PairResult],
                     objections, w_top_rad_s: float) -> tuple[list[str], float, str]:
    """``_level_without_breakaway`` for a single answer: a Stribeck curve found alone whose fitted velocity
    spans the speed range (a positive Coulomb level, velocity above LEVEL_VELOCITY_SHARE x the top motor
    speed) is a level with a falling slope over the log's speeds, i.e. a Coulomb level beside a viscous
    friction lower than the model's. That pair takes the curve's place when it holds on its own (fitted,
    not objected, t >= SINGLE_T, its viscous scale below 1: the slope falls as the curve's does) and
    predicts at most LEVEL_ERROR_RATIO x the curve's held-out error (seventeenth session: bench 3020/1 of
    run CJ and gear 3302/37 of run CK, Coulomb + a viscous scale 0.67 / 0.64 answered as a curve alone at
    0.70 of the top speed, static 1.13 / 1.74 x the level, whose error was 8 % / 3 % above the pair's).
    Returns (found, shrink, warning or "")."""
    if found != ["stribeck_friction"]:
        return found, shrink, ""
    curve = next((e for e in ranked if e.name == "stribeck_friction"), None)
    params = curve.params if curve is not None else {}
    if not spans_speed_range(params, w_top_rad_s):
        return found, shrink, ""
    # the Coulomb law leads this pair (_falling_friction_pair, or forward selection from the Coulomb lead)
    cand = _level_pair_holding(pairs, ("coulomb_friction", "viscous_mismatch"), objections, curve.error_after)
    scale = cand.params.get("viscous_mismatch", {}).get("scale") if cand is not None else None
    if not isinstance(scale, float) or scale >= 1.0:
        return found, shrink, ""
    note = (f"stribeck_friction replaced by coulomb_friction + viscous_mismatch: the curve found alone has no "
            f"breakaway's shape ({_curve_figures(params, w_top_rad_s)}, above {LEVEL_VELOCITY_SHARE:g}): a level "
            f"with a falling slope, and the Coulomb level beside a viscous scale {scale:.3f} holds on its own "
            f"(t = {cand.significance:.1f}; held-out error {cand.error_after:.4g} against the curve's "
            f"{curve.error_after:.4g})")
    return list(cand.names), cand.shrink, note


# the crossed test of a near-miss pair (thirteenth session): tried when the pair verdict would take
# fails only its second effect's t, which lies at least this high (two choice blocks of 1 s hold few
# reversals: run CD's plays beside another effect had t 1.15-1.94 with the play fitted near its width)
CROSS_FROM_T = 1.0


def _cross_near_miss(pairs: list[PairResult], objections, leads, best_error: float, fitter: EffectFitter,
                     score_pred: Predictor, score_starts, base_drive, progress) -> tuple[tuple[str, str], str] | None:
    """The pair ``verdict`` would prefer, when its second effect's t lies in [CROSS_FROM_T, SINGLE_T) and
    it removes a further PAIR_GAIN: its lead and the pair are fitted afresh on the choice blocks (every
    grid searched again; from the fit blocks only the drive refitted before any effect) and scored on
    the fit blocks. When that
    reverse t reaches SINGLE_T too, the pair's significance becomes the two directions' t summed / sqrt 2
    (the pair in ``pairs`` is replaced; ``significance_reverse`` says so). Under no second effect the two
    directions' fits are independent, and both clear the bar with a chance of ~0.14 x 0.023. Returns
    (the pair's names, a warning) when it changed a pair, else None."""
    bp = preferred_pair(pairs, objections)
    if bp is None:
        return None
    lead, b = bp.names
    if not (CROSS_FROM_T <= bp.significance < SINGLE_T and lead in leads
            and bp.error_after < (1.0 - PAIR_GAIN) * best_error):
        return None
    progress(f"diagnose: crossed test of {lead} + {b} (fitted on the choice blocks)")
    fit_pred = fitter.pred
    keep = fit_pred.drive
    try:
        t_rev = _reverse_t(lead, b, fitter, score_pred, score_starts, base_drive)
    finally:
        fit_pred.drive = keep
        score_pred.drive = base_drive
    if t_rev is None or t_rev < SINGLE_T:
        return None
    t_cross = (bp.significance + t_rev) / np.sqrt(2.0)
    pairs[pairs.index(bp)] = bp.model_copy(update={"significance": t_cross, "significance_reverse": t_rev})
    return (lead, b), (f"{b} beside {lead} found by the crossed test: on the choice blocks its t = "
                       f"{bp.significance:.2f} is below {SINGLE_T:g}; fitted afresh on the choice blocks and scored "
                       f"on the fit blocks it has t = {t_rev:.2f}, together {t_cross:.2f} (each direction's model "
                       "fitted on blocks the other scores)")


def _reverse_t(lead: str, b: str, fitter: EffectFitter, score_pred: Predictor, score_starts, base_drive):
    """t of ``b`` beside ``lead`` in the other direction: both models fitted on the choice blocks (grids
    searched afresh, the drive refitted beside the lead as in the forward fits), scored on ``fitter``'s
    fit segments. None when either fit finds nothing. Leaves the predictors' drives changed."""
    back = EffectFitter(score_pred, score_starts, tolerance=fitter.tolerance, drive_keys=fitter.drive_keys)
    back.drive0 = base_drive
    one = back.fit_single(lead)
    if not one.effects:
        return None
    if back.drive_keys and N_FREE_DRIVE.get(lead, 1):
        one = min((one, back.refine((one,))), key=lambda f: f.fit_error)
    back.drive0 = one.drive or base_drive
    sec = back.fit_single(b, base=one.effects)
    if not sec.effects:
        return None
    both = back.fit_pair(one, sec)
    fitter.pred.drive = one.drive or base_drive
    r_one = fitter.pred.residuals(one.effects, fitter.starts)
    fitter.pred.drive = both.drive or base_drive
    r_both = fitter.pred.residuals(both.effects, fitter.starts)
    return segment_t(r_one, r_both, fitter.pred.horizon)


def diagnose_motor(log, model: DcMotorGearModel, validate=None, *, horizon: int = 50, warmup: int = 25,
                   block_s: float = 2.0, n_pairs: int = 4, nested: bool = True, speed_only: bool = False,
                   progress: Callable[[str], None] = lambda s: None) -> tuple[dict, dict]:
    drive = drive_from_model(model)
    data = MotorData.from_log(log)
    _require_motion(data.theta_rad, data.run_ranges, log.source)
    fit_pred = Predictor(data, drive, horizon=horizon, warmup=warmup)
    fit_pred.speed_only = speed_only
    not_identified = []
    keys = DRIVE_KEYS
    if not data.has_current:
        keys = tuple(k for k in DRIVE_KEYS if k != "resistance_ohm")
        not_identified += ["current_sensor_offset: needs current_a (the log has no current)",
                           "resistance_ohm apart from the torque constant: needs current_a (without it only "
                           "K_T/R and the total damping K_T K_e/R + b act on the motion; R is kept as given)"]
    if speed_only:
        not_identified += ["encoder_quantization: the log has a speed column, no position readings to read an "
                           "encoder grid from",
                           "absolute angle: the angle is the speed's integral from 0, so a cogging phase and a "
                           "backlash side are relative to the start of each run"]
    test_ranges: list[tuple[int, int]] = []
    if validate is not None:
        vdata = MotorData.from_log(validate)
        score_pred = Predictor(vdata, drive, horizon=horizon, warmup=warmup)
        fit_ranges, score_ranges = data.run_ranges, vdata.run_ranges
        split = dict(kind="validation_log", block_s=None, score_source="validation_log")
    else:
        score_pred = fit_pred
        # blocks of block_s, shorter when the runs would not give every label one (nested: 4)
        n_lab = len(NESTED_PATTERN) if nested else 2
        block = max(min(int(round(block_s / data.dt_s)), len(data) // n_lab), 2 * (horizon + warmup) + 30)
        blocks = run_blocks(data.run_ranges, block, NESTED_PATTERN if nested else ("fit", "score"))
        fit_ranges, score_ranges = blocks["fit"], blocks["choice" if nested else "score"]
        test_ranges = blocks.get("test", [])
        split = dict(kind="nested_blocks" if nested else "alternating_blocks", block_s=block * data.dt_s,
                     score_source="log")
    fit_starts = segment_starts(fit_ranges, horizon, warmup)
    score_starts = segment_starts(score_ranges, horizon, warmup)
    test_starts = segment_starts(test_ranges, horizon, warmup) if test_ranges else None
    if len(fit_starts) < 4 or len(score_starts) < 4 or (test_starts is not None and len(test_starts) < 2):
        raise ValueError("log too short for a held-out diagnosis: need several seconds of data")
    split_model = HeldOutSplit(fit_ranges=fit_ranges, score_ranges=score_ranges, test_ranges=test_ranges,
                               n_fit=len(fit_starts) * horizon, n_score=len(score_starts) * horizon,
                               n_test=0 if test_starts is None else len(test_starts) * horizon,
                               runs=data.run_ranges, **split)
    sd = score_pred.data
    idx = scored_indices(score_starts, horizon)
    speed = smooth_speed(sd.theta_rad, sd.dt_s, sd.runs)
    masks = G.regime_masks(speed, sd.voltage_v, np.gradient(speed, sd.dt_s), sd.dt_s)

    e0, e0t, e0i, r0t, r0i = _errs(score_pred, (), score_starts)
    e0_test = _errs(score_pred, (), test_starts)[0] if test_starts is not None else None
    reg0 = _combined_regimes(r0t, r0i, idx, masks)
    fitter = EffectFitter(fit_pred, fit_starts, tolerance=model.drive_tolerance, drive_keys=keys)
    warnings_pre = list(log.warnings) + (list(validate.warnings) if validate is not None else [])
    # The drive is only roughly known: refit its own parameters (within the model file's
    # tolerance) before any effect, so that a wrong resistance is not taken for an effect.
    progress("diagnose: refitting the drive's parameters")
    scales, scale_sd, at_bound = refit_drive(fitter, model.drive_tolerance, keys=keys)
    fitter.drive0 = fit_pred.drive
    base_drive = fit_pred.drive
    score_pred.drive = base_drive
    drive_unc = {k: scale_sd[k] * getattr(drive, k) for k in scale_sd}
    if at_bound:
        warnings_pre.append(f"drive refit at the edge of its tolerance +-{model.drive_tolerance:g} for "
                            f"{', '.join(at_bound)}: the model file's value is further off than it says")
    eb, ebt, ebi, rbt, rbi = _errs(score_pred, (), score_starts)
    fits, deltas, after_res = {}, {}, {}
    for k, name in enumerate(CATALOG):
        progress(f"diagnose: fitting {name} ({k + 1}/{len(CATALOG)})")
        fits[name] = fitter.fit_single(name)
    if fitter.drive_keys:
        # the drive refitted beside each of the most promising effects (fit-set error)
        for name in sorted(CATALOG, key=lambda n: fits[n].fit_error)[:N_REFINE]:
            if fits[name].effects and N_FREE_DRIVE.get(name, 1):
                progress(f"diagnose: refitting the drive beside {name}")
                ref = fitter.refine((fits[name],))
                if ref.fit_error <= fits[name].fit_error:
                    fits[name] = ref
    # an effect too small to matter is not a candidate (ranking.immaterial: a dead zone of mV)
    v_max = float(np.max(np.abs(data.voltage_v)))
    for name, fit in list(fits.items()):
        why = immaterial(name, fit.params.get(name, {}), v_max)
        if fit.effects and why:
            fitter.pred.drive = fitter.drive0
            fits[name] = Fit((name,), fit.params, fit.uncertainty, fitter.error(()), (), fitter.drive0, note=why)

    def score_single(name: str) -> EffectResult:
        fit = fits[name]
        _use(score_pred, fit)
        e1, e1t, e1i, r1t, r1i = _errs(score_pred, fit.effects, score_starts)
        deltas[name] = np.concatenate([rbt - r1t, rbi - r1i])
        after_res[name] = (r1t, r1i)
        res = EffectResult(
            name=name, params={k2: v for k2, v in fit.params[name].items() if k2 != "name"},
            uncertainty=fit.uncertainty.get(name, {}), error_before=e0, error_after=e1, shrink=1 - e1 / e0,
            per_signal={"theta_rad": (e0t, e1t), "current_a": (e0i, e1i)},
            per_regime=_regime_pairs(reg0, _combined_regimes(r1t, r1i, idx, masks)),
            note="" if fit.effects else (fit.note or "not identifiable from this log (no grid found)"),
            **_test_fields(score_pred, fit.effects, test_starts, e0_test))
        res.params.update({f"drive_{k}": v for k, v in ((k2, getattr(fit.drive, k2)) for k2 in fit.drive_scales)})
        score_pred.drive = base_drive
        return res

    singles = [score_single(name) for name in CATALOG]
    ranked = rank(singles)
    first = ranked[0].name
    # a friction law chosen alone is chosen again beside the second effect: at the first step a
    # Coulomb level fits about as well as a Stribeck curve, with the second effect present the
    # breakaway may show (both pairs compete on the choice blocks, with the parsimony penalty)
    leads = [first] + ([n for n in CONTAINS if n != first and fits[n].effects] if first in CONTAINS else [])
    # Each lead is refitted once more, alone, as its pairs will be (a joint least-squares fit
    # with the drive, starting from the lead's fit): a pair's gain over its lead must come from
    # the second effect, not from the lead's own parameters moving further (issue 12, run C:
    # 430/3, a play whose joint refit beside any second effect found a better play)
    for lead in leads if n_pairs > 1 else ():
        if fits[lead].effects and N_FREE_DRIVE.get(lead, 1):
            progress(f"diagnose: refitting {lead} alone as its pairs are")
            ref = fitter.refine((fits[lead],))
            if ref.fit_error < fits[lead].fit_error:
                fits[lead] = ref
                singles[CATALOG.index(lead)] = score_single(lead)
    ranked = rank(singles)
    # Pairs by forward selection: the second effect is fitted on top of the best one (its
    # grids searched again), the three best seconds (fit-set error) are then refitted jointly.
    # second candidates: every effect of the catalog, best singles first (until the ninth session
    # only the six best singles on the fit segments: a play beside a friction or a viscous error
    # changes little alone and was never tried on top, gear 982/4 and bench 892/9 of run V); not an
    # effect the lead contains (a Stribeck curve has a Coulomb level: the pair is the lead again)
    def forward_seconds(lead: str, skip: tuple[str, ...] = ()) -> list[Fit]:
        """The n_pairs - 1 best effects fitted on top of ``lead`` (with its drive), none immaterial."""
        fitter.drive0 = fits[lead].drive or base_drive
        if n_pairs <= 1 or not fits[lead].effects:
            return []
        out = []
        for name in sorted(CATALOG, key=lambda n: fits[n].fit_error):
            if name != lead and name not in skip and frozenset({name, lead}) != CONTAINS:
                progress(f"diagnose: fitting {name} on top of {lead}")
                out.append(fitter.fit_single(name, base=fits[lead].effects))
        return sorted((f for f in out if f.effects and not immaterial(f.names[0], f.params[f.names[0]], v_max)),
                      key=lambda f: f.fit_error)[:n_pairs - 1]

    seconds = forward_seconds(first)
    # a friction law chosen second is chosen again with the other law, as a friction lead is: a
    # Stribeck curve whose velocity ends at the top of the log's speed range never decays inside
    # the log, and is a Coulomb level (gear 540/4: Coulomb beside a wrong inertia, fitted as a
    # Stribeck curve at that bound and objected)
    for name in other_friction_law(first, [f.names[0] for f in seconds]):
        if fits[first].effects and fits[name].effects:
            progress(f"diagnose: fitting {name} on top of {first}")
            alt = fitter.fit_single(name, base=fits[first].effects)
            if alt.effects:
                seconds.append(alt)
    extra = _falling_friction_pair(first, leads, seconds, fits, fitter, base_drive, n_pairs, progress)
    # A drive-like first effect (a viscous or inertia error, with the drive refitted beside it) can
    # stand in for a friction or a saturation that slows the motor: forward selection from it never
    # tries the pair of the runner-up (issue 12, twelfth session: Coulomb + a saturation taken for a
    # viscous error, alone or beside the saturation, in 4 of 432 cases of runs CA-CB). The best single
    # effect that is not drive-like then leads pairs of its own, each held to predict better than the
    # first effect as well as than its own lead (t >= SINGLE_T against both).
    runner = next((e.name for e in ranked[1:] if e.name not in DRIVE_LIKE and fits[e.name].effects), None) \
        if first in DRIVE_LIKE and n_pairs > 1 and fits[first].effects else None
    runner_seconds = forward_seconds(runner, skip=(first,)) if runner is not None else []
    fitter.drive0 = base_drive
    pairs, pair_res, pair_fx, pair_drive, objections = [], {}, {}, {}, {}
    for sec, lead in [(s2, ld) for s2 in seconds for ld in leads] + [(s2, runner) for s2 in runner_seconds] + extra:
        b = sec.names[0]
        progress(f"diagnose: joint fit of {lead} + {b}")
        fit = fitter.fit_pair(fits[lead], sec)
        _use(score_pred, fit)
        pair_drive[(lead, b)] = fit.drive
        e1, _, _, r1t, r1i = _errs(score_pred, fit.effects, score_starts)
        pair_res[(lead, b)] = (r1t, r1i)
        pair_fx[(lead, b)] = fit.effects
        pb = fit.params.get(b, {})
        why = second_effect_objection(lead, b, pb, fit.at_bound.get(b, ()), model.drive_tolerance,
                                      z=size_z(b, pb, fit.uncertainty.get(b, {}))) or immaterial(b, pb, v_max)
        if why:
            objections[(lead, b)] = why
        pairs.append(PairResult(names=(lead, b), params={n: {k2: v for k2, v in p.items() if k2 != "name"}
                                                         for n, p in fit.params.items()},
                                error_before=e0, error_after=e1, shrink=1 - e1 / e0,
                                significance=min(segment_t(after_res[ld], (r1t, r1i), horizon)
                                                 for ld in ((lead, first) if lead == runner else (lead,))),
                                **_test_fields(score_pred, fit.effects, test_starts, e0_test)))
        score_pred.drive = base_drive
    pairs.sort(key=lambda p: p.error_after)
    t_first = segment_t((rbt, rbi), after_res[first], horizon)
    # the second effect of a pair is held to the single effect's test (t >= SINGLE_T over the
    # segments it changes): play, cogging, a delay act in few segments, and a t over ~20 choice
    # segments cannot reach 3 when an effect changes 5 of them (t grows as sqrt of their count)
    pair_base_t = {tuple(p.names): segment_t((rbt, rbi), pair_res[tuple(p.names)], horizon) for p in pairs}
    every_better = every_segment_better((rbt, rbi), after_res[first], horizon)
    crossed_note = _cross_near_miss(pairs, objections, leads, ranked[0].error_after, fitter, score_pred,
                                    score_starts, base_drive, progress)
    found, explained, shrink = verdict(ranked, pairs, significance=t_first, baseline_error=eb, pair_t=SINGLE_T,
                                       pair_base_t=pair_base_t, objections=objections, every_better=every_better)
    w_top = top_motor_speed_rad_s(fit_pred)
    found, shrink, hump_note = _breakaway_by_shape(found, shrink, ranked, pairs, objections, w_top)
    if not hump_note:
        found, shrink, hump_note = _level_without_breakaway(found, shrink, pairs, objections, w_top)
    if not hump_note:
        found, shrink, hump_note = _level_and_slope(found, shrink, ranked, pairs, objections, w_top)
    warnings, advice = alike_warnings(deltas, ranked)
    warnings = warnings_pre + warnings + pair_objection_warnings(pairs, objections, ranked[0], SINGLE_T)
    warnings += [hump_note] if hump_note else []
    if crossed_note and found[:2] == list(crossed_note[0]):
        warnings.append(crossed_note[1])
    for p in (p for p in pairs if tuple(p.names) in absorbed_pairs(objections)):
        if found[:1] == [p.names[0]] and p.names[1] not in found and shrink == p.shrink:  # the verdict took it
            warnings.append(f"{p.names[0]} found with {OWN_TERM}: the {p.names[1]} beside it (scale "
                            f"{p.params[p.names[1]].get('scale', float('nan')):.3f}) is part of that law, and the "
                            f"law with it predicts best (held-out error {p.error_after:.4g})")
    if every_better and t_first < SINGLE_T and ranked[0].error_after <= (1.0 - SIGN_GAIN) * eb and first in found:
        # named by the sign test (ranking.verdict), not by its t
        n_seg = len(focused_log_ratios((rbt, rbi), after_res[first], horizon))
        warnings.append(f"{first} found by the sign test: it predicts better in every one of the {n_seg} held-out "
                        f"segments it changes and removes {100 * (1 - ranked[0].error_after / eb):.0f} % of the "
                        f"refitted nominal model's error (needs {100 * SIGN_GAIN:.0f} %), while its t = {t_first:.1f} "
                        f"is below {SINGLE_T:g} (its gains are spread)")
    crawl = sum(slow_share(data.theta_rad[a:b], model.gear_ratio, data.dt_s, COGGING_PERIODS) * (b - a)
                for a, b in data.run_ranges) / len(data)
    advice += excitation_advice(float(np.mean(masks["low_speed"])), crawl,
                                crawl_speed_rad_s(data.dt_s, COGGING_PERIODS))
    quant = quantization_evidence(data.theta_rad, data.run_ranges, model.gear_ratio) if not speed_only else \
        {"found": "no", "reason": "no position readings (speed_column)"}
    not_identified += [note for note in [sparse_reading_note(quant)] if note]
    if quant.get("found") == "yes" and "encoder_quantization" not in found:
        # read off the grid, whether or not it moves the error (a fine grid barely does)
        found = [*found, "encoder_quantization"]
        explained = explained or len(found) == 1
    offset = offset_evidence(data.voltage_v, data.current_a, data.theta_rad, data.dt_s, model.gear_ratio,
                             data.run_ranges, grid=quant) if data.has_current and not speed_only else {}
    if offset.get("found") == "yes" and "current_sensor_offset" not in found:  # read at rest or off the armature
        found = [*found, "current_sensor_offset"]
        explained = explained or len(found) == 1
        where = "the samples at rest with zero command" if offset.get("found_by") == "rest" else \
            "the armature equation at held commands"
        warnings.append(f"current_sensor_offset read off {where} (report.current_offset), not from a significant "
                        "gain of the short-horizon predictions: " + str(offset["evidence"]))
    # a detent torque read off the torque balance (fitted on the fit blocks, tested on the choice
    # blocks): found with that evidence when the short-horizon predictions, rough in the detent's
    # phase, do not show it significantly (detent.py)
    detent = detent_evidence(fit_pred.data, fit_ranges, sd, score_ranges, base_drive) if not speed_only else \
        {"found": "no", "reason": "no position readings (speed_column): the angle is the speed's integral"}
    if "max_periods_resolved" in detent and "cogging_torque" not in found:  # the reading limits the detent test
        not_identified.append(f"cogging_torque: {detent['reason']}")
    if detent.get("found") == "yes" and "cogging_torque" not in found:
        found, why = law_beside_detent(found, detent, {n for n in CATALOG if fits[n].effects})
        warnings += [why] if why else []
        found = _replaced_law_beside_lead(found, bool(why), pairs, objections, warnings)
        found = _friction_beside_detent(found, fits, fitter, score_pred, score_starts, base_drive, after_res,
                                        pair_res, pair_fx, pair_drive, warnings)
        found = [*found, "cogging_torque"]
        if len(found) >= 2:  # the found model's shrink, plots and drive are those of the pair, cogging included
            _joint_fit(tuple(found[:2]), fits, fitter, score_pred, score_starts, base_drive, pair_res, pair_fx,
                       pair_drive)
        explained = explained or len(found) == 1
        warnings.append("cogging_torque found from the torque balance on held-out blocks (report.cogging), not "
                            "from a significant gain of the short-horizon predictions: " + str(detent["evidence"]))
    found_fx = pair_fx.get(tuple(found[:2]), fits[found[0]].effects if found else ())
    score_pred.drive = pair_drive.get(tuple(found[:2]), fits[found[0]].drive if found else base_drive) or base_drive
    drive_refit = {k: getattr(score_pred.drive, k) for k in DRIVE_KEYS}
    shrink_test = _test_fields(score_pred, found_fx, test_starts, e0_test).get("shrink_test")
    score_pred.drive = base_drive
    if shrink_test is None:
        shrink_test = shrink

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
    if not data.has_current:
        del signals["current_a"]
    worst = G.worst_regimes(signals)
    summary = (f"nominal model: short-horizon nrmse theta {e0t:.3g}, current {e0i:.3g}; open-loop replay "
               f"theta error {rep_t:.3g} of its spread (drifts), current {rep_i:.3g}; "
               f"worst regimes: {', '.join(worst) if worst else 'none stands out'}")
    fin = pair_res.get(tuple(found[:2]), after_res[found[0]] if found else (rbt, rbi))
    unexplained = ""
    if not explained:
        rr = _combined_regimes(fin[0], fin[1], idx, masks)
        e_fin = combined_error(*fin)
        hot = [f"{k} ({v / e_fin:.2f}x)" for k, v in sorted(rr.items(), key=lambda kv: -kv[1]) if v > 1.2 * e_fin]
        what = ("nothing in the catalog explains it" if not found else
                f"{' + '.join(found)} explains only part of the gap")
        unexplained = (f"{what} (best held-out shrink {ranked[0].shrink:.2f}, t = {t_first:.1f} against the "
                       f"refitted nominal model); the remaining error lies in: "
                       f"{', '.join(hot) if hot else 'all regimes alike (noise-like)'}")
    report = dict(metric=METRIC, metric_description=METRIC_DESCRIPTION.format(
        h=horizon, hs=horizon * data.dt_s, w=warmup), model_kind="dc_motor_gear", split=split_model,
        gap=GapReport(signals=signals, worst_regimes=worst, summary=summary), effects=ranked, pairs=pairs,
        found=found, explained=explained, unexplained=unexplained, warnings=warnings, advice=advice,
        shrink_test=shrink_test, significance=t_first, not_identified=not_identified,
        reference={"refitted_nominal_error": eb, "best_single_gain_over_refit": 1 - ranked[0].error_after / eb},
        drive_refit=drive_refit,
        drive_uncertainty=drive_unc,
        quantization=quant, cogging=detent, current_offset=offset)
    plot_data = dict(kind="dc_motor_gear", t_s=sd.t_s[idx], speed=speed[idx], idx=idx,
                     before={"theta_rad": r0t, "current_a": r0i}, after={"theta_rad": fin[0], "current_a": fin[1]},
                     found=found, scales={"theta_rad": score_pred.scale_theta_rad,
                                          "current_a": score_pred.scale_current_a},
                     measured={"theta_rad": sd.theta_rad[idx], "current_a": sd.current_a[idx]})
    return report, plot_data
