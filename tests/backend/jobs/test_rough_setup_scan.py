"""Rough setup (issue 10 item 1) with the fast path's scan (backend/plans/fastpath.py): the points
after the first are found by one fast scan whose readings also give the distance (their slope on
the encoder angle), so the pose registration gets a range from each of them and the next windows
narrow sooner. Lockstep world of ``bench setup`` (tuning seed 3), the first 6 of its 40 points;
no timing thresholds."""

import math

import pytest

from api_schema.jobs import JobCreate, SimOperator
from backend.bench import setup as bench_setup
from backend.bench.jobsim import job_points, run_job
from backend.localization.setup import PoseTracker
from backend.plans.fastpath import scan_sigma_distance_m

SEED, FLOOR_MM = 3, 20000.0


@pytest.fixture(scope="module")
def rough_run():
    g = bench_setup.grid(8, 5, FLOOR_MM)
    case = bench_setup.draw_case(SEED, g, FLOOR_MM, math.radians(15.0), 300.0)
    shift = FLOOR_MM / 2
    g_world = g.model_copy(update={"origin_x_mm": g.origin_x_mm - shift, "origin_y_mm": g.origin_y_mm - shift})
    spec = JobCreate(kind="flatness_grid", unattended=True, grid=g_world, drift_check=False,
                     operator=SimOperator(seed=SEED), transmitter_x_mm=case["entered_x_mm"] - shift,
                     transmitter_y_mm=case["entered_y_mm"] - shift, transmitter_heading_rad=case["entered_heading_rad"])
    windows = []
    original = PoseTracker.window

    def recording_window(self, x_mm, y_mm):  # observe the windows the plan asks for, unchanged
        w = original(self, x_mm, y_mm)
        windows.append(w)
        return w

    PoseTracker.window = recording_window
    try:
        run = run_job(bench_setup._world(SEED, case, FLOOR_MM), spec, points=job_points(spec)[:6])
    finally:
        PoseTracker.window = original
    truth = (case["tx_x_mm"] - shift, case["tx_y_mm"] - shift)
    return run, windows, truth


def test_scanned_points_measure_their_distance(rough_run):
    run, _windows, (tx, ty) = rough_run
    assert [p.state for p in run.points] == ["measured"] * 6
    for p in run.points[1:]:
        stop = run.documents[p.index][-1][1]
        assert stop["fast_path"] == "swept" and stop["distance_method"] == "scan_slope"
        placed = run.placements[p.index]
        true_m = math.hypot(placed.x_mm - tx, placed.y_mm - ty) / 1000.0
        assert abs(p.distance_m - true_m) <= 3.0 * scan_sigma_distance_m(true_m)


def test_windows_narrow_once_the_scans_give_ranges(rough_run):
    """Without the scans' ranges (bearings only after the first point) these windows were 221 mm
    and 209 mm wide either side at the detector (points 4 and 5 of the case); with them 122 and 100."""
    _run, windows, _truth = rough_run
    half_mm = [w.half_width_rad * w.distance_m * 1000.0 for w in windows]
    assert windows[0].wide and not any(w.wide for w in windows[1:])
    assert half_mm[3] < 170.0 and half_mm[4] < 160.0
