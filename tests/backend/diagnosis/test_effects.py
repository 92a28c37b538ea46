"""Each catalog effect is recovered (ranked first, parameters close) from a sim log generated with it."""

from __future__ import annotations

import numpy as np
import pytest

from backend.analysis.diagnosis import diagnose
from sim.effects import make_effect

from .conftest import sim_log

CASES = [
    ("coulomb_friction", {"torque_nm": 3e-4}, "torque_nm"),
    ("stribeck_friction", {"coulomb_nm": 2e-4, "static_nm": 8e-4, "stribeck_velocity_rad_s": 60.0}, "static_nm"),
    ("viscous_mismatch", {"scale": 1.6}, "scale"),
    ("inertia_mismatch", {"scale": 1.6}, "scale"),
    ("backlash", {"width_head_rad": 8e-3}, "width_head_rad"),
    ("input_deadzone", {"voltage_v": 0.3}, "voltage_v"),
    ("input_saturation", {"limit_v": 3.0}, "limit_v"),
    ("input_delay", {"delay_s": 0.006}, "delay_s"),
    ("encoder_quantization", {"counts_per_rev": 512, "location": "head"}, "counts_per_rev"),
    ("cogging_torque", {"amplitude_nm": 3e-4, "periods_per_rev": 6}, "periods_per_rev"),
    ("current_sensor_offset", {"offset_a": 0.03}, "offset_a"),
]


@pytest.mark.parametrize(("name", "params", "key"), CASES, ids=[c[0] for c in CASES])
def test_effect_is_recovered(name, params, key, model_doc):
    rep = diagnose(sim_log(make_effect(name, **params)), model_doc, n_pairs=1)
    top = rep.effects[0]
    assert top.name == name
    assert top.shrink > 0.05
    rel = {"backlash": 0.3, "cogging_torque": 0.01}.get(name, 0.1)
    assert top.params[key] == pytest.approx(params[key], rel=rel, abs=1e-9)
    assert [e.name for e in rep.effects].count(name) == 1 and len(rep.effects) == 11
    assert np.isfinite([e.error_after for e in rep.effects]).all()
