"""A live levelling job over REST on the lockstep simulator with four detectors (issue 13): it
follows a raised foot within a few cycles, shows the shims ``laseralign shims`` prints for the
same heights, records its final state when stopped, runs the soft-foot step; sim/adjust's foot form."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

import backend.cli as cli
from backend.app import create_app
from backend.settings import Settings

FEET = [{"x_mm": 2000, "y_mm": -2100, "label": "A"}, {"x_mm": 3200, "y_mm": -2100, "label": "B"},
        {"x_mm": 3200, "y_mm": -900, "label": "C"}, {"x_mm": 2000, "y_mm": -900, "label": "D"}]


@pytest.fixture
def client(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'live.sqlite'}", sim_realtime=False, sim_detectors=4)
    with TestClient(create_app(settings)) as c:
        token = c.app.state.service.repo.create_token("test", "admin")
        c.headers["Authorization"] = f"Bearer {token}"
        c.jobs = []
        try:
            yield c
        finally:  # a lockstep job left running at shutdown would keep the loop busy
            for job_id in c.jobs:
                c.post(f"/api/v1/jobs/{job_id}/cancel")


def start(c, **extra) -> int:
    spec = {"kind": "live", "feet": FEET, "unattended": True, "tolerance_mm": 0.05,
            "transmitter_x_mm": -1500, "transmitter_y_mm": -1500, "operator": {"placement_error_mm": 10, "seed": 3},
            **extra}
    r = c.post("/api/v1/jobs", json=spec)
    assert r.status_code == 201, r.text
    c.jobs.append(r.json()["id"])
    return r.json()["id"]


def wait_live(c, job_id, cond, timeout_s=240):
    t0, last = time.monotonic(), None
    while time.monotonic() - t0 < timeout_s:
        r = c.get(f"/api/v1/jobs/{job_id}/live")
        if r.status_code == 200:
            last = r.json()
            if cond(last):
                return last
        job = c.get(f"/api/v1/jobs/{job_id}").json()
        assert job["state"] not in ("failed", "cancelled"), job
        time.sleep(0.02)
    raise AssertionError(f"live state never met the condition: {last}")


def wait_job(c, job_id, cond, timeout_s=240):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        job = c.get(f"/api/v1/jobs/{job_id}").json()
        if cond(job):
            return job
        time.sleep(0.02)
    raise AssertionError(f"job never met the condition: {job}")


def shims_cli(tmp_path, capsys, monkeypatch, feet: list[dict]) -> dict:
    monkeypatch.setattr(cli, "COMMANDS", ["shims"])
    csv = tmp_path / "feet.csv"
    csv.write_text("x_mm,y_mm,height_mm,label\n" + "".join(
        f"{f['x_mm']!r},{f['y_mm']!r},{f['height_mm']!r},{f['label']}\n" for f in feet))
    capsys.readouterr()
    assert cli.main(["shims", str(csv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_live_job_follows_a_raised_foot_shows_the_cli_shims_and_records_when_stopped(client, tmp_path, capsys,
                                                                                        monkeypatch):
    job_id = start(client)
    st = wait_live(client, job_id, lambda s: s["cycles"] >= 2 and all(f["state"] == "live" for f in s["feet"]))
    assert st["cycle_s"] is not None and st["cycle_s"] > 0
    assert [f["detector"] for f in st["feet"]] == [0, 1, 2, 3]
    before = {f["label"]: f["height_mm"] for f in st["feet"]}
    r = client.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": "C", "delta_mm": 0.5})
    assert r.status_code == 200, r.text
    assert r.json()["detector"] == 2
    at = client.get(f"/api/v1/jobs/{job_id}/live").json()
    st = wait_live(client, job_id, lambda s: abs(s["feet"][2]["height_mm"] - before["C"] - 0.5) < 0.03)
    assert st["cycles"] - at["cycles"] <= 3  # followed within a few cycles
    assert all(abs(f["height_mm"] - before[f["label"]]) < 0.03 for f in st["feet"] if f["label"] != "C")
    # the shims the job shows are those laseralign shims prints for the same heights
    expected = shims_cli(tmp_path, capsys, monkeypatch, st["feet"])
    assert [f["shim_mm"] for f in st["feet"]] == pytest.approx(expected["shims_mm"], abs=1e-9)
    assert st["total_shim_mm"] == pytest.approx(expected["total_mm"], abs=1e-9)
    assert [f["in_tolerance"] for f in st["feet"]] == [s <= 0.05 for s in expected["shims_mm"]]
    # stop: the final state is recorded as a measurement, one point per foot
    assert client.post(f"/api/v1/jobs/{job_id}/stop").status_code == 200
    job = wait_job(client, job_id, lambda j: j["state"] in ("completed", "incomplete", "failed"))
    assert job["state"] == "completed", job
    final = client.get(f"/api/v1/jobs/{job_id}/live").json()
    pts = client.get(f"/api/v1/jobs/{job_id}/points").json()
    assert [p["label"] for p in pts] == ["A", "B", "C", "D"]
    assert all(p["state"] == "measured" and p["n_readings"] >= 2 for p in pts)
    assert [p["height_mm"] for p in pts] == pytest.approx([f["height_mm"] for f in final["feet"]])
    readings = client.get(f"/api/v1/jobs/{job_id}/export").json()["readings"]
    assert {r["point_index"] for r in readings} == {0, 1, 2, 3}
    assert client.post(f"/api/v1/jobs/{job_id}/stop").status_code == 409  # already ended


def test_duration_ends_the_job_by_itself(client):
    job_id = start(client, duration_s=3.0)
    job = wait_job(client, job_id, lambda j: j["state"] in ("completed", "incomplete", "failed"))
    assert job["state"] == "completed", job
    assert job["result"]["ended_by"] == "duration"
    assert job["result"]["live_s"] >= 3.0


def test_soft_foot_step_measures_the_height_change_while_loosened(client):
    job_id = start(client, unattended=False)
    for k in range(4):  # the operator confirms each placement (the simulated hands place the detector)
        job = wait_job(client, job_id, lambda j, k=k: j["state"] == "waiting_for_operator" and j["prompt"]
                       and j["prompt"]["point_index"] == k)
        assert f"foot {FEET[k]['label']}" in job["prompt"]["text"]
        assert client.post(f"/api/v1/jobs/{job_id}/confirm").status_code == 200
    wait_live(client, job_id, lambda s: s["cycles"] >= 1 and all(f["state"] == "live" for f in s["feet"]))
    assert client.post(f"/api/v1/jobs/{job_id}/soft-foot", json={"label": "Z"}).status_code == 422
    assert client.post(f"/api/v1/jobs/{job_id}/soft-foot", json={"label": "B"}).status_code == 200
    job = wait_job(client, job_id, lambda j: j["state"] == "waiting_for_operator" and "loosen" in j["prompt"]["text"])
    assert client.get(f"/api/v1/jobs/{job_id}/live").json()["soft_foot"]["step"] == "loosen"
    assert client.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": "B", "delta_mm": 0.2}).status_code == 200
    client.post(f"/api/v1/jobs/{job_id}/confirm")
    wait_job(client, job_id, lambda j: j["state"] == "waiting_for_operator" and "tighten" in j["prompt"]["text"])
    assert client.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": "B", "delta_mm": -0.2}).status_code == 200
    client.post(f"/api/v1/jobs/{job_id}/confirm")
    st = wait_live(client, job_id, lambda s: s["feet"][1]["soft_foot_mm"] is not None and s["soft_foot"] is None)
    assert st["feet"][1]["soft_foot_mm"] == pytest.approx(0.2, abs=0.03)
    assert all(f["soft_foot_mm"] is None for f in st["feet"] if f["label"] != "B")


def test_sim_adjust_foot_form_names_what_is_wrong(client):
    r = client.post("/api/v1/sim/adjust", json={"job_id": 999, "label": "A", "delta_mm": 0.1})
    assert r.status_code == 404 and "999" in r.json()["detail"]
    grid = client.post("/api/v1/jobs", json={"kind": "measure", "point": {"x_mm": 1000, "y_mm": 0}}).json()["id"]
    client.jobs.append(grid)
    r = client.post("/api/v1/sim/adjust", json={"job_id": grid, "label": "A", "delta_mm": 0.1})
    assert r.status_code == 422 and "live" in r.json()["detail"]
    job_id = start(client)
    r = client.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": "Q", "delta_mm": 0.1})
    assert r.status_code == 404 and "'Q'" in r.json()["detail"] and "A, B, C, D" in r.json()["detail"]
    r = client.post("/api/v1/sim/adjust", json={"x_mm": 0, "y_mm": 0, "radius_mm": 100, "delta_mm": 0.1})
    assert r.status_code == 200  # the disc form keeps working
    r = client.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": "A"})
    assert r.status_code == 422


def test_a_live_job_needs_a_detector_per_foot_and_a_plane(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'one.sqlite'}", sim_realtime=False, sim_detectors=2)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t', 'admin')}"
        r = c.post("/api/v1/jobs", json={"kind": "live", "feet": FEET[:3]})
        assert r.status_code == 409 and "3 detectors" in r.json()["detail"]
        line = [{"x_mm": 1000.0 * k, "y_mm": 0, "label": f"F{k}"} for k in range(3)]
        r = c.post("/api/v1/jobs", json={"kind": "live", "feet": line})
        assert r.status_code == 409 and "collinear" in r.json()["detail"]
