"""Ranking of the fitted effects, the final verdict, and the excitation advisor.

Effects are ranked by their held-out error after fitting, with a small parsimony penalty per
free parameter (2 % of the error each), so that a nested, richer effect (Stribeck contains
Coulomb) does not win on noise alone. A pair is preferred to the best single effect only when it
removes a further ``PAIR_GAIN`` of the remaining held-out error *and* does so consistently: the
paired t statistic of the per-segment squared errors exceeds ``PAIR_T`` (for ``dc_motor_gear``,
whose t is taken over the segments the second effect changes, the single effect's ``SINGLE_T``)
*and* its second effect is a physical departure (``second_effect_objection``).
"""

from __future__ import annotations

import numpy as np

from api_schema.diagnosis import Advice, EffectResult, PairResult

PARSIMONY = 0.02
PAIR_GAIN = 0.08
PAIR_T = 3.0
SINGLE_T = 2.0
MIN_GAIN = 0.05
# the best single effect whose t is below SINGLE_T is still significant when it removes at least this
# share of the refitted nominal model's error and predicts better in every segment it changes (a sign
# test: motor_diagnose.every_segment_better)
SIGN_GAIN = 0.5
EXPLAINED_SHRINK = 0.2
ALIKE_CORR = 0.9

N_FREE = {"coulomb_friction": 1, "stribeck_friction": 3, "viscous_mismatch": 1, "backlash": 3,
          "input_deadzone": 1, "input_saturation": 1, "input_delay": 1, "encoder_quantization": 2,
          "cogging_torque": 3, "inertia_mismatch": 1, "current_sensor_offset": 1}

EXPERIMENTS: dict[frozenset, str] = {
    frozenset({"coulomb_friction", "viscous_mismatch"}):
        "hold constant-speed plateaus at 4+ speeds in both directions: Coulomb friction is a step at "
        "zero speed, a viscous error grows with speed",
    frozenset({"coulomb_friction", "stribeck_friction"}):
        "slow voltage ramps from standstill (about 0.1 V/s) in both directions: breakaway above the "
        "running level means Stribeck/static friction",
    frozenset({"coulomb_friction", "input_deadzone"}):
        "small voltage steps at standstill while logging current: a dead zone gives no current, "
        "friction gives current without motion",
    frozenset({"stribeck_friction", "input_deadzone"}):
        "small voltage steps at standstill while logging current: a dead zone gives no current, "
        "static friction gives current without motion",
    frozenset({"inertia_mismatch", "viscous_mismatch"}):
        "steps of several amplitudes held to steady state plus a chirp past the mechanical pole: "
        "the steady speed fixes damping, the rise time then fixes inertia",
    frozenset({"inertia_mismatch", "input_delay"}):
        "a fast PRBS or chirp up to 100 Hz: a delay adds phase lag linearly in frequency and shows "
        "in the current at once, inertia only filters the speed",
    frozenset({"backlash", "coulomb_friction"}):
        "slow reversals with a dwell at zero speed and an encoder on the output (head) side: play "
        "shows as lost motion at each reversal",
    frozenset({"cogging_torque", "stribeck_friction"}):
        "slow constant-speed crawls (a few motor turns per second) in both directions: cogging repeats with "
        "the motor angle, Stribeck friction depends on speed only",
    frozenset({"cogging_torque", "coulomb_friction"}):
        "slow constant-speed crawls in both directions: cogging repeats with the motor angle, Coulomb "
        "friction is constant at any speed",
    frozenset({"backlash", "cogging_torque"}):
        "slow constant-speed crawl over several motor turns: cogging repeats with motor angle, play "
        "appears only at reversals",
    frozenset({"input_saturation", "viscous_mismatch"}):
        "steps at moderate and at full voltage: saturation flattens only the top of the range",
    frozenset({"current_sensor_offset", "coulomb_friction"}):
        "log the current at zero command with the motor at rest: an offset reads non-zero there",
}
GENERIC_EXPERIMENT = ("widen the excitation: slow ramps through zero speed, steps of several amplitudes to steady "
                      "state, and a chirp past the mechanical pole, in both directions")


