"""Sim-only routes: the truth behind the simulated world, for end-to-end accuracy checks."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from backend.api.deps import Service

router = APIRouter(prefix="/api/v1/sim", tags=["sim"])


@router.get("/truth")
def truth(service: Service, job_id: Annotated[int | None, Query(ge=1)] = None) -> dict:
    """True surface heights (at a job's points when ``job_id`` is given), transmitter pose and the
    detector's true position. 404 on real hardware."""
    world = service.world()
    if world is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no simulated world: the device is real hardware")
    out = world.truth()
    if job_id is not None:
        pts = service.repo.points(job_id)
        out["points"] = [{"index": p.index, "x_mm": p.x_mm, "y_mm": p.y_mm,
                          "height_mm": float(world.surface_height_mm(p.x_mm, p.y_mm))} for p in pts]
    return out
