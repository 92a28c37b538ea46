"""``laseralign bench live``: cases drawn from the seed alone, a small run over the CLI (clean JSON
on stdout, progress on stderr), figures that add up (no timing thresholds: speed is the bench's)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from backend.bench import live


def test_cases_are_a_machine_at_the_distance_and_depend_on_the_seed_only():
    a, b = live.draw_case(7, 4, 6.0), live.draw_case(7, 4, 6.0)
    assert a["feet"] == b["feet"] and a["feet"] != live.draw_case(8, 4, 6.0)["feet"]
    xy = np.array([[f["x_mm"], f["y_mm"]] for f in a["feet"]])
    centre = xy.mean(axis=0)
    assert 0.9 * 6000 - 1 <= math.hypot(*centre) <= 1.1 * 6000 + 1
    sides = sorted(np.hypot(*(xy - np.roll(xy, 1, axis=0)).T))
    assert sides[0] == pytest.approx(sides[1]) and sides[2] == pytest.approx(sides[3])  # a rectangle
    assert len(live.draw_case(7, 6, 6.0)["feet"]) == 6


def test_a_small_bench_over_the_cli():
    r = subprocess.run([sys.executable, "-m", "backend.cli", "bench", "live", "--detectors", "3", "--cases", "1",
                        "--first-seed", "500", "--duration-s", "3", "--revisits", "2", "--distance-m", "5",
                        "--plant-spread", "0", "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "case 1/1" in r.stderr
    assert out["fresh_seeds"] is True and out["seeds"] == "500..500"
    assert out["all_feet_live_rate"] == 1.0
    assert out["revisits"] == 2 and out["revisit_found_rate"] == 1.0
    assert out["refreshes"] >= 3 and out["cycle_median_s"] <= out["cycle_p95_s"] <= out["cycle_max_s"]
    assert len(out["per_foot_refresh_median_s"]) == 3
    case = out["per_case"][0]
    assert case["job_cycle_s"] == pytest.approx(out["cycle_median_s"], rel=0.25)
    assert out["height_error_max_mm"] < 0.05  # the cycle measures right, too


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="--detectors"):
        live.run(detectors=9)
    with pytest.raises(ValueError, match="--detector must"):
        live.run(detector="slow")
