"""The grid's known-detector fast path (issue 13 item 2, backend/plans/fastpath.py): after the pose
is registered a point is probed at its predicted bearing; the window search runs only when the
spot is not on the PSD. Lockstep world (backend/bench/jobsim.py), no timing thresholds."""

import functools
import math

import numpy as np
import pytest

from api_schema.jobs import JobCreate, RectangularGrid, SimOperator
from backend.bench import grid as bench_grid
from backend.bench.jobsim import job_points, run_job
from backend.jobs.devices import build_world
from backend.plans.jobs import BASELINE, GridOptions
from backend.settings import Settings

TX = (-1500.0, -1500.0)


def world():
    w = build_world(Settings(sim_tx_x_mm=TX[0], sim_tx_y_mm=TX[1]))
    w.tx.telemetry_on = True
    return w


def spec(placement_error_mm=0.0, n=3, spacing_mm=2000.0):
    return JobCreate(kind="flatness_grid", unattended=True, drift_check=False, transmitter_x_mm=TX[0],
                     transmitter_y_mm=TX[1], operator=SimOperator(placement_error_mm=placement_error_mm, seed=3),
                     grid=RectangularGrid(rows=n, columns=n, spacing_x_mm=spacing_mm, spacing_y_mm=spacing_mm))


def exact_spec():
    """Detectors placed exactly on a 4 x 4 grid: the probe pays once the located points' scatter has
    brought the placement sigma from the 50 mm tolerance's 25 mm down to ~6 mm, which takes about 8
    located points (on a 3 x 3 grid the ninth point's P(on) * scan time was 0.31 s against a 0.35 s
    probe on some machines: a test on that edge failed with the last digits of the simulation)."""
    return spec(n=4, spacing_mm=1500.0)


@functools.cache
def exact_run():
    """The undisturbed exact-grid job (deterministic, read only): run once for the tests that read it."""
    return run_job(world(), exact_spec())


def relative_errors(run, w):
    meas = np.array([p.height_mm for p in run.points])
    truth = np.array([float(w.surface_height_mm(run.placements[p.index].x_mm, run.placements[p.index].y_mm))
                      for p in run.points])
    return np.abs((meas - meas[0]) - (truth - truth[0]))


def stop_docs(run):
    return {i: docs[-1][1] for i, docs in run.documents.items()}


def test_after_registration_points_are_probed_not_searched():
    run = exact_run()
    fast = run.result["fast_path"]
    assert [p.state for p in run.points] == ["measured"] * 16
    assert fast["searches"] <= 2  # the first point (wide window), perhaps the second
    # placed exactly: once the located points show it (their scatter), the probe pays and lands on the PSD
    assert fast["hit"] >= 2 and fast["miss"] == 0
    assert fast["hit"] + fast["swept"] + fast["searches"] == 16  # each point once: probed, one pass, or searched
    docs = stop_docs(run)
    assert docs[0]["searches"] == 1 and docs[0]["fast_path"] == ""
    assert all(docs[i]["searches"] == 0 for i in range(2, 16))
    assert docs[1]["fast_path"] == "swept"  # one point located: the 50 mm tolerance's P(on) does not pay
    assert docs[15]["fast_path"] == "hit"
    assert run.result["phases_s"]["search"] > 0 and run.result["phases_s"]["settle"] > 0


def test_the_baseline_searches_every_point():
    run = run_job(world(), spec(), options=BASELINE)
    assert run.result["fast_path"] == {"hit": 0, "swept": 0, "miss": 0, "searches": 9}


def test_a_detector_moved_off_its_line_is_searched_for_and_measured():
    last = job_points(exact_spec())[-1]
    los = math.atan2(last.y_mm - TX[1], last.x_mm - TX[0])
    state = {"done": False}

    def move_detector(w, msg):  # 40 mm across the line of sight, as soon as it stands on the last point
        pl = w.placement
        if not state["done"] and pl is not None and math.hypot(pl.x_mm - last.x_mm, pl.y_mm - last.y_mm) < 1.0:
            state["done"] = True
            w.bump_detector(dx_mm=-40.0 * math.sin(los), dy_mm=40.0 * math.cos(los))
        return None

    undisturbed = stop_docs(exact_run())[last.index]
    assert undisturbed["fast_path"] == "hit"
    run = run_job(world(), exact_spec(), on_message=move_detector)
    assert state["done"]
    assert [p.state for p in run.points] == ["measured"] * 16
    moved = stop_docs(run)[last.index]
    # the probe found no spot; the pass over the window (or the full search after it) found the detector
    assert moved["fast_path"] in ("swept", "miss")
    assert moved["fast_path"] == "swept" or moved["searches"] == 1
    assert moved["phases_s"]["search"] > 0


