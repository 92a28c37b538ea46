"""Cogging found from the torque balance on held-out blocks (detent.detent_evidence): fitted on one
part of a log of the independent gear_plant (its own integrator, a compliant gear, a third
harmonic), tested on another; not found without a detent torque, with friction or an
angle-independent disturbance outside the catalog, nor when the held-out part has no cogging."""

import numpy as np
import pytest

from backend.analysis.diagnosis import gear_plant as GP
from backend.analysis.diagnosis.detent import CROSSED_T, detent_evidence, friction_law, law_beside_detent
from backend.analysis.diagnosis.logio import log_from_arrays, parse_model
from backend.analysis.diagnosis.motor import drive_from_model
from backend.analysis.diagnosis.motor_data import MotorData

COG = {"torque_nm": 2.0e-4, "per_rev": 7, "phase": 2.0, "third": 0.15}


def _data(effects: dict, seed: int = 3, duration_s: float = 4.0) -> tuple[MotorData, object]:
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s / GP.DT_S)) * GP.DT_S
    # slow sines through zero and a few steps: the motor crawls at each crossing
    u = 1.3 * np.sin(2 * np.pi * 0.7 * t) + 0.8 * np.sign(np.sin(2 * np.pi * 1.3 * t + 0.4))
    drive = GP.true_drive(rng, spread=0.05)
    log = GP.simulate(u, drive, effects, rng, current_noise_a=0.003)
    data = MotorData.from_log(log_from_arrays(log, source="gear"))
    return data, drive_from_model(parse_model(GP.model_doc()))


