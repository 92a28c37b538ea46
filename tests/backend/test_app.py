"""The service answers health and the simulator demo over real HTTP semantics (TestClient)."""

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings


def client():
    return TestClient(create_app(Settings()))


def test_health_reports_the_simulated_device():
    with client() as c:
        r = c.get("/api/v1/health")
    assert r.status_code == 200
    assert r.json()["device"] == "sim"


def test_step_response_reaches_the_step_on_the_reference_rig():
    with client() as c:
        r = c.get("/api/v1/sim/step-response", params={"step_rad": 0.4, "duration_s": 4})
    assert r.status_code == 200
    body = r.json()
    assert len(body["t_s"]) == 2000
    assert abs(body["theta_rad"][-1] - 0.4) < 0.05  # benchmark PI; stiction leaves a residual


def test_bad_query_is_a_4xx_naming_the_field():
    with client() as c:
        r = c.get("/api/v1/sim/step-response", params={"step_rad": "abc"})
    assert r.status_code == 422
    assert "step_rad" in r.text


def test_default_bind_is_loopback():
    assert Settings().host == "127.0.0.1"
