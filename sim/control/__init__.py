"""The transmitter's control loop (thesis ch. 4) as pure code: controllers, metrics, design tools.

Contract used by the firmware twin and the localization plans: ``ControlInput``, ``Controller``,
``make_controller``/``CONTROLLER_NAMES``, ``run_closed_loop``, ``step_metrics`` and
``min_time_bound_s``. docs/controllers.md describes the designs.
"""

from sim.control.base import ControlInput, Controller, shortest_path_error_rad
from sim.control.bound import min_time_bound_s
from sim.control.loop import run_closed_loop
from sim.control.metrics import itae_simpson, step_metrics
from sim.control.registry import CONTROLLER_NAMES, make_controller

__all__ = [
    "CONTROLLER_NAMES",
    "ControlInput",
    "Controller",
    "itae_simpson",
    "make_controller",
    "min_time_bound_s",
    "run_closed_loop",
    "shortest_path_error_rad",
    "step_metrics",
]
