"""CLI contract and a small blind benchmark."""

from __future__ import annotations

import json

from backend.analysis.diagnosis.benchmark import case_plan, run_benchmark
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


def test_small_blind_benchmark():
    rep = run_benchmark(cases=4, seed=5, workers=1)
    assert rep.cases == 4 and rep.single_cases + rep.pair_cases == 4
    assert rep.single_top1_accuracy >= 0.5
    assert set(rep.confusion) <= {r.true_effects[0] for r in rep.results}
