from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.effects import Rig, make_effect
from sim.params import NOMINAL
from sim.plant import Plant


def nominal_model_doc(drive=NOMINAL) -> dict:
    keys = ("resistance_ohm", "inductance_h", "torque_constant_nm_per_a", "back_emf_constant_v_s_per_rad",
            "inertia_kg_m2", "viscous_damping_nm_s_per_rad", "gear_ratio", "supply_voltage_v")
    return {"kind": "dc_motor_gear", **{k: getattr(drive, k) for k in keys}}


def repo_root() -> Path:
    p = Path(__file__).resolve()
    for parent in p.parents:
        if (parent / "pyproject.toml").exists():
            return parent
    raise RuntimeError("repo root not found")


SHARED_REAL = repo_root().parent / "shared" / "data" / "real"


def excitation(n: int = 5000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-4, 4, n // 100 + 1), 100)[:n]
    m = min(800, n // 3)
    u[n // 3:n // 3 + m] = np.linspace(-1.5, 1.5, m)
    return u


def sim_log(*effects, n: int = 5000, seed: int = 1, noise_a: float = 0.003) -> dict[str, np.ndarray]:
    rig = Rig(effects=tuple(effects) + (make_effect("current_sensor_noise", std_a=noise_a),))
    tr = Plant(rig, seed=seed).run(excitation(n))
    return {k: tr[k] for k in ("t_s", "voltage_v", "current_a", "theta_rad")}


@pytest.fixture
def model_doc() -> dict:
    """The simulator's exact drive: no drive refit (that is tested on its own, test_robust.py)."""
    return {**nominal_model_doc(), "drive_tolerance": 0.0}
