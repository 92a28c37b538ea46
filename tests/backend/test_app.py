"""The service over HTTP (TestClient): health, auth, jobs end to end in sim, errors."""

import time

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings


@pytest.fixture
def settings(tmp_path):
    return Settings(db_url=f"sqlite:///{tmp_path / 'svc.sqlite'}", sim_realtime=False)


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings)) as c:
        token = c.app.state.service.repo.create_token("test", "admin")
        c.headers["Authorization"] = f"Bearer {token}"
        yield c


def wait_state(c, job_id, states, timeout_s=300):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        j = c.get(f"/api/v1/jobs/{job_id}").json()
        if j["state"] in states:
            return j
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} never reached {states}: {j}")


def test_health_reports_the_simulated_device(client):
    r = client.get("/api/v1/health")
    assert r.status_code == 200
    assert r.json()["device"] == "sim"


def test_step_response_reaches_the_step_on_the_reference_rig(client):
    r = client.get("/api/v1/sim/step-response", params={"step_rad": 0.4, "duration_s": 4})
    assert r.status_code == 200
    body = r.json()
    assert len(body["t_s"]) == 2000
    assert abs(body["theta_rad"][-1] - 0.4) < 0.05  # benchmark PI; stiction leaves a residual


def test_bad_query_is_a_4xx_naming_the_field(client):
    r = client.get("/api/v1/sim/step-response", params={"step_rad": "abc"})
    assert r.status_code == 422
    assert "step_rad" in r.text


def test_writes_need_a_token(settings):
    with TestClient(create_app(settings)) as c:
        r = c.post("/api/v1/jobs", json={"kind": "measure", "point": {"x_mm": 1000, "y_mm": 0}})
        assert r.status_code == 401
        r = c.post("/api/v1/jobs", json={"kind": "measure", "point": {"x_mm": 1000, "y_mm": 0}},
                   headers={"Authorization": "Bearer nope"})
        assert r.status_code == 401