SLOW_SHARE = 0.05
SLOW_MOTION = ("cogging needs slow motion: add slow voltage ramps or constant-speed crawls (a few motor turns "
               "per second, both directions) so that the detent torque is not averaged out by inertia")


COGGING_PERIODS = 6  # a typical detent count per motor turn of a small DC motor (2-16 in the catalog's range)


def excitation_advice(low_speed_share: float, crawl_share: float | None = None,
                      crawl_speed_rad_s: float | None = None) -> list[Advice]:
    """The log's share of samples in the low-speed band (1-10 % of the top speed): cogging and
    breakaway friction show only there. ``crawl_share``: the share of the samples that move slowly
    enough for a detent torque of ``COGGING_PERIODS`` per motor turn to show in the measured
    motion (its ripple below the derivative filter's pass band, ``cogging.slow_share``, motor
    speed below ``crawl_speed_rad_s``): faster, the motor's inertia filters the ripple away, and a
    ramp through zero that passes that band in a few samples does not identify cogging."""
    if low_speed_share < SLOW_SHARE:
        return [Advice(effects=("cogging_torque", "stribeck_friction"),
                       reason=f"only {100 * low_speed_share:.1f} % of the samples are at low speed",
                       experiment=SLOW_MOTION)]
    if crawl_share is not None and crawl_share < SLOW_SHARE:
        return [Advice(effects=("cogging_torque", "stribeck_friction"),
                       reason=f"only {100 * crawl_share:.1f} % of the samples crawl (motor speed below "
                              f"{crawl_speed_rad_s or float('nan'):.3g} rad/s, where a detent torque of "
                              f"{COGGING_PERIODS} periods per motor turn is not filtered by inertia)",
                       experiment=SLOW_MOTION)]
    return []


def rank_key(e: EffectResult) -> float:
    return e.error_after * (1.0 + PARSIMONY * N_FREE.get(e.name, 1))


def rank(effects: list[EffectResult]) -> list[EffectResult]:
    return sorted(effects, key=rank_key)


FRICTION_LAWS = ("coulomb_friction", "stribeck_friction")


def other_friction_law(lead: str, seconds: list[str]) -> list[str]:
    """The friction law to fit as a second effect beside ``lead`` besides the ``seconds`` chosen
    on the fit blocks: when one law is among them (and the lead is no friction law), the other
    one too, as a friction lead is refitted with either law. A Stribeck curve whose Stribeck
    velocity ends at the top of the log's speed range never decays inside the log: it is a
    Coulomb level, and is objected at that bound (gear 540/4, Coulomb beside a wrong inertia)."""
    if lead in FRICTION_LAWS:
        return []
    have = [n for n in seconds if n in FRICTION_LAWS]
    return [n for n in FRICTION_LAWS if have and n not in have][:1]


DRIVE_LIKE = frozenset({"inertia_mismatch", "viscous_mismatch"})


# the parameter that sizes each effect and its value when the effect is absent (the Wald test)
SIZE = {"coulomb_friction": ("torque_nm", 0.0), "viscous_mismatch": ("scale", 1.0), "inertia_mismatch": ("scale", 1.0),
        "backlash": ("width_head_rad", 0.0), "input_deadzone": ("voltage_v", 0.0),
        "current_sensor_offset": ("offset_a", 0.0), "cogging_torque": ("amplitude_nm", 0.0)}
SIZE_Z = 2.0


def size_z(name: str, params: dict, uncertainty: dict) -> float | None:
    """|size - absent| / its cluster-robust 1-sigma (fit blocks), None when not defined."""
    if name not in SIZE:
        return None
    k, null = SIZE[name]
    v, sd = params.get(k), uncertainty.get(k)
    if not isinstance(v, float) or not sd or sd <= 0:
        return None
    return abs(v - null) / sd


MIN_DEADZONE_SHARE = 0.01


