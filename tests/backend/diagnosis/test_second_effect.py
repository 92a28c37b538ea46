"""A pair's second effect must be a physical departure of its own (ranking.second_effect_objection):
not fitted at a bound of its range, not inside the drive's tolerance, not the viscous term that a
Stribeck curve (thesis eq 4.16) already has. Issue 12, fourth session."""

from __future__ import annotations

import numpy as np

from api_schema.diagnosis import EffectResult, PairResult
from backend.analysis.diagnosis.motor_fit import ParamSpec, bounds_hit
from backend.analysis.diagnosis.ranking import (
    immaterial,
    other_friction_law,
    pair_objection_warnings,
    second_effect_objection,
    verdict,
)


def _eff(name, after):
    return EffectResult(name=name, params={}, error_before=1.0, error_after=after, shrink=1 - after)


def _pair(lead, second, after, t, params):
    return PairResult(names=(lead, second), params={lead: {}, second: params}, error_before=1.0,
                      error_after=after, shrink=1 - after, significance=t)


def test_a_play_with_a_weightless_head_is_not_identified():
    specs = [ParamSpec("width_head_rad", 1e-2, 0.0, 0.5, (1.0,)),
             ParamSpec("head_inertia_fraction", 1.0, 0.03, 0.9, (0.2,)),
             ParamSpec("head_damping_fraction", 1.0, 0.0, 1.0, (0.2,))]
    # the width and the damping at 0 are the effect's absence, not a bound of the data
    assert bounds_hit([("backlash", specs, {}, None)], np.array([0.0, 0.5, 0.0])) == {}
    hit = bounds_hit([("backlash", specs, {}, None)], np.array([0.56, 0.03, 0.09]))
    assert hit == {"backlash": ("head_inertia_fraction",)}
    # 0.042 +- 0.009 cannot be told from the bound 0.03 either; 0.25 +- 0.01 can
    unc = {"backlash": {"head_inertia_fraction": 0.009}}
    assert bounds_hit([("backlash", specs, {}, None)], np.array([0.54, 0.042, 0.13]), unc) == hit
    assert bounds_hit([("backlash", specs, {}, None)], np.array([0.54, 0.25, 0.13]), unc) == {}
    # a shape parameter with a wide uncertainty is not at its bound for that (a Stribeck velocity)
    vel = [ParamSpec("stribeck_velocity_rad_s", 1000.0, 1.0, 1000.0, (0.05,))]
    assert bounds_hit([("stribeck_friction", vel, {}, None)], np.array([0.00425]),
                      {"stribeck_friction": {"stribeck_velocity_rad_s": 30.0}}) == {}
    why = second_effect_objection("input_delay", "backlash", {"head_inertia_fraction": 0.03}, hit["backlash"], 0.15)
    assert "bound of its range" in why
    assert second_effect_objection("input_delay", "backlash", {"head_inertia_fraction": 0.25}, (), 0.15) == ""


def test_a_light_headed_play_beside_a_delay_is_a_lag():
    """gear 3322/1 (issue 12, seventeenth session, run CL): an input delay alone answered delay + play; the play had
    3 % of the inertia at its head (2 mrad), clear of its bound by more than 2 sigma, and took up the delay's misfit
    (a further 32 %, t = 4.7). The true plays beside a delay of runs CI-CL carried 0.17-0.33 of the inertia."""
    light = {"width_head_rad": 0.0021, "head_inertia_fraction": 0.034, "head_damping_fraction": 0.19}
    why = second_effect_objection("input_delay", "backlash", light, (), 0.15)
    assert "is a lag" in why and "3%" in why
    # a head with its share of the inertia is a play; so is a light head beside anything but a delay, and a delay
    # beside a play (the play's head is the lead's)
    assert second_effect_objection("input_delay", "backlash", {**light, "head_inertia_fraction": 0.17}, (), 0.15) == ""
    assert second_effect_objection("coulomb_friction", "backlash", light, (), 0.15) == ""
    assert second_effect_objection("backlash", "input_delay", {"delay_s": 0.0005}, (), 0.15) == ""


def test_a_drive_like_error_inside_the_tolerance_is_the_drive_own():
    assert "drive tolerance" in second_effect_objection("backlash", "inertia_mismatch", {"scale": 0.934}, (), 0.15)
    assert second_effect_objection("backlash", "inertia_mismatch", {"scale": 0.64}, (), 0.15) == ""
    assert second_effect_objection("backlash", "viscous_mismatch", {"scale": 1.2}, (), 0.15) == ""


