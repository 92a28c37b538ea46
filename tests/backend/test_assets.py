"""Assets and history (issue 14, item 3) over HTTP on the simulator: an asset measured twice with a
disc of the floor raised in between (POST /sim/adjust), its flatness over time, the comparison."""

import time

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings

GRID = {"kind": "rectangular", "rows": 3, "columns": 3, "spacing_x_mm": 2000, "spacing_y_mm": 2000}
DELTA_MM = 0.3


def wait_done(c, job_id):
    for _ in range(6000):
        j = c.get(f"/api/v1/jobs/{job_id}").json()
        if j["state"] in ("completed", "failed", "cancelled"):
            return j
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


@pytest.fixture(scope="module")
def history(tmp_path_factory):
    db = tmp_path_factory.mktemp("assets") / "assets.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('test')}"
        r = c.post("/api/v1/assets", json={"name": "Bed <Line 3>", "description": "portal mill bed"})
        assert r.status_code == 201, r.text
        asset = r.json()
        spec = {"kind": "flatness_grid", "unattended": True, "tolerance_mm": 1.0, "grid": GRID,
                "asset_id": asset["id"], "operator": {"placement_error_mm": 2.0, "seed": 4},
                "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
        before = c.post("/api/v1/jobs", json=spec).json()["id"]
        assert wait_done(c, before)["state"] == "completed"
        r = c.post("/api/v1/sim/adjust", json={"x_mm": 2000, "y_mm": 2000, "radius_mm": 300, "delta_mm": DELTA_MM})
        assert r.status_code == 200, r.text
        assert r.json()["surface"]["components"][-1]["kind"] == "disc"
        after = c.post("/api/v1/jobs", json=spec | {"operator": {"placement_error_mm": 2.0, "seed": 5}}).json()["id"]
        assert wait_done(c, after)["state"] == "completed"
        yield c, asset, before, after


def test_asset_lists_its_jobs_over_time_with_their_flatness(history):
    c, asset, before, after = history
    r = c.get(f"/api/v1/assets/{asset['id']}")
    assert r.status_code == 200
    a = r.json()
    assert a["name"] == "Bed <Line 3>" and a["description"] == "portal mill bed"
    assert [j["id"] for j in a["jobs"]] == [before, after]
    for j in a["jobs"]:
        res = c.get(f"/api/v1/jobs/{j['id']}/results").json()
        assert j["flatness_mm"] == pytest.approx(res["references"]["minimum-zone"]["flatness_mm"])
        assert j["n_measured"] == 9
    assert c.get(f"/api/v1/jobs/{before}").json()["spec"]["asset_id"] == asset["id"]
    assert any(x["id"] == asset["id"] for x in c.get("/api/v1/assets").json()["data"])


def test_compare_in_the_same_setup_finds_the_raised_disc(history):
    c, asset, before, after = history
    r = c.get(f"/api/v1/assets/{asset['id']}/compare", params={"from_job": before, "to_job": after, "align": "none"})
    assert r.status_code == 200, r.text
    cmp = r.json()
    assert cmp["matched_by"] == "label" and len(cmp["points"]) == 9
    diff = {p["label"]: p["difference_mm"] for p in cmp["points"]}
    assert diff["R2C2"] == pytest.approx(DELTA_MM, abs=0.03)  # the centre point stands on the disc
    assert max(abs(v) for k, v in diff.items() if k != "R2C2") < 0.03
    flats = {j["id"]: j["flatness_mm"] for j in c.get(f"/api/v1/assets/{asset['id']}").json()["jobs"]}
    assert cmp["flatness_change_mm"] == pytest.approx(flats[after] - flats[before], abs=1e-9)


@pytest.mark.parametrize("align", ["least-squares", "ref-points"])
def test_aligned_compare_removes_tilt_and_offset_and_keeps_the_disc(history, align):
    c, asset, before, after = history
    cmp = c.get(f"/api/v1/assets/{asset['id']}/compare",
                params={"from_job": before, "to_job": after, "align": align}).json()
    diff = {p["label"]: p["difference_mm"] for p in cmp["points"]}
    assert max(diff, key=diff.get) == "R2C2"
    assert cmp["difference_pv_mm"] == pytest.approx(DELTA_MM, abs=0.05)
    if align == "ref-points":
        assert len(cmp["ref_points"]) == 3 and all(abs(p["difference_mm"]) < 1e-9 for p in cmp["points"]
                                                   if p["from_index"] in cmp["ref_points"])


def test_errors_name_what_is_wrong(history):
    c, asset, before, after = history
    assert c.get("/api/v1/assets/999").status_code == 404
    assert c.get("/api/v1/assets/999/compare", params={"from_job": before, "to_job": after}).status_code == 404
    other = c.post("/api/v1/assets", json={"name": "Plate 2"}).json()
    far = c.post("/api/v1/jobs", json={"kind": "flatness_grid", "asset_id": other["id"], "grid": {
        "kind": "free", "points": [{"x_mm": 9000, "y_mm": 9000 + 600 * i, "label": f"F{i}"} for i in range(3)]}}).json()
    c.post(f"/api/v1/jobs/{far['id']}/cancel")
    r = c.get(f"/api/v1/assets/{asset['id']}/compare", params={"from_job": before, "to_job": far["id"]})
    assert r.status_code == 422 and f"to_job {far['id']} is not a job of asset" in r.text
    lonely = c.post("/api/v1/jobs", json={"kind": "flatness_grid", "asset_id": asset["id"], "grid": {
        "kind": "free", "points": [{"x_mm": 9000, "y_mm": 9000 + 600 * i, "label": f"F{i}"} for i in range(3)]}}).json()
    c.post(f"/api/v1/jobs/{lonely['id']}/cancel")
    wait_done(c, lonely["id"])
    r = c.get(f"/api/v1/assets/{asset['id']}/compare", params={"from_job": before, "to_job": lonely["id"]})
    assert r.status_code == 422 and "no common measured points" in r.text
    r = c.get(f"/api/v1/assets/{asset['id']}/compare", params={"from_job": before, "to_job": after, "align": "tilt"})
    assert r.status_code == 422 and "align" in r.text
    r = c.post("/api/v1/jobs", json={"kind": "measure", "point": {"x_mm": 1, "y_mm": 1}, "asset_id": 999})
    assert r.status_code == 404 and "asset 999" in r.text
    assert c.post("/api/v1/assets", json={"name": ""}).status_code == 422
    assert c.post("/api/v1/assets", json={"name": "x"}, headers={"Authorization": "Bearer no"}).status_code == 401


def test_sim_adjust_is_404_on_real_hardware(tmp_path):
    class Hardware:  # a device without a simulated world behind it
        async def close(self):
            pass

    async def devices(settings, publish):
        return {"default": Hardware()}

    settings = Settings(db_url=f"sqlite:///{tmp_path / 'hw.sqlite'}")
    with TestClient(create_app(settings, devices_factory=devices)) as c:
        token = c.app.state.service.repo.create_token("t")
        r = c.post("/api/v1/sim/adjust", json={"x_mm": 0, "y_mm": 0, "radius_mm": 100, "delta_mm": 0.1},
                   headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 404 and "real hardware" in r.text
