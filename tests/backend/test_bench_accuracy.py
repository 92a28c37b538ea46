"""``laseralign bench accuracy``: the independent truth and a few unattended jobs (no timing)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from backend.analysis.flatness import fit_minimum_zone
from backend.bench import accuracy


@pytest.mark.parametrize("seed", range(5))
def test_brute_force_truth_equals_the_minimum_zone_lp(seed):
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0, 10_000, 10), rng.uniform(0, 10_000, 10)
    h = 0.3 * rng.standard_normal(10) + 2e-7 * (x - 5000) * (y - 5000)  # twisted: 2-2 contacts possible
    assert accuracy.true_minimum_zone_mm(x, y, h) == pytest.approx(fit_minimum_zone(x, y, h).width_mm, abs=1e-9)


def test_wilson_interval():
    lo, hi = accuracy.wilson_interval(48, 50)
    assert lo < 0.96 < hi and 0.85 < lo < 0.9
    assert accuracy.wilson_interval(50, 50)[1] == pytest.approx(1.0)


def test_a_few_unattended_jobs_report_coverage_against_the_surface_truth():
    out = accuracy.run(floor="workshop", jobs=2, seed=99, n_samples=100)
    for key in ("coverage", "coverage_ci95", "rms_error_mm", "median_expanded_uncertainty_mm", "ratio_u_to_rms",
                "median_budget_mm", "jobs_failed"):
        assert key in out
    assert out["jobs"] == 2 and out["jobs_failed"] == 0
    assert 0.0 <= out["coverage"] <= 1.0 and out["coverage_ci95"][0] <= out["coverage"] <= out["coverage_ci95"][1]
    assert 0.0 < out["rms_error_mm"] < 0.1 and 0.0 < out["median_expanded_uncertainty_mm"] < 0.1
    assert out["median_budget_mm"]["repeatability"] > 0 and "placement" in out["median_budget_mm"]


def test_cli_rejects_an_unknown_floor():
    r = subprocess.run([sys.executable, "-m", "backend.cli", "bench", "accuracy", "--floor", "moon", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "moon" in r.stderr
    assert not r.stdout.strip() or json.loads(r.stdout) is None
