"""Tables 6.3/6.4 regenerated from the model; the Monte Carlo map's shape and its fast model
against the simulated bench at one operating point."""

import math

import pytest

from backend.bench.localize import run as bench_run
from backend.localization.feasibility import MapSettings, feasibility_map, simulate_cell, table_6_3, table_6_4

THESIS_6_3 = {0.5: (0.800, 0.080, 7.9), 10.0: (0.040, 0.004, 157.1), 40.0: (0.010, 0.001, 628.3)}
THESIS_6_4 = {2.0: (0.79, 31.42, 0.64, 0.06), 30.0: (0.05, 2.09, 9.55, 0.96)}


def test_table_6_3_reproduces_the_thesis_columns():
    rows = {r["distance_m"]: r for r in table_6_3()}
    for d, (w, err, turn) in THESIS_6_3.items():
        assert rows[d]["max_velocity_rad_s"] == pytest.approx(w, rel=1e-3)
        assert rows[d]["angle_error_thesis_rad"] == pytest.approx(err, rel=0.05)
        assert rows[d]["full_turn_s"] == pytest.approx(turn, abs=0.05)
        assert rows[d]["angle_error_rad"] == pytest.approx(1.5 * rows[d]["angle_error_thesis_rad"], rel=1e-3)


def test_table_6_4_reproduces_the_thesis_columns():
    rows = {r["search_time_s"]: r for r in table_6_4()}
    for t, (w, v, det_ms, comm_ms) in THESIS_6_4.items():
        r = rows[t]
        assert r["omega_rad_s"] == pytest.approx(w, abs=0.005)  # printed to two decimals
        assert r["spot_speed_m_s"] == pytest.approx(v, rel=0.01)
        assert (r["max_detection_ms"], r["max_comm_delay_ms"]) == pytest.approx((det_ms, comm_ms), abs=0.01)


def test_map_covers_every_axis_and_strategy():
    m = feasibility_map("grid", MapSettings(trials=10), distances_m=(5.0, 40.0), dwells_s=(0.001, 0.05),
                        latencies_s=(0.0, 0.15), jitters_s=(0.0, 0.01))
    times = m["metrics"]["ours"]["median_s"]
    assert len(times) == 2 and len(times[0]) == 2 and len(times[0][0]) == 2 and len(times[0][0][0]) == 2
    assert set(m["metrics"]) == {"ours", "s1"}


def test_latency_costs_ours_time_but_not_accuracy():
    fast = simulate_cell(40.0, 0.05, 0.0, 0.0, "grid")["ours"]
    slow = simulate_cell(40.0, 0.05, 0.2, 0.02, "grid")["ours"]
    assert slow["median_s"] > fast["median_s"] + 0.5
    assert slow["median_beam_error_mm"] == pytest.approx(fast["median_beam_error_mm"], rel=0.3)


def test_fast_model_agrees_with_the_simulated_bench():
    sim = bench_run(distance_m=40.0, prior="grid", detector="thesis", trials=4, seed=5)
    model = simulate_cell(40.0, 0.05, 0.15, 0.01, "grid")["ours"]
    assert sim["median_s"] == pytest.approx(model["median_s"], rel=0.3)
    assert sim["success_rate"] == 1.0 and sim["false_detections"] == 0
    assert not math.isnan(sim["median_distance_error_pct"])


def test_the_fast_pass_sees_a_1_ms_detector_at_5_m_about_half_the_time():
    # on-time at 5 m in the fast pass (2.5 m speed, safety 0.95): 2 * 2 mrad / 3.8 rad/s = 1.05 ms,
    # above the 1 ms dwell, and a 2 ms beam sample falls inside it with probability 0.53
    from backend.localization.feasibility import SEARCH_RANGE_RAD
    from backend.localization.geometry import dwell_limited_speed_rad_s

    fast = float(dwell_limited_speed_rad_s(2.5, 0.002, safety=0.95))
    fast_pass_s = SEARCH_RANGE_RAD / fast
    frac = {}
    for d in (2.0, 5.0, 10.0):
        cell = simulate_cell(d, 0.001, 0.01, 0.001, "none", MapSettings(trials=4000))["ours"]
        assert cell["success_rate"] == 1.0
        frac[d] = cell
    # found in the fast pass: the whole localization is then shorter than the fast pass + 1.5 s
    assert frac[2.0]["p95_s"] < fast_pass_s + 1.5
    assert frac[10.0]["median_s"] > fast_pass_s + 1.5  # 10 m: 0.53 ms on-time < dwell, never seen
    assert frac[5.0]["median_s"] < fast_pass_s + 1.5 < frac[5.0]["p95_s"]  # the two groups
    assert frac[5.0]["mean_s"] == pytest.approx(0.47 * frac[10.0]["mean_s"] + 0.53 * frac[2.0]["mean_s"], rel=0.1)


def test_the_thesis_detector_is_never_seen_by_the_fast_pass_beyond_2_5_m():
    near = simulate_cell(2.0, 0.05, 0.15, 0.01, "none")["ours"]
    far = simulate_cell(5.0, 0.05, 0.15, 0.01, "none")["ours"]
    assert far["median_s"] > 5 * near["median_s"]


def test_model_agrees_with_the_simulation_at_a_grid_cell_of_the_fast_detector():
    from backend.bench.feasibility import run as check

    r = check(trials=2, cold_trials=0, distances_m=(5.0,), priors=("grid",), detectors=("fast",))
    (row,) = r["rows"]
    assert row["sim_success_rate"] == 1.0
    assert row["ratio_mean"] == pytest.approx(1.0, abs=0.25)
