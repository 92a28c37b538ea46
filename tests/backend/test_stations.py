"""Several transmitter stations merged through common points (issue 14, item 1): on synthetic
stations whose laser planes are known (the truth is a seeded sim surface, each station adds its own
random tilt and offset and noise), and over the API on two simulated jobs."""

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api_schema.jobs import PointPublic
from backend.app import create_app
from backend.jobs.stations import MergeError, merge_stations
from backend.settings import Settings
from sim.surfaces import random_surface

NOISE_MM = 0.005


def station(job_id, cells, surface, rng, tilt=True, noise_mm=NOISE_MM):
    ax, by, c = (rng.normal(0, 2e-4), rng.normal(0, 2e-4), rng.normal(0, 1.0)) if tilt else (0.0, 0.0, 0.0)
    pts = []
    for i, (r, col) in enumerate(cells):
        x, y = 1000.0 * col, 1000.0 * r
        h = float(surface.height_mm(x, y)) + ax * x + by * y + c + rng.normal(0, noise_mm)
        pts.append(PointPublic(index=i, x_mm=x, y_mm=y, label=f"R{r}C{col}", state="measured", height_mm=h))
    return job_id, pts, (ax, by, c)


def strip(seed, noise_mm):
    """A 3 m x 14 m strip: station k covers columns 4k .. 4k + 5, neighbours share two columns (6 points)."""
    rng = np.random.default_rng(seed)
    surface = random_surface(seed, kind="mixed", size_mm=12000.0, amplitude_mm=0.5)
    stations = [station(k + 1, [(r, c) for r in range(3) for c in range(4 * k, 4 * k + 6)], surface, rng, tilt=k > 0,
                        noise_mm=noise_mm) for k in range(3)]
    return surface, stations, merge_stations([(j, p) for j, p, _ in stations])


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_three_noise_free_stations_merge_exactly_to_the_truth(seed):
    surface, stations, out = strip(seed, 0.0)
    assert len(out["points"]) == 3 * 14
    err = [m["height_mm"] - float(surface.height_mm(m["x_mm"], m["y_mm"])) for m in out["points"]]
    assert max(abs(e) for e in err) < 1e-9  # station 1 has no plane of its own: the truth's frame
    for (_, _, (ax, by, c)), s in zip(stations[1:], out["stations"][1:], strict=True):
        assert s["plane"]["offset_mm"] == pytest.approx(-c, abs=1e-9)  # it undoes the station's own plane
        assert s["plane"]["slope_x_mm_per_m"] == pytest.approx(-1000 * ax, abs=1e-9)
        assert s["plane"]["slope_y_mm_per_m"] == pytest.approx(-1000 * by, abs=1e-9)
    assert out["residual_max_mm"] < 1e-9 and len(out["residuals"]) == 2 * 2 * 6


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_noisy_stations_report_residuals_at_the_noise_level(seed):
    surface, _, out = strip(seed, NOISE_MM)
    assert 0.3 * NOISE_MM < out["residual_rms_mm"] < 2 * NOISE_MM
    err = [m["height_mm"] - float(surface.height_mm(m["x_mm"], m["y_mm"])) for m in out["points"]]
    # the tilt fitted over a 1 m overlap is carried over the next 8 m: the error grows along the strip
    # (about 5e-6 mm/mm per link here), far beyond the residuals; stated in docs/service.md
    assert max(abs(e) for e in err) < 0.25


def test_a_station_sharing_fewer_than_three_points_is_refused():
    rng = np.random.default_rng(0)
    surface = random_surface(0)
    a = station(1, [(r, c) for r in range(3) for c in range(4)], surface, rng)
    b = station(2, [(0, 3), (1, 3), (0, 4), (1, 4)], surface, rng)
    with pytest.raises(MergeError, match="shares 2 measured point"):
        merge_stations([a[:2], b[:2]])
    c = station(3, [(0, 2), (0, 3), (0, 4), (0, 5)], surface, rng)  # three shared, but on a line
    with pytest.raises(MergeError, match="on a line"):
        merge_stations([a[:2], c[:2]])


def test_merge_over_the_api(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'st.sqlite'}", sim_realtime=False)
    with TestClient(create_app(settings)) as cl:
        cl.headers["Authorization"] = f"Bearer {cl.app.state.service.repo.create_token('t')}"
        ids = []
        for cols in ((0, 1, 2), (1, 2, 3)):
            pts = [{"x_mm": 1500.0 * c, "y_mm": 1500.0 * r, "label": f"R{r}C{c}"} for r in (0, 1) for c in cols]
            spec = {"kind": "flatness_grid", "unattended": True, "drift_check": False, "grid": {"kind": "free",
                    "points": pts}, "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
            ids.append(cl.post("/api/v1/jobs", json=spec).json()["id"])
            for _ in range(6000):
                if cl.get(f"/api/v1/jobs/{ids[-1]}").json()["state"] not in ("queued", "running",
                                                                              "waiting_for_operator"):
                    break
                time.sleep(0.05)
        r = cl.post("/api/v1/stations/merge", json={"jobs": ids})
        assert r.status_code == 200, r.text
        out = r.json()
        assert len(out["points"]) == 8 and out["stations"][1]["n_shared"] == 4
        # one simulated transmitter for both jobs: the second station's plane is (near) zero
        assert abs(out["stations"][1]["plane"]["offset_mm"]) < 0.05 and out["residual_max_mm"] < 0.05
        assert cl.post("/api/v1/stations/merge", json={"jobs": [ids[0]]}).status_code == 422
        assert cl.post("/api/v1/stations/merge", json={"jobs": [ids[0], 999]}).status_code == 404
