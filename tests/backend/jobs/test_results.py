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


def test_each_window_is_redone_with_the_jobs_final_wander_evidence():
    """point_inputs: a window with its white part and OU factor gets u^2 = white + E[C] L^3 f from
    the job's final evidence, and enters the Monte Carlo's draw of C; a window whose own spread
    showed more wander (white_only false, larger u) keeps its own figure; without the evidence
    every stored u stays."""
    import numpy as np

    from backend.jobs.results import point_inputs

    pts = [pt(i, 1000.0 * (i % 2), 1000.0 * (i // 2), 0.0) for i in range(4)]
    stats = {
        "0": {"t_s": 0.0, "u_repeat_mm": 0.0009, "n_eff": 400.0, "distance_m": 5.0, "white_var_mm2": 1e-7,
              "ou_factor": 0.1, "white_only": True},  # a long window on a quiet floor
        "1": {"t_s": 5.0, "u_repeat_mm": 0.0030, "n_eff": 10.0, "distance_m": 10.0, "white_var_mm2": 1e-5,
              "ou_factor": 0.9, "white_only": True},  # a short window, u from the evidence at its time
        "2": {"t_s": 9.0, "u_repeat_mm": 0.0200, "n_eff": 30.0, "distance_m": 10.0, "white_var_mm2": 3e-6,
              "ou_factor": 0.7, "white_only": False},  # saw more wander than the job's evidence
        "3": {"t_s": 12.0, "u_repeat_mm": 0.0040, "n_eff": 50.0},  # an older job's statistics
    }
    levels = [4e-9, 2e-9, 0.0, 0.0]
    c = float(np.mean(levels))
    inp = point_inputs(pts, stats, {"c_levels_mm2_per_m3": levels, "tau_s": 0.3, "windows": 3})
    g, lv = inp["wander"]
    np.testing.assert_allclose(g, [125.0 * 0.1, 1000.0 * 0.9, 0.0, 0.0])
    np.testing.assert_allclose(lv, levels)
    np.testing.assert_allclose(inp["u_repeat_mm"], [np.sqrt(1e-7 + c * 12.5), np.sqrt(1e-5 + c * 900.0), 0.02, 0.004])
    plain = point_inputs(pts, stats)
    assert plain["wander"] is None
    np.testing.assert_allclose(plain["u_repeat_mm"], [0.0009, 0.0030, 0.02, 0.004])
    # the stored document reaches the budget through job_results: the Monte Carlo mixes over C
    heights = [pt(i, 1000.0 * (i % 2), 1000.0 * (i // 2), 0.01 * i * i) for i in range(4)]
    with_ev = job_results(heights, None, point_stats=stats, n_samples=200,
                          wander_evidence={"c_levels_mm2_per_m3": levels})
    without = job_results(heights, None, point_stats=stats, n_samples=200)
    assert with_ev["point_uncertainty"][1]["budget"]["repeatability"] != \
        without["point_uncertainty"][1]["budget"]["repeatability"]
