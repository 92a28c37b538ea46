"""Closed-loop runner: a Controller stepping a Plant at the control rate (no wall clock)."""

from __future__ import annotations

import numpy as np

from sim.control.base import ControlInput, Controller
from sim.plant import Plant


def run_closed_loop(plant: Plant, controller: Controller, theta_ref_rad, omega_ref=None,
                    mode: str = "position") -> dict[str, np.ndarray]:
    """Run len(theta_ref_rad) samples. Sample k: sensors at t_k, command computed from them,
    applied over [t_k, t_k+1). The controller is reset with the first measured angle.

    Returns t_s, theta_rad (encoder), theta_true_rad, omega_true_rad_s, theta_ref_rad,
    omega_ref_rad_s, voltage_v (command) and current_a (sensor), one entry per sample."""
    ref = np.asarray(theta_ref_rad, dtype=float)
    n = ref.shape[0]
    wref = np.zeros(n) if omega_ref is None else np.asarray(omega_ref, dtype=float)
    out = {k: np.empty(n) for k in ("t_s", "theta_rad", "theta_true_rad", "omega_true_rad_s", "voltage_v",
                                    "current_a")}
    s = plant.measure()
    controller.reset(s.theta_rad)
    for k in range(n):
        out["t_s"][k] = s.t_s
        out["theta_rad"][k] = s.theta_rad
        out["current_a"][k] = s.current_a
        out["theta_true_rad"][k] = plant.theta_head_rad
        out["omega_true_rad_s"][k] = plant.omega_head_rad_s
        u = controller.update(ControlInput(t_s=s.t_s, theta_rad=s.theta_rad, current_a=s.current_a,
                                           theta_ref_rad=float(ref[k]), omega_ref_rad_s=float(wref[k]),
                                           mode=mode))
        out["voltage_v"][k] = u
        s = plant.step(u)
    out["theta_ref_rad"] = ref.copy()
    out["omega_ref_rad_s"] = wref.copy()
    return out
