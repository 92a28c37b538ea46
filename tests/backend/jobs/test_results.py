"""Job results from stored points."""

from api_schema.jobs import PointPublic
from backend.jobs.results import job_results


def pt(i, x, y, h):
    return PointPublic(index=i, x_mm=x, y_mm=y, state="measured", height_mm=h, spread_mm=0.01,
                       centring_residual_mm=0.01, n_readings=50)


def test_collinear_points_give_a_note_not_an_error():
    res = job_results([pt(0, 0, 0, 0.0), pt(1, 1000, 0, 0.1), pt(2, 2000, 0, 0.0)], None)
    assert res["references"] == {}
    assert "line" in res["note"]


def test_every_reference_is_evaluated_with_a_tolerance():
    pts = [pt(0, 0, 0, 0.0), pt(1, 1000, 0, 0.1), pt(2, 0, 1000, 0.0), pt(3, 1000, 1000, 0.3)]
    res = job_results(pts, 0.5)
    assert set(res["references"]) == {"least-squares", "minimum-zone", "three-point"}
    assert res["references"]["minimum-zone"]["passed"] is True
    assert res["references"]["minimum-zone"]["flatness_mm"] <= res["references"]["least-squares"]["flatness_mm"]
