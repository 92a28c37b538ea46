"""Sim-only routes: the truth behind the simulated world, for end-to-end accuracy checks, and changes
to the simulated floor between measurements. The world is the one the device factory built
(``service.world()``, None on real hardware): no route asks whether the device is simulated."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from api_schema.sim import SimAdjust
from backend.api.deps import MAX_ID, Auth, Service
from sim.surfaces import Disc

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


@router.post("/adjust")
def adjust(body: SimAdjust, service: Service, _: Auth) -> dict:
    """Raise (or lower) a flat disc of the simulated floor: every placement from now on stands on the
    changed surface. Returns the truth with the new surface. 404 on real hardware."""
    world = service.world()
    if world is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no simulated world: the device is real hardware")
    world.surface = world.surface + Disc(delta_mm=body.delta_mm, centre_x_mm=body.x_mm, centre_y_mm=body.y_mm,
                                         radius_mm=body.radius_mm)
    return world.truth()
