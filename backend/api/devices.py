"""Device status."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import Service

router = APIRouter(prefix="/api/v1/devices", tags=["devices"])


@router.get("")
def devices(service: Service) -> dict:
    out = {}
    for name, dev in service.devices.items():
        status = getattr(dev, "status", None)
        out[name] = status() if callable(status) else {"name": name}
    return {"devices": out}
