"""The second independent log source (gear_plant) and the "nothing in the catalog explains it"
answer on a full log whose gap comes from an effect outside the catalog (issue 12)."""

from __future__ import annotations

import numpy as np

from backend.analysis.diagnosis import gear_plant as gp
from backend.analysis.diagnosis.benchmark import CATALOG, make_case
from backend.analysis.diagnosis.engine import diagnose


def test_gear_plant_is_independent_of_the_fitter_and_of_bench_plant():
    src = open(gp.__file__).read()
    for mod in ("sim", "bench_plant", "NOMINAL"):
        assert f"import {mod}" not in src and f"from {mod}" not in src and f"{mod} import" not in src
    assert "from ." not in src
    log, effects, drive, _, _ = make_case(0, 5, ("backlash",), duration_s=1.0, generator="gear")
    assert set(log) == {"t_s", "voltage_v", "current_a", "theta_rad"} and len(log["t_s"]) == 500
    assert 0.9 <= drive["resistance_ohm"] / gp.DATASHEET["resistance_ohm"] <= 1.1
    assert np.ptp(log["theta_rad"]) > 0 and "band_head_rad" in effects["backlash"]
    rng = np.random.default_rng(0)
    for name in CATALOG:  # every catalog effect has a form of its own here
        assert gp.draw_effect(name, rng, 4.0)


def test_an_effect_outside_the_catalog_gives_nothing_in_the_catalog_explains_it():
    # a disturbance torque at two incommensurate frequencies, unrelated to angle, speed or
    # command: no catalog effect can take it, so the answer must not name one
    log, effects, _, _, _ = make_case(0, 3, ("external_torque",), duration_s=4.0, generator="gear")
    ref = diagnose(log, gp.model_doc(), nested=True, n_pairs=1)
    stall_nm = gp.DATASHEET["torque_constant_nm_per_a"] * np.max(np.abs(log["voltage_v"])) / gp.DATASHEET[
        "resistance_ohm"]
    assert effects["external_torque"]["torque_nm"] > 0.1 * stall_nm  # the disturbance is not small
    assert ref.found == []
    assert ref.unexplained.startswith("nothing in the catalog explains it")
    assert ref.reference["best_single_gain_over_refit"] < 0.05 or ref.significance < 2.0
