"""Sim-only routes: the truth behind the simulated world, for end-to-end accuracy checks."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from backend.api.deps import MAX_ID, Service

router = APIRouter(prefix="/api/v1/sim", tags=["sim"])


@router.get("/truth")
def truth(service: Service, job_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None) -> dict:
    """True surface heights (at a job's points when ``job_id`` is given), transmitter pose and the
    detector's true position. 404 on real hardware."""
    world = service.world()
    if world is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no simulated world: the device is real hardware")
    out = world.truth()
    if job_id is not None:
        pts = service.repo.points(job_id)
        placed = getattr(service.devices.get("default"), "placements", {})
        out["points"] = []
        for p in pts:
            row = {"index": p.index, "x_mm": p.x_mm, "y_mm": p.y_mm,
                   "height_mm": float(world.surface_height_mm(p.x_mm, p.y_mm))}
            if p.index in placed:  # where the simulated operator really put the detector
                q = placed[p.index]
                row.update(placed_x_mm=q.x_mm, placed_y_mm=q.y_mm,
                           placed_height_mm=float(world.surface_height_mm(q.x_mm, q.y_mm)))
            out["points"].append(row)
    return out