def _halves(data):
    n = len(data)
    return [(0, n // 2)], [(n // 2, n)]


def test_a_detent_torque_fitted_on_one_half_predicts_the_other():
    data, drive = _data({"cogging_torque": COG})
    fit, held = _halves(data)
    ev = detent_evidence(data, fit, data, held, drive)
    assert ev["found"] == "yes", ev
    assert ev["periods_per_rev"] == COG["per_rev"]
    assert 0.5 < ev["beta"] < 2.0 and ev["t"] > 4.0
    # crossed: fitted on the held-out half at the same period count, it predicts the first half too
    assert ev["t_reverse"] > 4.0 and 0.5 < ev["beta_crossed"] < 2.0 and ev["t_crossed"] > CROSSED_T
    # gear_plant subtracts its detent torque, the kernel's convention adds A sin(p theta + phase)
    assert np.angle(np.exp(1j * (ev["phase_rad"] - COG["phase"] - np.pi))) == pytest.approx(0.0, abs=0.6)
    assert "repeats 7 times per motor turn" in ev["evidence"]


@pytest.mark.parametrize("effects", [
    {},
    {"coulomb_friction": {"level_nm": 3e-4}},
    {"stribeck_friction": {"kinetic_nm": 1.5e-4, "breakaway_ratio": 3.0, "decay_rad_s": 40.0, "extra_viscous": 0.1}},
    {"external_torque": {"torque_nm": 8e-4, "hz": (6.3, 15.1)}},
], ids=["nominal", "coulomb", "stribeck", "external_torque"])
def test_no_detent_torque_is_found_without_one(effects):
    data, drive = _data(effects)
    fit, held = _halves(data)
    ev = detent_evidence(data, fit, data, held, drive)
    assert ev["found"] == "no", ev
    assert ev.get("t_crossed", 0.0) < CROSSED_T, ev


def test_a_detent_torque_that_does_not_carry_to_the_held_out_data_is_not_found():
    """The held-out step is what decides: fitted on a log with cogging, tested on one without."""
    with_cog, drive = _data({"cogging_torque": COG})
    without, _ = _data({}, seed=4)
    fit, _ = _halves(with_cog)
    _, held = _halves(without)
    assert detent_evidence(with_cog, fit, with_cog, fit, drive)["found"] == "yes"  # in-sample it looks real
    ev = detent_evidence(with_cog, fit, without, held, drive)
    assert ev["found"] == "no" and abs(ev["beta"]) < 0.5, ev


def test_without_current_or_with_a_coarse_encoder_nothing_is_read():
    data, drive = _data({"cogging_torque": COG}, duration_s=2.0)
    fit, held = _halves(data)
    data.has_current = False
    ev = detent_evidence(data, fit, data, held, drive)
    assert ev["found"] == "no" and "current_a" in ev["reason"]
    # 64 counts at the head of the 297:1 gear: 29 rad a step at the motor, no period count can be placed;
    # 2048: 0.91 rad, one period per motor turn (a quarter of it is 1.57 rad), the true 7 cannot
    for counts, p_max in ((64, 0), (2048, 1)):
        coarse, drive = _data({"cogging_torque": COG, "encoder_quantization": {"counts": counts}}, duration_s=2.0)
        ev = detent_evidence(coarse, fit, coarse, held, drive)
        assert ev["found"] == "no" and ev["max_periods_resolved"] == p_max, ev
        assert ev.get("not_identifiable") == ("yes" if p_max == 0 else None)
        assert ev["reading_step_motor_rad"] == pytest.approx(2 * np.pi * drive.gear_ratio / counts, rel=0.01)
        assert "cannot be placed" in ev["reason"] and f"{4 * drive.gear_ratio:.0f} for p = 1" in ev["reason"]


def test_a_cogging_the_predictor_missed_or_took_for_stribeck_is_found_from_the_torque_balance():
    """End to end on two benchmark cases of the independent bench plant (cogging alone, a second
    harmonic the predictor's pure sine does not have). 460/13: the short-horizon predictions leave
    it "nothing" (t ~ 1); 621/3: the predictor leads with Stribeck friction, which adds nothing
    beside the detent torque and is dropped (or first replaced by a Coulomb level beside the detent,
    ``law_beside_detent``, and that dropped: on this machine, eleventh session, 4a0b2e5 took that path)."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    for seed, index in ((460, 13), (621, 3)):
        log, *_ = B.make_case(index, seed, ("cogging_torque",), 6.0, "bench")
        rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
        assert rep.found == ["cogging_torque"], (seed, index, rep.found)
        assert rep.cogging["found"] == "yes" and rep.cogging["beta"] > 0.5
        assert any("found from the torque balance" in w for w in rep.warnings)
        if (seed, index) == (621, 3):  # the friction lead goes: dropped, or replaced by Coulomb and that dropped
            assert any(w.startswith(("stribeck_friction dropped", "coulomb_friction dropped")) for w in rep.warnings)


def _rows(friction, seed: int, n: int = 6000, p: int = 6):
    """Torque-balance rows (theta_m, w, dw/dt, i, y, cluster) of a motor sweeping slowly through
    zero speed with a detent torque and a dry friction ``friction(w)``: y = T_cog - T_fric + noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 2e-3
    w = 300.0 * np.sin(2 * np.pi * 0.4 * t) + 40.0 * np.sin(2 * np.pi * 3.1 * t)
    th = np.cumsum(w) * 2e-3
    acc = np.gradient(w, 2e-3)
    cog = 2e-4 * (np.sin(p * th + 1.0) + 0.2 * np.sin(2 * p * th + 2.0))
    y = cog - friction(w) + rng.normal(0.0, 3e-5, n)
    return th, w, acc, np.zeros(n), y, np.arange(n) // 25


@pytest.mark.parametrize(("law", "friction"), [
    ("coulomb_friction", lambda w: 1.5e-4 * np.sign(w)),
    ("stribeck_friction", lambda w: (1.0e-4 + 2.5e-4 * np.exp(-((w / 30.0) ** 2))) * np.sign(w)),
], ids=["coulomb", "stribeck"])
def test_the_friction_law_beside_a_detent_is_read_from_the_torque_balance(law, friction):
    """The breakaway column is chosen on one half and tested on the other beside the fixed detent."""
    fit, held = _rows(friction, 1), _rows(friction, 2)
    out = friction_law(fit, held, 6)
    assert out["friction_law"] == law, out
    if law == "stribeck_friction":
        assert out["breakaway_t"] > 4 and 15.0 < out["stribeck_velocity_rad_s"] < 60.0
        assert out["breakaway_nm"] == pytest.approx(2.5e-4, rel=0.3)


def test_a_breakaway_the_torque_balance_does_not_show_is_replaced_by_a_coulomb_level():
    detent = {"friction_law": "coulomb_friction", "breakaway_t": 0.4}
    found, why = law_beside_detent(["stribeck_friction", "backlash"], detent, {"coulomb_friction", "backlash"})
    assert found == ["coulomb_friction", "backlash"] and why.startswith("stribeck_friction replaced by coulomb")
    assert law_beside_detent(["stribeck_friction"], detent, {"stribeck_friction"}) == (["stribeck_friction"], "")
    assert law_beside_detent(["backlash"], {}, {"coulomb_friction"}) == (["backlash"], "")
    # one way only: a breakaway in the torque balance does not turn a Coulomb level into a Stribeck curve
    hump = {"friction_law": "stribeck_friction", "breakaway_t": 5.0}
    both = {"coulomb_friction", "stribeck_friction"}
    assert law_beside_detent(["coulomb_friction"], hump, both) == (["coulomb_friction"], "")
    assert law_beside_detent(["stribeck_friction"], hump, both) == (["stribeck_friction"], "")


def test_coulomb_beside_cogging_is_not_reported_as_stribeck():
    """Bench 672/7 (Coulomb + cogging): the short-horizon predictions preferred a Stribeck curve (its
    breakaway stands in for the detent that holds the motor) until the law was read off the torque
    balance beside the detent."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(7, 672, ("coulomb_friction", "cogging_torque"), 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert rep.found == ["coulomb_friction", "cogging_torque"], rep.found
    assert rep.cogging["friction_law"] == "coulomb_friction"
    assert any(w.startswith("stribeck_friction replaced by coulomb_friction") for w in rep.warnings)


def test_a_detent_the_forward_test_misses_is_found_crossed():
    """Bench 680/15 (cogging alone, period 7): fitted on a few slow crossings of the fit blocks the
    detent torque's held-out scale is below 0.5 (t < 4); with the blocks' roles swapped as well it
    is found."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.detent import MIN_T
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(15, 680, ("cogging_torque",), 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert rep.found == ["cogging_torque"], rep.found
    assert rep.cogging["periods_per_rev"] == 7
    assert rep.cogging["t"] < MIN_T and rep.cogging["t_crossed"] >= CROSSED_T, rep.cogging
    assert "crossed" in rep.cogging["evidence"]


def test_a_detent_at_a_period_count_the_fit_blocks_did_not_choose_is_found_by_the_scan():
    """Bench 681/9 (cogging alone, period 9): the fit blocks' few slow crossings favour another
    period count (share 0.13 at p = 9), so neither the forward nor the crossed test at that count
    finds it; the crossed test at every period count does, at p = 9."""
    from backend.analysis.diagnosis import benchmark as B
    from backend.analysis.diagnosis.detent import SCAN_T
    from backend.analysis.diagnosis.engine import diagnose

    log, *_ = B.make_case(9, 681, ("cogging_torque",), 6.0, "bench")
    rep = diagnose(log, B.GENERATORS["bench"].model_doc(), nested=True)
    assert rep.found == ["cogging_torque"], rep.found
    assert rep.cogging["found_by"] == "scan" and rep.cogging["periods_per_rev"] == 9, rep.cogging
    assert rep.cogging["t_scan"] >= SCAN_T and "scan over period counts" in rep.cogging["evidence"]


def test_a_few_wild_torque_samples_do_not_drown_the_held_out_detent():
    """Huber weights in the detent test (fifteenth session): where a detent catches and releases the motor, a
    few samples carry most of the torque-balance residual. Current spikes of 1 A in 2 % of the held-out half
    leave the held-out t near its clean value (6.3 -> 5.9 on this log); the plain least squares lost two thirds
    of it (6.3 -> 2.0)."""
    import dataclasses

    from backend.analysis.diagnosis.cogging import huber_weights

    data, drive = _data({"cogging_torque": COG})
    fit, held = _halves(data)
    clean = detent_evidence(data, fit, data, held, drive)
    n, rng = len(data), np.random.default_rng(3)
    spikes = rng.choice(np.arange(n // 2, n), n // 100, replace=False)
    current = data.current_a.copy()
    current[spikes] += 1.0 * rng.choice([-1.0, 1.0], len(spikes))
    spiked = dataclasses.replace(data, current_a=current)
    ev = detent_evidence(spiked, fit, spiked, held, drive)
    assert ev["found"] == "yes" and ev["periods_per_rev"] == COG["per_rev"], ev
    assert ev["t"] > 0.8 * clean["t"], (ev["t"], clean["t"])
    # the weights themselves: outliers of a straight line weigh little, the rest fully
    x = np.column_stack([np.ones(200), np.linspace(0.0, 1.0, 200)])
    y = x @ [1.0, 2.0] + 0.01 * np.random.default_rng(1).standard_normal(200)
    y[[10, 50, 150]] += 1.0
    h = huber_weights(x, y, np.ones(200))
    assert h[[10, 50, 150]].max() < 0.05 and np.median(h) == 1.0
