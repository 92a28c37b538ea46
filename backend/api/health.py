"""Health and simulator-demo routes (thin: all work is done by sim/ and the state object)."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Depends, Query, Request

from api_schema.sim import HealthPublic, StepResponsePublic
from backend.bench.sim import KI_V_PER_RAD_S, KP_V_PER_RAD
from sim.plant import Plant
from sim.rig import reference_rig

router = APIRouter(prefix="/api/v1", tags=["health"])


def get_settings(request: Request):
    return request.app.state.settings


@router.get("/health", response_model=HealthPublic)
def health(settings: Annotated[object, Depends(get_settings)]) -> HealthPublic:
    return HealthPublic(status="ok", device=settings.device, version="0.1.0")


@router.get("/sim/step-response", response_model=StepResponsePublic)
def step_response(
    settings: Annotated[object, Depends(get_settings)],
    step_rad: Annotated[float, Query(gt=-3.1416, lt=3.1416, description="step of the head angle")] = 0.5,
    duration_s: Annotated[float, Query(gt=0.0, le=20.0)] = 3.0,
) -> StepResponsePublic:
    """Step response of the reference rig under the benchmark PI loop (simulated, full 500 Hz)."""
    plant = Plant(reference_rig(), seed=settings.sim_seed)
    n = int(round(duration_s * 500))
    tr = plant.run_pi(np.full(n, step_rad), KP_V_PER_RAD, KI_V_PER_RAD_S)
    return StepResponsePublic(
        t_s=tr["t_s"].tolist(), theta_rad=tr["theta_rad"].tolist(), voltage_v=tr["voltage_v"].tolist(),
        current_a=tr["current_a"].tolist(), step_rad=step_rad,
    )
