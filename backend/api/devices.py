"""Devices: status, and connecting another one (the simulator, or a serial URL)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import Admin, Service
from backend.devices.link import DeviceError
from backend.jobs.runner import JobError

router = APIRouter(prefix="/api/v1/devices", tags=["devices"])


class DeviceConnect(BaseModel):
    model_config = ConfigDict(extra="forbid")
    device: str = Field(min_length=1, max_length=500, description="'sim', 'URL_TX,URL_DET[,URL_DET1,...]' or "
                                                                  "'socket://host:PORT[?detectors=N]'",
                        examples=["sim", "/dev/ttyUSB0,/dev/ttyUSB1", "socket://127.0.0.1:7000"])
    name: str = Field(default="default", pattern=r"^[A-Za-z0-9_-]{1,32}$")


@router.get("")
def devices(service: Service) -> dict:
    return {"devices": {name: dev.status() for name, dev in service.devices.items()}}


@router.post("/connect")
async def connect(body: DeviceConnect, service: Service, _: Admin) -> dict:
    """Open the new link, then close the old one (a bad URL leaves the old device connected)."""
    try:
        await service.connect(body.device, body.name)
    except JobError:
        raise  # 409: the device is in use
    except (ValueError, OSError, TimeoutError, DeviceError) as exc:
        raise HTTPException(status.HTTP_400_BAD_REQUEST, f"cannot connect {body.device!r}: {exc}") from None
    return {"devices": {name: dev.status() for name, dev in service.devices.items()}}
