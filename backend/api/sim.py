"""Sim-only routes: the truth behind the simulated world, for end-to-end accuracy checks, and changes
to the simulated floor between measurements. The world is the one the device factory built
(``service.world()``, None on real hardware): no route asks whether the device is simulated."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status

from api_schema.jobs import FINAL_STATES
from api_schema.sim import SimAdjust, SimAdjustFoot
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


def _adjust_foot(body: SimAdjustFoot, service) -> dict:
    job = service.repo.job(body.job_id)  # NotFound: 404
    if job.kind != "live":
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT,
                            f"job {body.job_id} is a {job.kind} job: the foot form raises a foot of a live job")
    labels = [f.label for f in job.spec.feet or []]
    if body.label not in labels:
        raise HTTPException(status.HTTP_404_NOT_FOUND,
                            f"job {body.job_id} has no foot {body.label!r}; its feet: {', '.join(labels)}")
    world = getattr(service.devices.get(job.spec.device), "world", None)
    if world is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no simulated world: the device is real hardware")
    if job.state in FINAL_STATES:
        raise HTTPException(status.HTTP_409_CONFLICT,
                            f"job {body.job_id} is {job.state}: its feet are no longer watched")
    index = labels.index(body.label)  # foot i stands on detector i
    try:
        world.bump_detector(dz_mm=body.delta_mm, index=index)
    except ValueError as exc:  # not placed yet
        raise HTTPException(status.HTTP_409_CONFLICT, f"foot {body.label!r} (detector {index}): {exc}") from None
    return {**world.truth(), "job_id": body.job_id, "label": body.label, "detector": index,
            "delta_mm": body.delta_mm}


@router.post("/adjust")
def adjust(body: SimAdjust, service: Service, _: Auth) -> dict:
    """Disc form ``{x_mm, y_mm, radius_mm, delta_mm}``: raise (or lower) a flat disc of the simulated
    floor; every placement from now on stands on the changed surface. Foot form ``{job_id, label,
    delta_mm}``: raise (or lower) a foot of a live job, its detector with it (a jack screw turned, a
    shim added). Returns the truth. 404 on real hardware, for an unknown job or foot label; 422 for
    a job that is not a live job."""
    if isinstance(body, SimAdjustFoot):
        return _adjust_foot(body, service)
    world = service.world()
    if world is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no simulated world: the device is real hardware")
    world.surface = world.surface + Disc(delta_mm=body.delta_mm, centre_x_mm=body.x_mm, centre_y_mm=body.y_mm,
                                         radius_mm=body.radius_mm)
    return world.truth()