def immaterial(name: str, params: dict, v_max: float) -> str:
    """Why a fitted effect is too small to matter ("" when it is not): a dead zone below
    ``MIN_DEADZONE_SHARE`` of the log's largest command shifts the terminal voltage by less than
    1 % of the command's range and zeroes it for a few samples at each zero crossing; fitted there
    it stands in for something else (ninth session: gear 931/4, a play reported as a 13-19 mV dead
    zone + the play, 0.4 % of its 4.4 V; gear 940/7, a detent as a 1.7 mV dead zone + the
    detent). The catalog's dead zones on the benchmark are 0.15-0.6 V, 3-24 % of the command."""
    if name == "input_deadzone" and v_max > 0:
        d = params.get("voltage_v")
        if isinstance(d, float) and d < MIN_DEADZONE_SHARE * v_max:
            return (f"a dead zone of {d:.3g} V is below {MIN_DEADZONE_SHARE:.0%} of the largest command "
                    f"({v_max:.3g} V): not material")
    return ""


def second_effect_objection(lead: str, second: str, params: dict, at_bound: tuple[str, ...] = (),
                            drive_tolerance: float = 0.0, z: float | None = None) -> str:
    """Why the second effect of a pair is not a physical departure of its own ("" when it is).

    Five objections, each independent of how much the pair's error shrinks (issue 12, fourth
    session; looked at on run C's 430/3, 430/6, 430/11, 531/14 and run A's 411/15, 512/2):

    * a free parameter that cannot be told from a bound of its physical range (``at_bound``:
      within 2 sigma of it, e.g. a play's head with the minimum 3 % of the inertia): the data ask
      for a value outside the range, so the effect stands in for something else (a weightless
      head behind a play is a lag: 430/11, 512/2 beside an input delay) and is not identified;
    * a play beside an input delay with a head lighter than ``LAG_HEAD_SHARE`` of the inertia: a lag
      that takes up the delay's misfit (seventeenth session: gear 3311/7, 3312/8, 3322/1 of runs CK, CL);
    * its size not distinct from its absence: ``z`` = |size - absent| / 1-sigma < ``SIZE_Z``, the
      cluster-robust uncertainty of the joint fit on the fit blocks (430/3: a cogging of 8e-6 N m
      +- 5e-6 beside a play);
    * an inertia or viscous error inside the drive's tolerance (``|scale - 1| <= drive_tolerance``):
      that is the drive's own error, which the model file allows and the refit may take;
    * a viscous increase on top of a Stribeck curve: thesis eq 4.16 has its own viscous term
      m_v |w| sgn(w) (held at 0 in the fit), so the pair is the Stribeck law itself, not a
      second effect (a viscous *decrease* is no m_v >= 0 and stays an effect; an increase beyond
      ``OWN_TERM_MAX_SCALE`` is the drive's viscous error, sixteenth session)."""
    if at_bound:
        vals = ", ".join(f"{k} = {params.get(k, float('nan')):.3g}" for k in at_bound)
        return f"fitted at a bound of its range within 2 sigma ({vals}): not identified"
    head = params.get("head_inertia_fraction")
    if lead == "input_delay" and second == "backlash" and isinstance(head, float) and head < LAG_HEAD_SHARE:
        return (f"a play whose head carries {head:.0%} of the inertia (below {LAG_HEAD_SHARE:.0%}) beside an input "
                "delay is a lag, not a play: it takes up the delay's misfit")
    if z is not None and z < SIZE_Z:
        k = SIZE[second][0]
        return f"its size {k} = {params.get(k, float('nan')):.3g} is only {z:.1f} sigma from its absence"
    scale = params.get("scale")
    if second in DRIVE_LIKE and isinstance(scale, float) and abs(scale - 1.0) <= drive_tolerance:
        return (f"scale {scale:.3f} is inside the drive tolerance +-{drive_tolerance:g}: the drive's own "
                "error, not an effect")
    if own_term(lead, second, params):
        return f"a viscous increase (scale {scale:.3f}) on top of a Stribeck curve is {OWN_TERM}"
    return ""


# a play beside an input delay whose head carries less than this share of the inertia is a lag (seventeenth
# session): the head barely lags the motor, so the gap acts as a dead time at each reversal and takes up what the
# delay's fit leaves. On the 18 tuning cases of runs CI-CL with a delay, a play or both (docs/runs/s17/playdelay.py)
# the spurious plays beside a true delay had 0.03-0.07 of the inertia at 1-3 mrad, the true plays beside a delay
# 0.17-0.33 at 6-18 mrad; the range's bound is 0.03 (the at_bound objection catches a play at it within 2 sigma)
LAG_HEAD_SHARE = 0.1