def test_a_viscous_increase_on_top_of_stribeck_is_the_curve_own_term():
    assert "eq 4.16" in second_effect_objection("stribeck_friction", "viscous_mismatch", {"scale": 1.24}, (), 0.15)
    # a decrease is no viscous term m_v >= 0; beside Coulomb friction it is a second effect
    assert second_effect_objection("stribeck_friction", "viscous_mismatch", {"scale": 0.57}, (), 0.15) == ""
    assert second_effect_objection("coulomb_friction", "viscous_mismatch", {"scale": 1.24}, (), 0.15) == ""
    # an increase beyond half the drive's damping is the drive's viscous error (bench 2621/11: Stribeck + a viscous
    # factor 1.82, the pair fitted at 1.69 and objected until the sixteenth session)
    assert second_effect_objection("stribeck_friction", "viscous_mismatch", {"scale": 1.37}, (), 0.15) != ""
    assert second_effect_objection("stribeck_friction", "viscous_mismatch", {"scale": 1.69}, (), 0.15) == ""


def test_an_objected_pair_is_not_found_however_much_it_shrinks():
    ranked = [_eff("stribeck_friction", 0.0174), _eff("coulomb_friction", 0.0204)]
    pairs = [_pair("stribeck_friction", "viscous_mismatch", 0.0138, 3.03, {"scale": 1.235}),
             _pair("stribeck_friction", "backlash", 0.0180, -1.98, {"head_inertia_fraction": 0.75})]
    assert verdict(ranked, pairs, pair_t=2.0)[0] == ["stribeck_friction", "viscous_mismatch"]
    objections = {tuple(p.names): why for p in pairs
                  if (why := second_effect_objection(*p.names, p.params[p.names[1]], (), 0.15))}
    assert list(objections) == [("stribeck_friction", "viscous_mismatch")]
    assert verdict(ranked, pairs, pair_t=2.0, objections=objections)[0] == ["stribeck_friction"]
    (w,) = pair_objection_warnings(pairs, objections, ranked[0], 2.0)
    assert "viscous_mismatch beside stribeck_friction" in w and "not reported" in w


def test_a_friction_law_chosen_second_is_tried_with_the_other_law_too():
    # gear 540/4: Coulomb beside a wrong inertia, fitted second as a Stribeck curve at its velocity bound
    assert other_friction_law("inertia_mismatch", ["stribeck_friction", "input_deadzone"]) == ["coulomb_friction"]
    assert other_friction_law("backlash", ["coulomb_friction"]) == ["stribeck_friction"]
    assert other_friction_law("backlash", ["coulomb_friction", "stribeck_friction"]) == []
    assert other_friction_law("backlash", ["input_delay", "inertia_mismatch"]) == []
    # a friction lead is already fitted with either law beside its second
    assert other_friction_law("coulomb_friction", ["stribeck_friction"]) == []


def test_coulomb_friction_beside_a_wrong_inertia_is_found_as_coulomb():
    # gear_plant case 540/4 (issue 12, run D): before, Coulomb was fitted second as a Stribeck curve
    # with its velocity at the top of its range, objected there, and a dead zone took its place
    from backend.analysis.diagnosis import benchmark

    names = benchmark.case_plan(18, 540)[4]
    assert set(names) == {"coulomb_friction", "inertia_mismatch"}
    case = benchmark.run_case((4, 540, names, 6.0, "gear"))
    assert case.correct and not case.spurious


def test_a_dead_zone_of_millivolts_is_not_material():
    """Ninth session: gear 931/4 (a play) and 940/7 (a detent) were led by dead zones of 13-19 mV
    and 1.7 mV beside a 4-5 V command; the catalog's dead zones are 0.15 V and up."""
    assert "not material" in immaterial("input_deadzone", {"voltage_v": 0.013}, 4.4)
    assert immaterial("input_deadzone", {"voltage_v": 0.15}, 5.0) == ""
    assert immaterial("input_deadzone", {"voltage_v": 0.013}, 0.0) == ""  # no command: nothing to compare
    assert immaterial("coulomb_friction", {"torque_nm": 1e-9}, 4.4) == ""


