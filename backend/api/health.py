"""Health and simulator-demo routes (thin: all work is done by sim/ and the state object)."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Depends, Query, Request

from api_schema.sim import DeviceHealth, HealthPublic, StepResponsePublic
from sim.params import KI_V_PER_RAD_S, KP_V_PER_RAD
from sim.plant import Plant
from sim.rig import reference_rig

router = APIRouter(prefix="/api/v1", tags=["health"])


def get_settings(request: Request):
    return request.app.state.settings


def _why(name: str, which: str, link: dict) -> str:
    since = f" since {link['since']}" if link.get("since") else ""
    return f"{name} {which} {link['state']}{since}: {link.get('reason') or 'no reason given'}"


def health_of(service, device_setting: str) -> HealthPublic:
    """``ok`` when every device link is connected and moving on, ``degraded`` (with the reason) otherwise."""
    devices, reasons = {}, []
    for name, node in (getattr(service, "devices", None) or {}).items():
        link_health = getattr(node, "link_health", None)
        if link_health is None:
            continue
        h = link_health()
        dets = h.get("detectors") or [h["detector"]]
        devices[name] = DeviceHealth(connected=h["connected"], transmitter=h["transmitter"], detector=h["detector"],
                                     detectors=dets)
        links = [("transmitter", h["transmitter"])] + [(d.get("label") or "detector", d) for d in dets]
        reasons += [_why(name, which, link) for which, link in links if link["state"] != "connected"]
    return HealthPublic(status="degraded" if reasons else "ok", device=device_setting, version="0.1.0",
                        reason="; ".join(reasons) or None, devices=devices)


@router.get("/health", response_model=HealthPublic)
def health(request: Request, settings: Annotated[object, Depends(get_settings)]) -> HealthPublic:
    """``ok`` when every device link is connected and moving on, ``degraded`` (with the reason) otherwise."""
    return health_of(getattr(request.app.state, "service", None), settings.device)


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