OWN_TERM = "the curve's own viscous term m_v (thesis eq 4.16)"


# the largest viscous increase beside a Stribeck curve taken as the curve's own m_v (sixteenth session): a
# convention, since eq 4.16's m_v |w| sgn(w) and a larger b are the same torque. On the 140 tuning cases of runs
# CF-CH with a Stribeck curve in the truth or the answer (docs/runs/s16/mvcases.py) the (Stribeck, viscous)
# pair's fitted scale was 1.15-1.37 where the truth was a curve alone (its own viscous part up to a third of
# the datasheet's b in both generators) and 1.69-2.64 where a viscous error of the drive stood beside it;
# a viscous error of half the drive's damping or more is the drive's, whatever the curve
OWN_TERM_MAX_SCALE = 1.5


def own_term(lead: str, second: str, params: dict) -> bool:
    """Whether ``second`` beside ``lead`` is a term of the lead's own law: a viscous increase beside a
    Stribeck curve, up to ``OWN_TERM_MAX_SCALE``, is eq 4.16's m_v |w| sgn(w), which the fit holds at 0."""
    scale = params.get("scale")
    return lead == "stribeck_friction" and second == "viscous_mismatch" and isinstance(scale, float) \
        and 1.0 < scale <= OWN_TERM_MAX_SCALE


def absorbed_pairs(objections: dict[tuple[str, ...], str]) -> frozenset[tuple[str, ...]]:
    """The objected pairs whose second effect is the lead's own term (``own_term``): such a pair is the
    lead's law in full, and answers for the lead when it predicts better than the pair ``verdict`` chose."""
    return frozenset(k for k, why in objections.items() if why.endswith(OWN_TERM))


def pair_objection_warnings(pairs: list[PairResult], objections: dict[tuple[str, ...], str],
                            best: EffectResult, pair_t: float) -> list[str]:
    """A warning for each pair that would have been found but for an objection."""
    out = []
    for p in pairs:
        why = objections.get(tuple(p.names))
        if why and p.error_after < (1.0 - PAIR_GAIN) * best.error_after and p.significance >= pair_t:
            out.append(f"{p.names[1]} beside {p.names[0]} shrinks the held-out error by a further "
                       f"{1 - p.error_after / best.error_after:.0%} (t = {p.significance:.1f}) but is not "
                       f"reported: {why}")
    return out


def pair_penalty(p: PairResult) -> float:
    """A pair's held-out error with the parsimony penalty per free parameter."""
    return p.error_after * (1.0 + PARSIMONY * sum(N_FREE.get(n, 1) for n in p.names))


def preferred_pair(pairs: list[PairResult], objections: dict[tuple[str, ...], str] | None = None) -> PairResult | None:
    """The pair ``verdict`` weighs against the best single effect: the lowest ``pair_penalty`` among
    those not in ``objections``; None when there is none."""
    cands = [p for p in pairs if not objections or tuple(p.names) not in objections]
    return min(cands, key=pair_penalty) if cands else None