def test_the_fast_grid_measures_as_well_as_the_baseline():
    w_base, w_fast = world(), world()
    base = run_job(w_base, spec(placement_error_mm=20.0), options=BASELINE)
    fast = run_job(w_fast, spec(placement_error_mm=20.0), options=GridOptions())
    assert [p.state for p in fast.points] == ["measured"] * 9
    fp = fast.result["fast_path"]
    assert fp["hit"] + fp["swept"] >= 1 and fp["searches"] < 9  # a 20 mm operator: scanned rather than probed
    e_base, e_fast = relative_errors(base, w_base), relative_errors(fast, w_fast)
    assert e_fast.max() <= 0.02
    assert e_fast.max() <= e_base.max() + 0.01
    assert fast.machine_time_s < base.machine_time_s  # simulated clock, not a wall-clock threshold


def test_bench_grid_reports_time_breakdown_and_flatness_error():
    out = bench_grid.run(floors=("clean",), seeds=1, first_seed=4000, rows=2, columns=2, floor_mm=8000.0)
    row = out["presets"]["clean"]
    assert out["fresh_seeds"] and out["points"] == 4
    assert set(row["ours"]["mean_phases_s"]) >= {"search", "moves", "settle", "averaging", "drift_revisits", "other"}
    assert row["ours"]["all_measured_jobs"] == 1 and row["baseline"]["all_measured_jobs"] == 1
    assert math.isfinite(row["ours"]["flatness_error_max_abs_mm"]) and row["ours"]["flatness_error_max_abs_mm"] < 0.05
    assert row["ratio_mean"] == row["machine_time_s"] / row["baseline_machine_time_s"]


def test_the_scan_runs_at_the_readings_limited_speed_and_the_probe_only_when_it_pays():
    from backend.localization.geometry import dwell_limited_speed_rad_s
    from backend.localization.steps import THESIS_DETECTOR
    from backend.plans.fastpath import probe_pays, scan_speed_rad_s
    from backend.plans.localize import LocalizeConfig, Prior

    omega = scan_speed_rad_s(10.0, THESIS_DETECTOR)
    assert omega == pytest.approx(2 * math.atan(1e-3) * 100.0 / 3)  # the PSD crossed in 3 reading periods
    assert omega > dwell_limited_speed_rad_s(10.0, THESIS_DETECTOR.min_on_s)
    prior = Prior(bearing_rad=0.3, distance_m=10.0, half_width_rad=0.0065, distance_tolerance_m=0.06)
    cfg = LocalizeConfig()
    assert not probe_pays(10.0, 1e-4, 25.0, 5, prior, cfg)  # the plan's 50 mm tolerance: P(on) ~ 0.3
    assert probe_pays(10.0, 1e-4, 2.0, 5, prior, cfg)  # placed to 2 mm: the probe lands
    assert not probe_pays(10.0, 1e-4, 2.0, 0, prior, cfg)  # nothing located yet


def test_a_resumed_job_registers_each_point_with_its_stored_distance_sigma():
    """The fast path's ranges (a scan slope: ~15 mm; a prediction: larger) are stored with the
    point's statistics; a job resumed from its stored points and result registers them with
    those sigmas, not as 2 mm fits (which would pull the resumed pose towards predicted ranges)."""
    from backend.bench.jobsim import new_job
    from backend.localization.setup import DISTANCE_SIGMA_M
    from backend.plans.jobs import GridOptions, _Job

    s = spec()
    run = run_job(world(), s)
    stats = run.result["point_stats"]
    stored = [stats[str(p.index)].get("sigma_distance_m") for p in run.points]
    assert any(v is not None and v > 5 * DISTANCE_SIGMA_M for v in stored)  # fast-path ranges are looser
    job = new_job(s).model_copy(update={"result": run.result})
    resumed = _Job(job, run.points, True, GridOptions())
    sigmas = [r[4] for r in resumed.tracker.located]
    assert sigmas == [DISTANCE_SIGMA_M if v is None else v for v in stored]
