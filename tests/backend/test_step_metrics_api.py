"""POST /api/v1/ui/step-metrics: the metrics of a captured step, and inputs no step can have."""

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    settings = Settings(db_url=f"sqlite:///{tmp_path_factory.mktemp('sm') / 'sm.sqlite'}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t')}"
        yield c


def test_a_first_order_step_gives_its_metrics(client):
    t = np.linspace(0.0, 1.0, 501)
    theta = 0.01 * (1.0 - np.exp(-t / 0.05))
    r = client.post("/api/v1/ui/step-metrics", json={"t_s": t.tolist(), "theta_rad": theta.tolist(),
                                                     "theta_ref_final_rad": 0.01, "theta0_rad": 0.0})
    assert r.status_code == 200
    body = r.json()
    assert body["overshoot_pct"] == pytest.approx(0.0, abs=1e-6)
    assert body["itae"] > 0 and np.isfinite(body["itae"])


@pytest.mark.parametrize("field, value", [("t_s", [0.0, 1.0, 1e308]), ("theta_rad", [0.0, 2e6, 0.0]),
                                          ("theta0_rad", 1e300)])
def test_values_no_step_has_are_refused_by_name(client, field, value):
    body = {"t_s": [0.0, 0.5, 1.0], "theta_rad": [0.0, 0.01, 0.01], "theta_ref_final_rad": 0.01, "theta0_rad": 0.0}
    r = client.post("/api/v1/ui/step-metrics", json=body | {field: value})
    assert r.status_code == 422 and field in r.text
