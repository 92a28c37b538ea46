"""CLI contract and a small blind benchmark."""

from __future__ import annotations

import json

import pytest

from backend.analysis.diagnosis.benchmark import case_plan, make_case, wilson
from backend.cli import main
from sim.effects import make_effect

from .conftest import sim_log


def test_diagnose_json_contract(tmp_path, capsys, model_doc):
    log = sim_log(make_effect("input_delay", delay_s=0.005), n=3000)
    names = list(log)
    (tmp_path / "log.csv").write_text(",".join(names) + "\n" + "\n".join(
        ",".join(repr(float(log[n][k])) for n in names) for k in range(len(log["t_s"]))))
    (tmp_path / "m.json").write_text(json.dumps(model_doc))
    rc = main(["diagnose", str(tmp_path / "log.csv"), "--model", str(tmp_path / "m.json"), "--json", "--quiet",
               "--out", str(tmp_path / "out")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"metric", "gap", "effects"} <= set(doc)
    first = doc["effects"][0]
    assert first["name"] == "input_delay"
    assert {"name", "params", "error_before", "error_after", "shrink"} <= set(first)
    assert abs(first["shrink"] - (1 - first["error_after"] / first["error_before"])) < 1e-9
    assert (tmp_path / "out" / "diagnosis_theta_rad.png").exists()


def test_plan_is_deterministic_and_has_no_nested_pair():
    assert case_plan(12, 3) == case_plan(12, 3)
    assert all(set(p) != {"coulomb_friction", "stribeck_friction"} for p in case_plan(40, 0))


def test_wilson_interval():
    r = wilson(9, 10)
    assert r.rate == 0.9 and r.lo == pytest.approx(0.5958, abs=1e-3) and r.hi == pytest.approx(0.9821, abs=1e-3)
    assert wilson(0, 5).lo == 0.0 and wilson(5, 5).hi == 1.0


def test_benchmark_plant_is_independent_of_the_fitters_simulator():
    import backend.analysis.diagnosis.bench_plant as bp

    src = open(bp.__file__).read()
    for mod in ("sim.plant", "sim.kernel", "sim.effects", "sim.params", "NOMINAL"):
        assert f"import {mod}" not in src and f"from {mod}" not in src and f"{mod} import" not in src
    log, effects, drive, _, _ = make_case(0, 5, ("coulomb_friction",), duration_s=1.0)
    assert set(log) == {"t_s", "voltage_v", "current_a", "theta_rad"} and len(log["t_s"]) == 500
    off = [drive[k] / bp.DATASHEET[k] for k in ("resistance_ohm", "inertia_kg_m2")]
    assert all(0.9 <= x <= 1.1 for x in off) and off != [1.0, 1.0]


def test_a_refused_case_is_a_miss_with_its_reason_not_the_end_of_the_benchmark(monkeypatch):
    from backend.analysis.diagnosis import benchmark, engine

    def refuse(*_a, **_k):
        raise ValueError("run at rows 0..45 has only 46 samples")

    monkeypatch.setattr(engine, "diagnose", refuse)
    r = benchmark.run_case((3, 7, ("coulomb_friction",), 1.0, "bench"))
    assert not r.correct and r.found == [] and r.top1 == "nothing" and "46 samples" in r.error
    assert r.true_params["coulomb_friction"] and r.true_params["drive_off_nominal"]


def test_a_detent_behind_a_coarse_encoder_is_marked_unresolvable_and_scored_beside_the_strict_score():
    from api_schema.diagnosis import BenchmarkCase
    from backend.analysis.diagnosis.benchmark import _score, unresolvable

    # bench 2601/0 (run CH): p = 10 behind 360 head counts through 297:1, 5.18 rad a count at the motor
    why = unresolvable({"cogging_torque": {"periods_per_rev": 10.0}, "encoder_quantization":
                        {"counts_per_rev": 360.0, "location": "head"}}, 297.0)
    assert "5.18 rad" in why and "quarter period" in why
    # on the motor shaft the same encoder places it (2 pi / 360 x 10 = 0.17 rad < pi / 2); gear_plant's key names
    assert unresolvable({"cogging_torque": {"periods_per_rev": 10.0}, "encoder_quantization":
                         {"counts_per_rev": 360.0, "location": "motor"}}, 297.0) == ""
    assert unresolvable({"cogging_torque": {"per_rev": 3.0}, "encoder_quantization": {"counts": 2048.0}}, 297.0)
    assert unresolvable({"cogging_torque": {"per_rev": 3.0}}, 297.0) == ""

    def case(i, truth, correct, why=""):
        return BenchmarkCase(index=i, seed=1, true_effects=truth, true_params={}, found=[], top1="nothing",
                             correct=correct, shrink=0.0, excitation="", current_noise_a=0.0, unresolvable=why)

    s = _score([case(0, ["a", "b"], True), case(1, ["a", "c"], False, "coarse"), case(2, ["b", "c"], False),
                case(3, ["a"], True)], 1)
    assert (s.pair_both_found.k, s.pair_both_found.n) == (1, 3)  # the strict score keeps every pair
    assert (s.pair_both_found_resolvable.k, s.pair_both_found_resolvable.n) == (1, 2)
