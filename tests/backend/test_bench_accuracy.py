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


def test_ratio_interval_brackets_the_ratio_and_narrows_with_more_jobs():
    rng = np.random.default_rng(1)
    err, big_u = rng.normal(0, 0.004, 400), np.full(400, 0.009)
    ratio = 0.009 / np.sqrt(np.mean(err**2))
    lo, hi = accuracy.ratio_interval(err, big_u)
    lo50, hi50 = accuracy.ratio_interval(err[:50], big_u[:50])
    assert lo < ratio < hi and hi - lo < 0.6 * (hi50 - lo50)
    assert accuracy.ratio_interval(err, big_u) == [lo, hi]  # seeded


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


def test_truth_breakdown_splits_the_error_by_term():
    """A world whose only disturbance is a drift: the reported heights are the surface at the
    placed points minus the drift (the simulator's convention, h = -v, the spot rising with the
    plane); the split must give placement + drift and leave nothing for repeatability."""
    from types import SimpleNamespace

    from backend.bench.accuracy_truth import point_truth
    from sim.surfaces import Plane, Surface

    surface = Surface((Plane(0.5, -0.2, 0.0),))
    drift = SimpleNamespace(height_mm=lambda t: 1e-4 * np.asarray(t, float))
    world = SimpleNamespace(surface=surface, floor_sim=SimpleNamespace(
        drift=drift, floor=SimpleNamespace(tilt=None, psd=None)))
    ok = [SimpleNamespace(index=i, x_mm=1000.0 * i, y_mm=500.0 * i) for i in range(3)]
    placed = {i: (SimpleNamespace(x_mm=1000.0 * i + 3.0, y_mm=500.0 * i - 2.0), None) for i in range(3)}
    stats = {str(i): {"t_s": 10.0 + 30.0 * i} for i in range(3)}
    px, py = np.array([3.0, 1003.0, 2003.0]), np.array([-2.0, 498.0, 998.0])
    t = np.array([10.0, 40.0, 70.0])
    h = surface.height_mm(px, py) - drift.height_mm(t)
    estimate = -1e-4 * (t - 10.0) * 0.9  # the job's correction caught 90 % of it
    real = point_truth(world, ok, placed, stats, 10.0, estimate, h - estimate)
    assert real["placement"] == pytest.approx(surface.height_mm(px, py) - surface.height_mm(px - [3.0] * 3,
                                                                                                py + 2.0))
    assert real["drift"] == pytest.approx(-0.1 * 1e-4 * (t - 10.0))
    assert real["repeatability"] == pytest.approx(np.zeros(3), abs=1e-12)


def test_breakdown_of_one_job_compares_every_term_with_the_truth():
    out = accuracy.run(floor="workshop", jobs=1, seed=98, n_samples=100, breakdown=True)
    tv = out["truth_vs_budget"]
    assert set(tv) == {"repeatability", "drift", "placement", "psd_linearity", "detector_tilt", "psd_scale"}
    for term in ("repeatability", "placement", "detector_tilt"):
        assert tv[term]["real_point_rms_mm"] > 0 and tv[term]["budget_point_rms_mm"] > 0
        assert tv[term]["rms_z"] < 5  # a sign or unit slip in the split would show here
    assert 0.0 < out["subgrid_slope_mm_per_m"] < 3.0
    by = tv["repeatability"]["by_window_s"]  # every measured point under its window length
    assert sum(v["points"] for v in by.values()) == 9 and all(0 < v["rms_z"] < 5 for v in by.values())


def test_stored_u_gives_the_same_jobs_without_their_final_wander_evidence():
    out = accuracy.run(floor="clean", jobs=1, seed=97, n_samples=100, stored_u=True)
    old = out["stored_u"]
    assert set(old) == {"coverage", "coverage_ci95", "median_expanded_uncertainty_mm", "ratio_u_to_rms"}
    assert old["median_expanded_uncertainty_mm"] > 0 and out["median_expanded_uncertainty_mm"] > 0
    # the far short windows get the wander the job's later windows allow: a different U, same readings
    assert old["median_expanded_uncertainty_mm"] != pytest.approx(out["median_expanded_uncertainty_mm"], rel=1e-6)
    assert "stored_u" not in accuracy.run(floor="clean", jobs=1, seed=97, n_samples=100)
