"""Issue 12: a roughly known drive, effects read off the data, 'nothing explains it', logs
without every signal, and the force-domain fit's guards (filter cutoff, standstill, signs)."""

from __future__ import annotations

import numpy as np
import pytest

from backend.analysis.diagnosis import diagnose
from backend.analysis.diagnosis.quant import quantization_evidence
from sim.effects import Rig, make_effect
from sim.params import NOMINAL
from sim.plant import Plant

from .conftest import excitation, nominal_model_doc, sim_log


def test_quantization_is_read_off_the_reading_grid():
    rng = np.random.default_rng(0)
    q = 2 * np.pi / 360
    theta = np.floor(np.cumsum(rng.normal(0, 0.01, 3000)) / q) * q
    ev = quantization_evidence(theta, [(0, 3000)], gear_ratio=297.0)
    assert ev["found"] == "yes" and ev["counts_per_rev"] == 360 and ev["location"] == "head"
    assert ev["on_grid_fraction"] > 0.99 and "360 counts per head turn" in ev["evidence"]
    assert quantization_evidence(np.cumsum(rng.normal(0, 0.01, 3000)), [(0, 3000)], 297.0)["found"] == "no"


def test_a_coarse_grid_is_read_from_a_dozen_changes():
    """A 24-count head encoder moved slowly (12 changes in 3000 samples) sits on its grid; a
    reading that holds as long but moves by arbitrary amounts does not."""
    q = 2 * np.pi / 24
    head = np.concatenate([np.linspace(0.1, 2.2, 1500), np.linspace(2.2, 0.7, 1500)])
    theta = np.floor((head + 0.05) / q) * q - 0.05
    ev = quantization_evidence(theta, [(0, 3000)], gear_ratio=297.0)
    assert 8 <= ev["n_changes"] < 20
    assert ev["found"] == "yes" and ev["counts_per_rev"] == 24 and ev["location"] == "head"
    held = np.repeat(np.cumsum(np.random.default_rng(1).uniform(0.05, 0.4, 12)), 250)
    assert quantization_evidence(held, [(0, 3000)], 297.0)["found"] == "no"


def test_a_ten_percent_wrong_drive_gives_no_spurious_effect():
    drive = NOMINAL.with_changes(resistance_ohm=NOMINAL.resistance_ohm * 1.1,
                                 torque_constant_nm_per_a=NOMINAL.torque_constant_nm_per_a * 0.92,
                                 back_emf_constant_v_s_per_rad=NOMINAL.back_emf_constant_v_s_per_rad * 0.92,
                                 inertia_kg_m2=NOMINAL.inertia_kg_m2 * 1.08)
    rig = Rig(drive=drive, effects=(make_effect("coulomb_friction", torque_nm=3e-4),
                                    make_effect("current_sensor_noise", std_a=0.003)))
    tr = Plant(rig, seed=3).run(excitation(4000))
    log = {k: tr[k] for k in ("t_s", "voltage_v", "current_a", "theta_rad")}
    rep = diagnose(log, nominal_model_doc(), n_pairs=3)
    assert rep.found == ["coulomb_friction"]
    assert rep.drive_refit["resistance_ohm"] == pytest.approx(drive.resistance_ohm, rel=0.04)
    assert rep.drive_uncertainty["resistance_ohm"] > 0


def test_an_effect_that_changes_nothing_is_not_named():
    """The gate of the verdict: a best effect whose held-out gain over the refitted nominal model
    is under 5 % or not significant gives "nothing in the catalog explains it"."""
    from api_schema.diagnosis import EffectResult
    from backend.analysis.diagnosis.ranking import verdict

    def eff(name, after):
        return EffectResult(name=name, params={}, error_before=1.0, error_after=after, shrink=1 - after)

    ranked = [eff("backlash", 0.79), eff("coulomb_friction", 0.8)]
    assert verdict(ranked, [], significance=5.0, baseline_error=0.8)[0] == []  # 1 % gain
    assert verdict(ranked, [], significance=1.0, baseline_error=0.95)[0] == []  # not significant
    assert verdict(ranked, [], significance=5.0, baseline_error=0.95)[0] == ["backlash"]


def test_a_log_without_current_is_diagnosed_with_what_it_has(model_doc):
    log = sim_log(make_effect("coulomb_friction", torque_nm=3e-4), n=3000)
    del log["current_a"]
    rep = diagnose(log, model_doc, n_pairs=1)
    assert rep.found[0] == "coulomb_friction"
    assert "current_a" not in rep.gap.signals
    assert any(s.startswith("current_sensor_offset: needs current_a") for s in rep.not_identified)
    off = next(e for e in rep.effects if e.name == "current_sensor_offset")
    assert off.shrink == pytest.approx(0.0, abs=1e-9) and "not identifiable" in off.note


def _axis_log(n=3000, dt=0.01, still=0, seed=0):
    """Mass 2 kg, viscous 3 N s/m, Coulomb 1.5 N; force from a known trajectory."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    q = 0.05 * np.sin(2 * np.pi * 0.4 * t) + 0.02 * np.sin(2 * np.pi * 1.3 * t + 1)
    if still:
        q[:still] = q[still]
    qd, qdd = np.gradient(q, dt), np.gradient(np.gradient(q, dt), dt)
    f = 2.0 * qdd + 3.0 * qd + 1.5 * np.sign(qd) * (np.abs(qd) > 1e-6) + rng.normal(0, 0.05, n)
    return {"t_s": t, "f": f, "q": q + rng.normal(0, 1e-6, n), "v": qd}


def test_linear_axis_at_100_hz_chooses_its_filter_and_speed_only_logs():
    doc = {"kind": "linear_axis", "input_column": "f", "position_column": "q", "decimation": 1,
           "drop_start_samples": 5}
    rep = diagnose(_axis_log(), doc)
    assert rep.reference["position_filter_hz"] < 50  # the 100 Hz default would be above Nyquist
    assert rep.found[0] == "coulomb_friction"
    coul = next(e for e in rep.effects if e.name == "coulomb_friction")
    assert coul.params["mass_kg"] == pytest.approx(2.0, rel=0.1) and coul.params["coulomb_n"] > 1.2
    speed = {**doc, "position_column": None, "speed_column": "v"}
    log = _axis_log()
    del log["q"]
    rep = diagnose(log, speed)
    assert rep.found[0] == "coulomb_friction"
    assert rep.not_identified and "encoder_quantization" in rep.not_identified[0]


def test_linear_axis_without_motion_identifies_nothing():
    log = _axis_log()
    log["q"] = np.full_like(log["q"], 0.1)
    with pytest.raises(ValueError, match="identifies nothing"):
        diagnose(log, {"kind": "linear_axis", "input_column": "f", "position_column": "q", "decimation": 1})


def test_the_advisor_asks_for_slow_motion_when_the_log_has_none():
    from backend.analysis.diagnosis.ranking import SLOW_MOTION, excitation_advice

    assert excitation_advice(0.01)[0].experiment == SLOW_MOTION
    assert "cogging needs slow motion" in SLOW_MOTION and excitation_advice(0.2) == []