def test_the_millivolt_dead_zone_no_longer_leads_a_detent_end_to_end():
    """Gear 940/7: cogging alone was reported as a 1.7 mV dead zone + the cogging (found by the
    torque balance); with the dead zone not material the detent is the answer."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(7, 940, B.case_plan(18, 940)[7], 6.0, "gear")
    rep = diagnose(log, B.GENERATORS["gear"].model_doc(), nested=True)
    assert rep.found == ["cogging_torque"], rep.found
    dz = next(e for e in rep.effects if e.name == "input_deadzone")
    assert "not material" in dz.note


def test_a_small_play_beside_a_friction_is_tried_and_found_as_the_second_effect():
    """Gear 982/4 of run V (Coulomb + a 0.005 rad play): the play changes little alone, and while
    only the six best singles were tried as second effects it was never fitted on top."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(4, 982, B.case_plan(18, 982)[4], 6.0, "gear")
    rep = diagnose(log, B.GENERATORS["gear"].model_doc(), nested=True)
    assert set(rep.found) == {"coulomb_friction", "backlash"}, rep.found


def test_a_friction_and_a_saturation_taken_for_a_viscous_error_are_found_by_the_runner_up_lead():
    """gear 1930/8 (issue 12, twelfth session): a Coulomb level beside a 2.4 V saturation; alone, a
    viscous increase (with the drive refitted) predicts best, and forward selection from it never
    tried Coulomb + saturation (the answer was the viscous error). The best single effect that is not
    drive-like leads pairs of its own, held to beat the first effect too."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    names = B.case_plan(18, 1930)[8]
    assert names == ("coulomb_friction", "input_saturation")
    log, *_ = B.make_case(8, 1930, names, 6.0, "gear")
    rep = diagnose(log, B.GENERATORS["gear"].model_doc(), nested=True)
    assert rep.effects[0].name == "viscous_mismatch"  # the drive-like first effect
    assert set(rep.found) == set(names), rep.found
    led = [p for p in rep.pairs if p.names[0] == "coulomb_friction" and p.names[1] == "input_saturation"]
    assert led and led[0].error_after < rep.effects[0].error_after


def test_a_play_whose_choice_blocks_hold_few_reversals_is_found_by_the_crossed_test():
    """bench 2001/1 (issue 12, thirteenth session, run CD): a dead zone beside a 0.0057 rad play. The play
    pair is the best, fitted near its width, but over the two choice blocks its t is 1.9 (< 2); fitted
    afresh on the choice blocks and scored on the fit blocks it passes too, and the pair is found."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose
    from backend.analysis.diagnosis.motor_diagnose import CROSS_FROM_T
    from backend.analysis.diagnosis.ranking import SINGLE_T

    names = B.case_plan(18, 2001)[1]
    assert names == ("input_deadzone", "backlash")
    log, *_ = B.make_case(1, 2001, names, 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert rep.found[:2] == ["input_deadzone", "backlash"], rep.found
    pair = next(p for p in rep.pairs if p.names == ("input_deadzone", "backlash"))
    assert pair.significance_reverse is not None and pair.significance_reverse >= SINGLE_T
    forward = pair.significance * np.sqrt(2.0) - pair.significance_reverse  # the choice blocks' own t
    assert CROSS_FROM_T <= forward < SINGLE_T
    assert any("backlash beside input_deadzone found by the crossed test" in w for w in rep.warnings)


def test_a_coulomb_level_beside_a_viscous_decrease_is_not_taken_for_a_stribeck_curve():
    """gear 2142/3 (issue 12, fourteenth session, run CE): a Coulomb level beside a viscous factor 0.49.
    A Stribeck curve with its velocity near the top speed falls about linearly with speed, as the
    viscous decrease does, and led; forward selection from it never tried the viscous error on top of
    the Coulomb law. That pair now competes and is found."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    names = B.case_plan(18, 2142)[3]
    assert set(names) == {"viscous_mismatch", "coulomb_friction"}
    log, *_ = B.make_case(3, 2142, names, 6.0, "gear")
    rep = diagnose(log, B.GENERATORS["gear"].model_doc(), nested=True)
    assert rep.effects[0].name == "stribeck_friction"  # the single effect that led before
    assert set(rep.found) == set(names), rep.found
    pair = next(p for p in rep.pairs if p.names == ("coulomb_friction", "viscous_mismatch"))
    assert pair.params["viscous_mismatch"]["scale"] < 0.85  # a decrease, the pair of the other reading
    assert pair.error_after < rep.effects[0].error_after


def test_a_stribeck_curve_with_its_own_viscous_term_competes_as_the_curve():
    """gear 2302/2 (issue 12, fourteenth session, at 10 s): a Stribeck curve with extra viscous friction. The pair
    Stribeck + a viscous increase (held-out error 0.00719) was objected as the curve's own term m_v (eq 4.16),
    and Coulomb + the viscous increase (0.00914) was found. The objected pair is the curve in full: when it
    predicts better than the pair chosen by a further PAIR_GAIN, the curve alone is the answer."""
    own = ("stribeck_friction", "viscous_mismatch")
    why = second_effect_objection(*own, {"scale": 1.3}, (), 0.15)
    objections = {own: why}
    ranked = [_eff("stribeck_friction", 0.0125), _eff("coulomb_friction", 0.0130)]
    pairs = [_pair(*own, 0.00719, 12.5, {"scale": 1.3}),
             _pair("coulomb_friction", "viscous_mismatch", 0.00914, 3.05, {"scale": 1.3})]
    found, _, shrink = verdict(ranked, pairs, pair_t=2.0, objections=objections)
    assert found == ["stribeck_friction"] and shrink == 1 - 0.00719
    # as before the fourteenth session, when the pair is excluded outright the Coulomb pair is taken
    assert verdict(ranked, pairs, pair_t=2.0, objections={own: "some other objection"})[0] == \
        ["coulomb_friction", "viscous_mismatch"]
    # the pair chosen stays where the curve in full predicts about as well (bench 2012/13: Stribeck + a play,
    # 0.01812, beside the curve with its m_v, 0.01811), or where the curve's own term is not significant
    close = [_pair(*own, 0.00900, 12.5, {"scale": 1.3}), pairs[1]]
    assert verdict(ranked, close, pair_t=2.0, objections=objections)[0] == ["coulomb_friction", "viscous_mismatch"]
    play = [_pair(*own, 0.01811, 2.88, {"scale": 1.19}),
            _pair("stribeck_friction", "backlash", 0.01812, 3.23, {"head_inertia_fraction": 0.3})]
    ranked2 = [_eff("stribeck_friction", 0.0241)]
    assert verdict(ranked2, play, pair_t=2.0, objections=objections)[0] == ["stribeck_friction", "backlash"]
    weak = [_pair(*own, 0.00719, 1.5, {"scale": 1.3}), pairs[1]]
    assert verdict(ranked, weak, pair_t=2.0, objections=objections)[0] == ["coulomb_friction", "viscous_mismatch"]


def test_a_coulomb_level_gives_way_to_a_stribeck_curve_with_a_breakaway_shape():
    """bench 2200/3 (issue 12, fourteenth session, run CF): Stribeck + a 500-count head encoder. The pair with the
    curve was fitted at the true levels (static 2.8 x Coulomb, velocity 40 rad/s) and predicted 2.7 % better than
    Coulomb + the grid, which the parsimony penalty chose. A curve with a breakaway's shape takes the level's place;
    one that only stands in for a level (velocity near the top speed, static near the level) does not."""
    from backend.analysis.diagnosis.motor_diagnose import _breakaway_by_shape, hump_shape

    w_top = 800.0
    hump = {"coulomb_nm": 5.02e-5, "static_nm": 1.40e-4, "stribeck_velocity_rad_s": 39.6}
    flat = {"coulomb_nm": 5.02e-5, "static_nm": 6.0e-5, "stribeck_velocity_rad_s": 400.0}
    assert hump_shape(hump, w_top) and not hump_shape(flat, w_top)
    assert not hump_shape({**hump, "stribeck_velocity_rad_s": 200.0}, w_top)  # a quarter of the top speed
    ranked = [_eff("coulomb_friction", 0.0347), _eff("stribeck_friction", 0.0345)]
    grid = {"counts_per_rev": 500.0, "location": "head"}
    pairs = [_pair("stribeck_friction", "encoder_quantization", 0.03012, 2.12, grid),
             _pair("coulomb_friction", "encoder_quantization", 0.03094, 3.93, grid)]
    pairs[0].params["stribeck_friction"] = hump
    found, shrink, note = _breakaway_by_shape(["coulomb_friction", "encoder_quantization"], pairs[1].shrink,
                                              ranked, pairs, {}, w_top)
    assert found == ["stribeck_friction", "encoder_quantization"] and shrink == pairs[0].shrink
    assert "breakaway's shape" in note
    pairs[0].params["stribeck_friction"] = flat
    assert _breakaway_by_shape(["coulomb_friction", "encoder_quantization"], 0.5, ranked, pairs, {}, w_top)[0] == \
        ["coulomb_friction", "encoder_quantization"]
    # not where the curve's pair is objected, nor where it predicts worse
    pairs[0].params["stribeck_friction"] = hump
    objected = {("stribeck_friction", "encoder_quantization"): "some objection"}
    assert _breakaway_by_shape(["coulomb_friction", "encoder_quantization"], 0.5, ranked, pairs, objected,
                               w_top)[0][0] == "coulomb_friction"
    worse = [pairs[0].model_copy(update={"error_after": 0.0320}), pairs[1]]
    assert _breakaway_by_shape(["coulomb_friction", "encoder_quantization"], 0.5, ranked, worse, {}, w_top)[0][0] == \
        "coulomb_friction"


def test_a_coulomb_level_put_in_place_of_a_stand_in_curve_beside_a_lead_must_hold_as_a_pair():
    """bench 2402/14 (issue 12, fifteenth session, run CG): a delay + cogging. The predictions chose delay +
    Stribeck (a curve with a kinetic level of 8e-7 N m: only a catch near zero speed); the detent was read off
    the torque balance, which showed no breakaway beside it, and the veto put a Coulomb level in the curve's place.
    The pair delay + Coulomb has t = -5.8: neither law is supported, the friction is dropped."""
    from backend.analysis.diagnosis.motor_diagnose import _replaced_law_beside_lead

    found = ["input_delay", "coulomb_friction"]
    pairs = [_pair("input_delay", "stribeck_friction", 0.02741, 3.88, {}),
             _pair("input_delay", "coulomb_friction", 0.09123, -5.8, {})]
    warnings: list[str] = []
    assert _replaced_law_beside_lead(found, True, pairs, {}, warnings) == ["input_delay"]
    assert "coulomb_friction dropped" in warnings[0] and "t = -5.8" in warnings[0]
    # kept where the Coulomb pair holds on its own, where the veto did not act, or where the friction leads
    strong = [pairs[0], _pair("input_delay", "coulomb_friction", 0.03, 4.1, {})]
    assert _replaced_law_beside_lead(found, True, strong, {}, []) == found
    assert _replaced_law_beside_lead(found, False, pairs, {}, []) == found
    lead = ["coulomb_friction", "input_delay"]
    assert _replaced_law_beside_lead(lead, True, pairs, {}, []) == lead
    # an objected Coulomb pair does not hold, whatever its t
    objected = {("input_delay", "coulomb_friction"): "some objection"}
    assert _replaced_law_beside_lead(found, True, strong, objected, []) == ["input_delay"]


def test_a_stribeck_curve_without_a_breakaway_beside_a_play_gives_way_to_the_coulomb_level():
    """bench 2220/14 (issue 12, run CF; looked at in the fifteenth session): Coulomb friction + a play answered
    Stribeck + play. The curve was a level with a slope (static 1.05 x the level, Stribeck velocity 550 rad/s, near
    the top speed) and predicted 11 % better than the Coulomb pair, which holds on its own (t = 16.0). A true curve
    with a slow breakaway stays; so does a curve whose level predicts far worse (bench 2012/13: Stribeck + play,
    107 rad/s, the Coulomb pair 3.4 x the curve's error)."""
    from backend.analysis.diagnosis.motor_diagnose import _level_without_breakaway

    w_top = 800.0
    play = {"width_head_rad": 0.011, "head_inertia_fraction": 0.33}
    pairs = [_pair("stribeck_friction", "backlash", 0.01273, 12.95, play),
             _pair("coulomb_friction", "backlash", 0.01431, 16.01, play)]
    pairs[0].params["stribeck_friction"] = {"coulomb_nm": 4.34e-4, "static_nm": 4.55e-4,
                                            "stribeck_velocity_rad_s": 550.4}
    found, shrink, note = _level_without_breakaway(["stribeck_friction", "backlash"], pairs[0].shrink, pairs, {}, w_top)
    assert found == ["coulomb_friction", "backlash"] and shrink == pairs[1].shrink
    assert "no breakaway's shape" in note and "t = 16.0" in note
    # bench 2022/14 (a true curve beside a saturation: 0.145 of the top speed, static 2.48 x the level, the level
    # 8 % worse) stays: the fifteenth session's form of the rule replaced it
    near = {"coulomb_nm": 1.36e-4, "static_nm": 3.37e-4, "stribeck_velocity_rad_s": 0.145 * w_top}
    assert _level_without_breakaway(["stribeck_friction", "backlash"], 0.5, [
        pairs[0].model_copy(update={"params": {"stribeck_friction": near, "backlash": play}}), pairs[1]], {},
        w_top)[0][0] == "stribeck_friction"
    # a breakaway's shape stays, as does a curve whose level predicts far worse, or a level that is objected
    hump = {"coulomb_nm": 1.4e-4, "static_nm": 5.0e-4, "stribeck_velocity_rad_s": 40.0}
    kept = [pairs[0].model_copy(update={"params": {"stribeck_friction": hump, "backlash": play}}), pairs[1]]
    assert _level_without_breakaway(["stribeck_friction", "backlash"], 0.5, kept, {}, w_top)[0][0] == \
        "stribeck_friction"
    worse = [pairs[0], pairs[1].model_copy(update={"error_after": 3.4 * 0.01273})]
    assert _level_without_breakaway(["stribeck_friction", "backlash"], 0.5, worse, {}, w_top)[0][0] == \
        "stribeck_friction"
    objected = {("coulomb_friction", "backlash"): "some objection"}
    assert _level_without_breakaway(["stribeck_friction", "backlash"], 0.5, pairs, objected, w_top)[0][0] == \
        "stribeck_friction"
    weak = [pairs[0], pairs[1].model_copy(update={"significance": 1.5})]
    assert _level_without_breakaway(["stribeck_friction", "backlash"], 0.5, weak, {}, w_top)[0][0] == \
        "stribeck_friction"


def test_a_stribeck_curve_alone_spanning_the_speed_range_gives_way_to_coulomb_and_a_viscous_decrease():
    """gear 3302/37 (issue 12, seventeenth session, run CK): Coulomb friction + a viscous friction 0.64 x the
    model's answered as a Stribeck curve alone: static 1.74 x the level, Stribeck velocity 590 rad/s = 0.70 of the
    top motor speed (a level with a falling slope), 3 % worse than the Coulomb + viscous pair (t = 11.3, scale
    0.675). A curve with a breakaway's velocity stays, as does the curve where the pair is weak, objected, predicts
    far worse, or raises the viscous friction (a slope the curve cannot have)."""
    from backend.analysis.diagnosis.motor_diagnose import _level_and_slope

    w_top = 843.0
    wide = {"coulomb_nm": 1.176e-4, "static_nm": 2.049e-4, "stribeck_velocity_rad_s": 590.3}
    curve = EffectResult(name="stribeck_friction", params=wide, error_before=1.0, error_after=0.003358,
                         shrink=1 - 0.003358)
    pairs = [_pair("coulomb_friction", "viscous_mismatch", 0.003262, 11.28, {"scale": 0.675})]
    found, shrink, note = _level_and_slope(["stribeck_friction"], curve.shrink, [curve], pairs, {}, w_top)
    assert found == ["coulomb_friction", "viscous_mismatch"] and shrink == pairs[0].shrink
    assert "0.700 of the top motor speed" in note and "t = 11.3" in note

    def stay(**kw):
        return _level_and_slope(["stribeck_friction"], 0.5, [kw.get("curve", curve)], kw.get("pairs", pairs),
                                kw.get("objections", {}), w_top)[0]

    hump = curve.model_copy(update={"params": {**wide, "stribeck_velocity_rad_s": 0.2 * w_top}})
    assert stay(curve=hump) == ["stribeck_friction"]
    assert stay(pairs=[pairs[0].model_copy(update={"significance": 1.5})]) == ["stribeck_friction"]
    assert stay(objections={("coulomb_friction", "viscous_mismatch"): "x"}) == ["stribeck_friction"]
    assert stay(pairs=[pairs[0].model_copy(update={"error_after": 1.4 * 0.003358})]) == ["stribeck_friction"]
    assert stay(pairs=[_pair("coulomb_friction", "viscous_mismatch", 0.003262, 11.28, {"scale": 1.3})]) == \
        ["stribeck_friction"]
    # a pair answer is _level_without_breakaway's, not this rule's
    assert _level_and_slope(["stribeck_friction", "backlash"], 0.5, [curve], pairs, {}, w_top)[0] == \
        ["stribeck_friction", "backlash"]
