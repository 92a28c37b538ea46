"""Patterns (issue 14, item 1): the Union Jack of surface plates and rectangular grids with cells
switched off, as plans (backend/jobs/grids.py) and over the API (grid preview, a job on the sim)."""

import math
import time

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from api_schema.jobs import RectangularGrid, UnionJackGrid
from backend.app import create_app
from backend.jobs.grids import grid_points, union_jack_lines
from backend.settings import Settings


def on_segment(p, a, b, tol=1e-6):
    cross = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    return abs(cross) / length < tol and min(a[0], b[0]) - tol <= p[0] <= max(a[0], b[0]) + tol


@pytest.mark.parametrize("segments, n_points", [(2, 9), (4, 25), (6, 41)])
def test_union_jack_has_eight_lines_each_with_every_station_once(segments, n_points):
    g = UnionJackGrid(length_x_mm=2000, width_y_mm=1200, segments=segments, origin_x_mm=100)
    pts = grid_points(g)
    xy = [(p.x_mm, p.y_mm) for p in pts]
    assert len(pts) == n_points == len(set((round(x, 6), round(y, 6)) for x, y in xy))  # 8n + 1 stations
    lines = union_jack_lines(g)
    assert [n for n, _ in lines] == ["D1", "D2", "E1", "E2", "E3", "E4", "C1", "C2"]
    for _name, stations in lines:
        a, b = stations[0], stations[-1]
        assert sum(on_segment(p, a, b) for p in xy) == segments + 1  # every station of the line is measured
    assert (1100.0, 600.0) in xy  # the centre, where diagonals and centre lines cross
    assert pts[0].label == "D1-0" and len({p.label for p in pts}) == len(pts)


def test_union_jack_needs_an_even_number_of_steps():
    with pytest.raises(ValidationError, match="segments"):
        UnionJackGrid(length_x_mm=1000, width_y_mm=1000, segments=3)


def test_cells_off_are_left_out_and_the_serpentine_walks_on():
    g = RectangularGrid(rows=3, columns=3, spacing_x_mm=1000, spacing_y_mm=1000, cells_off=[(2, 2), (3, 1)])
    assert [p.label for p in grid_points(g)] == ["R1C1", "R1C2", "R1C3", "R2C3", "R2C1", "R3C2", "R3C3"]


@pytest.mark.parametrize("cells, words", [([(4, 1)], "outside the 3 x 3 grid"), ([(0, 1)], "greater than or equal"),
                                          ([(r, c) for r in range(1, 4) for c in range(1, 4)], "every cell")])
def test_bad_cells_off_name_the_problem(cells, words):
    with pytest.raises(ValidationError, match=words):
        RectangularGrid(rows=3, columns=3, spacing_x_mm=1, spacing_y_mm=1, cells_off=cells)


def test_union_jack_job_measures_on_the_simulator(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'uj.sqlite'}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t')}"
        grid = {"kind": "union_jack", "length_x_mm": 4000, "width_y_mm": 3000, "segments": 2}
        prev = c.post("/api/v1/ui/grid-preview", json={"grid": grid})
        assert prev.status_code == 200 and len(prev.json()) == 9
        r = c.post("/api/v1/ui/grid-preview", json={"grid": grid | {"segments": 3}})
        assert r.status_code == 422 and "segments" in r.text
        spec = {"kind": "flatness_grid", "unattended": True, "grid": grid, "drift_check": False,
                "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
        job_id = c.post("/api/v1/jobs", json=spec).json()["id"]
        for _ in range(6000):
            j = c.get(f"/api/v1/jobs/{job_id}").json()
            if j["state"] not in ("queued", "running", "waiting_for_operator"):
                break
            time.sleep(0.05)
        assert j["state"] == "completed", j
        pts = c.get(f"/api/v1/jobs/{job_id}/points").json()
        assert [p["label"] for p in pts][:3] == ["D1-0", "D1-1", "D1-2"]
        assert "minimum-zone" in c.get(f"/api/v1/jobs/{job_id}/results").json()["references"]