def verdict(ranked: list[EffectResult], pairs: list[PairResult], significance: float | None = None,
            baseline_error: float | None = None, pair_t: float = PAIR_T,
            pair_base_t: dict[tuple[str, ...], float] | None = None,
            objections: dict[tuple[str, ...], str] | None = None,
            every_better: bool = False) -> tuple[list[str], bool, float]:
    """(found effect names, explained?, final held-out shrink).

    ``significance``: paired t of the best single effect against the (refitted) nominal model
    over held-out segments, and ``baseline_error`` that model's held-out error. When the best
    effect removes less than ``MIN_GAIN`` of it or with t < ``SINGLE_T``, nothing is found:
    nothing in the catalog explains the gap (never the name of an effect that changed nothing) —
    unless ``pair_base_t`` (each pair's t against that same nominal model) shows a pair that
    passes the single test itself and removes a further ``PAIR_GAIN``: two effects that only
    act together (an input delay beside a wrong inertia: each alone mispredicts the phase).
    A pair is preferred to a significant best single when it removes a further ``PAIR_GAIN``
    with its second effect's t >= ``pair_t``. Pairs named in ``objections`` (their second effect
    is not a physical departure: ``second_effect_objection``) are never found. A pair whose second
    effect is its lead's own term (``absorbed_pairs``: a Stribeck curve with its viscous m_v) is the
    lead's law in full: when, with t >= ``pair_t``, it predicts better than the pair chosen by a
    further ``PAIR_GAIN``, the answer is that lead alone (fourteenth session: gear 2302/2, a
    Stribeck curve with extra viscous friction, answered with Coulomb + viscous, whose error was
    27 % higher than the curve's with its m_v; bench 2012/13, Stribeck + play, keeps the play pair,
    which predicts as well as the curve with its m_v). ``every_better``: the
    best effect predicts better in every segment it changes (a sign test); with a t below
    ``SINGLE_T`` it is significant when it also removes ``SIGN_GAIN`` of the baseline error."""
    absorbed = absorbed_pairs(objections or {})
    full = min((p for p in pairs if tuple(p.names) in absorbed and p.significance >= pair_t),
               key=lambda p: p.error_after, default=None)
    if objections:
        pairs = [p for p in pairs if tuple(p.names) not in objections]
    best = ranked[0]
    found, shrink = [best.name], best.shrink

    if significance is not None:
        base = best.error_before if baseline_error is None else baseline_error
        signed = every_better and best.error_after <= (1.0 - SIGN_GAIN) * base
        if (significance < SINGLE_T and not signed) or best.error_after > (1.0 - MIN_GAIN) * base:
            joint = [p for p in pairs if pair_base_t is not None and pair_base_t.get(tuple(p.names), 0.0) >= SINGLE_T
                     and p.error_after <= (1.0 - MIN_GAIN) * base
                     and p.error_after < (1.0 - PAIR_GAIN) * best.error_after and p.significance >= pair_t]
            if not joint:
                return [], False, best.shrink
            bp = min(joint, key=pair_penalty)
            return list(bp.names), bp.shrink >= EXPLAINED_SHRINK, bp.shrink
    bp = preferred_pair(pairs)
    if bp is not None and bp.error_after < (1.0 - PAIR_GAIN) * best.error_after and bp.significance >= pair_t:
        found, shrink = list(bp.names), bp.shrink
        if full is not None and full.error_after < (1.0 - PAIR_GAIN) * bp.error_after:
            # the lead's law in full predicts better by a further PAIR_GAIN than the pair: it is the answer
            found, shrink = [full.names[0]], full.shrink
    explained = shrink >= EXPLAINED_SHRINK
    return found, explained, shrink


def alike_warnings(deltas: dict[str, np.ndarray], ranked: list[EffectResult],
                   min_shrink: float = 0.1) -> tuple[list[str], list[Advice]]:
    """Warn when two effects change the held-out prediction the same way (correlation of the
    residual changes > ALIKE_CORR) and both shrink the error: the data cannot tell them apart."""
    warnings, advice = [], []
    strong = [e for e in ranked if e.shrink >= min_shrink and e.name in deltas][:5]
    for i, a in enumerate(strong):
        for b in strong[i + 1:]:
            da, db = deltas[a.name], deltas[b.name]
            den = np.linalg.norm(da) * np.linalg.norm(db)
            corr = float(da @ db / den) if den > 0 else 0.0
            close = abs(a.error_after - b.error_after) <= 0.15 * max(a.error_after, b.error_after)
            if corr > ALIKE_CORR or (close and corr > 0.6):
                pair = frozenset({a.name, b.name})
                warnings.append(f"{a.name} and {b.name} change the prediction alike (correlation {corr:.2f}, "
                                f"held-out errors {a.error_after:.4g} vs {b.error_after:.4g}): this log cannot "
                                "tell them apart")
                advice.append(Advice(effects=(a.name, b.name), reason=f"correlation {corr:.2f}",
                                     experiment=EXPERIMENTS.get(pair, GENERIC_EXPERIMENT)))
    return warnings, advice