def test_a_token_never_starts_with_a_dash(client, monkeypatch):
    """A token is pasted after `--token` (the examples, the CLI); one starting with "-" is read as an
    option by argparse: examples/run_live_job.py exited 2 in CI when secrets drew one (1 in 64)."""
    import secrets

    drawn = iter(["-dash-first", "plain-second"])
    monkeypatch.setattr(secrets, "token_urlsafe", lambda n: next(drawn))
    token = client.app.state.service.repo.create_token("dash", "operator")
    assert token == "plain-second"
    r = client.get("/api/v1/health", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 200


def test_malformed_job_names_the_field(client):
    r = client.post("/api/v1/jobs", json={"kind": "flatness_grid", "grid": {"kind": "rectangular", "rows": 0,
                                                                           "columns": 3, "spacing_x_mm": 1,
                                                                           "spacing_y_mm": 1}})
    assert r.status_code == 422
    assert "rows" in r.text


def test_unknown_job_is_404(client):
    assert client.get("/api/v1/jobs/999").status_code == 404


def test_default_bind_is_loopback():
    assert Settings().host == "127.0.0.1"


def test_unattended_grid_job_measures_the_true_surface(client, settings):
    spec = {"kind": "flatness_grid", "unattended": True,
            "grid": {"kind": "rectangular", "rows": 2, "columns": 2, "spacing_x_mm": 3000, "spacing_y_mm": 3000},
            "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm,
            "operator": {"placement_error_mm": 20.0, "seed": 1}}
    r = client.post("/api/v1/jobs", json=spec)
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    job = wait_state(client, job_id, ("completed", "failed"))
    assert job["state"] == "completed", job
    pts = client.get(f"/api/v1/jobs/{job_id}/points").json()
    assert all(p["state"] == "measured" for p in pts)
    truth = client.get("/api/v1/sim/truth", params={"job_id": job_id}).json()["points"]
    # heights relative to the first point, against the truth where the detector really stood
    meas = [p["height_mm"] - pts[0]["height_mm"] for p in pts]
    true = [t["placed_height_mm"] - truth[0]["placed_height_mm"] for t in truth]
    assert max(abs(a - b) for a, b in zip(meas, true, strict=True)) < 0.01
    res = client.get(f"/api/v1/jobs/{job_id}/results").json()
    assert set(res["references"]) >= {"least-squares", "minimum-zone"}
    csv = client.get(f"/api/v1/jobs/{job_id}/export", params={"format": "csv"})
    assert csv.text.splitlines()[0].startswith("index,")


def test_connect_a_new_simulator_replaces_the_device(client):
    r = client.post("/api/v1/devices/connect", json={"device": "sim"})
    assert r.status_code == 200, r.text
    assert r.json()["devices"]["default"]["simulated"] is True


def test_connect_to_an_unreachable_link_is_a_400_naming_it_and_keeps_the_old_device(client):
    r = client.post("/api/v1/devices/connect", json={"device": "socket://127.0.0.1:9,socket://127.0.0.1:10"})
    assert r.status_code == 400
    assert "socket://127.0.0.1:9" in r.json()["detail"]
    assert client.get("/api/v1/devices").json()["devices"]["default"]["transmitter"]["connected"] is True


def test_connect_while_a_job_runs_is_refused(client):
    spec = {"kind": "flatness_grid", "grid": {"kind": "rectangular", "rows": 2, "columns": 2, "spacing_x_mm": 3000,
                                              "spacing_y_mm": 3000}}
    job = client.post("/api/v1/jobs", json=spec).json()
    wait_state(client, job["id"], ("waiting_for_operator",))
    r = client.post("/api/v1/devices/connect", json={"device": "sim"})
    assert r.status_code == 409 and "in use by job" in r.text


def test_stream_carries_job_state_telemetry_and_live_psd_readings(client, settings):
    """What every WebSocket client of /api/v1/stream receives (the fan-out to real WebSocket
    clients is measured by `laseralign bench api`)."""
    spec = {"kind": "measure", "unattended": True, "point": {"x_mm": 3000.0, "y_mm": 500.0},
            "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
    q = client.app.state.service.broadcaster.subscribe()
    job = client.post("/api/v1/jobs", json=spec).json()
    assert wait_state(client, job["id"], ("completed", "failed"))["state"] == "completed"
    docs = []
    while not q.empty():
        docs.append(q.get_nowait())
    kinds = {d["type"] for d in docs}
    assert {"job", "telemetry", "psd"} <= kinds
    assert any(h is not None for d in docs if d["type"] == "psd" for h in d["h_mm"])


def test_console_is_served_with_a_strict_content_security_policy(client):
    r = client.get("/")
    csp = r.headers["content-security-policy"]
    assert "script-src 'self'" in csp and "frame-ancestors 'none'" in csp and "object-src 'none'" in csp
    assert "unsafe-inline" not in csp and "unsafe-eval" not in csp
    assert r.headers["x-content-type-options"] == "nosniff"
    assert client.get("/ui/app.js").headers["content-security-policy"] == csp
    api = client.get("/api/v1/health")
    assert api.headers["x-content-type-options"] == "nosniff"


def test_console_page_has_no_inline_script_or_handlers():
    import re
    from pathlib import Path

    html = (Path(__file__).resolve().parents[2] / "frontend" / "static" / "index.html").read_text()
    assert not re.search(r"\son[a-z]+\s*=", html), "inline event handler in index.html"
    assert all("src=" in tag for tag in re.findall(r"<script[^>]*>", html))
    js = "".join(p.read_text() for p in (Path(__file__).resolve().parents[2] / "frontend" / "static").glob("*.js"))
    assert ".innerHTML =" not in js and "insertAdjacentHTML" not in js and "outerHTML =" not in js


def test_csv_export_neutralises_formula_cells(client):
    from backend.api.csv_export import neutralise

    assert [neutralise(v) for v in ("=1+2", "+A1", "-2+3", "@SUM(A1)", "\tx", "plain", -0.25, 3)] == [
        "'=1+2", "'+A1", "'-2+3", "'@SUM(A1)", "'\tx", "plain", -0.25, 3]
    pts = [{"x_mm": 0, "y_mm": 0, "label": '=HYPERLINK("http://evil","x")'}, {"x_mm": 1000, "y_mm": 0, "label": "@A"},
           {"x_mm": 0, "y_mm": 1000, "label": "ok"}]
    spec = {"kind": "flatness_grid", "grid": {"kind": "free", "points": pts}}
    job_id = client.post("/api/v1/jobs", json=spec).json()["id"]
    client.post(f"/api/v1/jobs/{job_id}/cancel")
    import csv as csvmod
    import io

    rows = list(csvmod.DictReader(io.StringIO(client.get(f"/api/v1/jobs/{job_id}/export?format=csv").text)))
    assert [r["label"] for r in rows] == ["'=HYPERLINK(\"http://evil\",\"x\")", "'@A", "ok"]
