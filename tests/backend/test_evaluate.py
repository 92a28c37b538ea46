"""Re-evaluation from stored readings (issue 14, item 2): POST /jobs/{id}/evaluate and GET
/jobs/{id}/evaluations over HTTP on one simulated 3 x 3 grid job; the sigma rule on planted data."""

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api_schema.jobs import PointPublic
from api_schema.workbench import EvaluateRequest
from backend.app import create_app
from backend.jobs.evaluate import EvaluationError, evaluate_job
from backend.settings import Settings


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    db = tmp_path_factory.mktemp("eval") / "eval.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('test')}"
        spec = {"kind": "flatness_grid", "unattended": True, "tolerance_mm": 0.5,
                "grid": {"kind": "rectangular", "rows": 3, "columns": 3, "spacing_x_mm": 2000, "spacing_y_mm": 2000},
                "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
        job_id = c.post("/api/v1/jobs", json=spec).json()["id"]
        for _ in range(6000):
            if c.get(f"/api/v1/jobs/{job_id}").json()["state"] in ("completed", "failed"):
                break
            time.sleep(0.05)
        assert c.get(f"/api/v1/jobs/{job_id}").json()["state"] == "completed"
        yield c, job_id


def test_evaluation_without_exclusions_reproduces_the_jobs_result(done):
    c, job_id = done
    orig = c.get(f"/api/v1/jobs/{job_id}/results").json()
    r = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={})
    assert r.status_code == 201, r.text
    ev = r.json()
    assert ev["reference"] == "minimum-zone"
    assert ev["flatness_mm"] == pytest.approx(orig["references"]["minimum-zone"]["flatness_mm"], abs=1e-9)
    for ref, res in orig["references"].items():
        assert ev["references"][ref]["flatness_mm"] == pytest.approx(res["flatness_mm"], abs=1e-9)
    assert ev["points_used"] == list(range(9)) and ev["outliers"] == [] and ev["source"] == "stored readings"


def test_excluding_a_point_changes_the_evaluation_not_the_job(done):
    c, job_id = done
    points_before = c.get(f"/api/v1/jobs/{job_id}/points").json()
    results_before = c.get(f"/api/v1/jobs/{job_id}/results").json()
    r = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={"exclude": [4], "reference": "least-squares",
                                                         "tolerance_mm": 0.01})
    assert r.status_code == 201, r.text
    ev = r.json()
    assert 4 not in ev["points_used"] and ev["exclude"] == [4] and ev["n_measured"] == 8
    assert 4 not in ev["references"]["least-squares"]["point_rows"]
    assert ev["flatness_mm"] == ev["references"]["least-squares"]["flatness_mm"]
    assert ev["tolerance_mm"] == 0.01 and ev["passed"] is not None
    assert c.get(f"/api/v1/jobs/{job_id}/points").json() == points_before
    assert c.get(f"/api/v1/jobs/{job_id}/results").json() == results_before
    listed = c.get(f"/api/v1/jobs/{job_id}/evaluations").json()
    assert listed["count"] >= 1 and listed["data"][-1]["evaluation_id"] == ev["evaluation_id"]
    assert listed["data"][-1]["request"]["exclude"] == [4]


def test_three_point_reference_on_chosen_points(done):
    c, job_id = done
    ev = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={"reference": "three-point", "ref_points": [0, 2, 8]}).json()
    assert ev["references"]["three-point"]["ref_points"] == [0, 2, 8]
    r = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={"reference": "three-point", "ref_points": [0, 2, 8],
                                                         "exclude": [8]})
    assert r.status_code == 422 and "ref_points [8]" in r.json()["detail"]


def test_the_sigma_rule_lists_what_it_leaves_out(done):
    c, job_id = done
    ev = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={"outlier_sigma": 1.0}).json()
    for o in ev["outliers"]:
        assert abs(o["z"]) > 1.0 and o["index"] not in ev["points_used"]
    assert len(ev["points_used"]) + len(ev["outliers"]) == 9


@pytest.mark.parametrize("body, status, words", [
    ({"exclude": list(range(9))}, 422, "no measured point"),
    ({"exclude": list(range(7))}, 422, "at least 3"),
    ({"exclude": [99]}, 422, "[99]"),
    ({"exclude": [-1]}, 422, "exclude"),
    ({"reference": "best"}, 422, "reference"),
    ({"outlier_sigma": 0}, 422, "outlier_sigma"),
    ({"bogus": 1}, 422, "bogus"),
])
def test_bad_requests_name_what_is_wrong(done, body, status, words):
    c, job_id = done
    r = c.post(f"/api/v1/jobs/{job_id}/evaluate", json=body)
    assert r.status_code == status and words in r.text, r.text


def test_unknown_job_is_404_and_writes_need_a_token(done):
    c, job_id = done
    assert c.post("/api/v1/jobs/999/evaluate", json={}).status_code == 404
    assert c.get("/api/v1/jobs/999/evaluations").status_code == 404
    r = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={}, headers={"Authorization": "Bearer nope"})
    assert r.status_code == 401


def planted(n_side=4, bump_mm=0.8, seed=3):
    """A tilted plane with small noise on a grid, one point raised by ``bump_mm``, as stored points
    and readings (height = -mean v, backend/plans/jobs.py)."""
    rng = np.random.default_rng(seed)
    points, readings = [], []
    for i in range(n_side * n_side):
        x, y = 1000.0 * (i % n_side), 1000.0 * (i // n_side)
        h = 1e-4 * x - 2e-4 * y + rng.normal(0, 0.01) + (bump_mm if i == 5 else 0.0)
        points.append(PointPublic(index=i, x_mm=x, y_mm=y, label=f"P{i}", state="measured", height_mm=h,
                                  spread_mm=0.001, centring_residual_mm=0.01, n_readings=3, sequence=i + 1))
        readings += [{"point_index": i, "v_mm": -h + e, "h_mm": 0.0} for e in (-0.001, 0.0, 0.001)]
    return points, readings


def test_sigma_rule_finds_the_planted_bump_and_only_it():
    points, readings = planted()
    ev = evaluate_job(points, readings, EvaluateRequest(outlier_sigma=2.5), None, None, False)
    assert [o["index"] for o in ev["outliers"]] == [5] and ev["outliers"][0]["label"] == "P5"
    assert 5 not in ev["points_used"]
    assert ev["flatness_mm"] < 0.1  # the rest is flat to the noise
    kept = evaluate_job(points, readings, EvaluateRequest(), None, None, False)
    assert kept["flatness_mm"] > 0.7  # without the rule the bump is in


def test_every_point_excluded_is_an_error():
    points, readings = planted()
    with pytest.raises(EvaluationError, match="no measured point"):
        evaluate_job(points, readings, EvaluateRequest(exclude=list(range(16))), None, None, False)
