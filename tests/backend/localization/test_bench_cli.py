"""``laseralign bench localize --json`` prints the contract's fields."""

import json

from backend.cli import main

FIELDS = {"median_s", "p95_s", "success_rate", "false_detections", "median_align_error_mm",
          "median_distance_error_pct", "lower_bound_s"}


def test_bench_localize_json_has_the_contract_fields(capsys):
    assert main(["bench", "localize", "--distance-m", "10", "--prior", "grid", "--detector", "fast",
                 "--trials", "2", "--seed", "1", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert FIELDS <= set(out)
    assert out["success_rate"] == 1.0 and out["false_detections"] == 0
