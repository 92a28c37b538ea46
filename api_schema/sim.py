"""Shapes of the health and simulator-demo documents."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field


class LinkHealth(BaseModel):
    """One device link (transmitter or detector) as the service sees it."""

    connected: bool
    state: Literal["connecting", "connected", "reconnecting", "stalled", "disconnected"] = Field(
        description="reconnecting: the link is lost and the driver is reconnecting with backoff; stalled: "
                    "connected, but no telemetry/frames for 2 s while a job runs")
    since: str | None = Field(default=None, description="ISO time the link was lost or stalled")
    reason: str | None = None
    link: str = Field(description="the transport (serial URL, pty path, sim:tx)")
    reconnects: int = 0
    reboots: int = Field(default=0, description="sessions the device started anew (new boot id, numbering restarted)")
    last_reboot: str | None = None
    name: str | None = Field(default=None, description="a detector's link and frame sender: det, det1, ... "
                                                       "(null for the transmitter)")
    label: str | None = Field(default=None, description="how messages name this detector: 'detector' (detector 0), "
                                                        "'detector 1 (det1)', ...")


class DeviceHealth(BaseModel):
    connected: bool = Field(description="every link (the transmitter's and each detector's) connected")
    transmitter: LinkHealth
    detector: LinkHealth = Field(description="detector 0 (link det)")
    detectors: list[LinkHealth] = Field(default_factory=list, description="every detector, by index 0..N-1 "
                                                                          "(link det, det1, ...)")


class HealthPublic(BaseModel):
    status: Literal["ok", "degraded"] = Field(description="degraded while any device link (the transmitter's or "
                                                           "any detector's) is down or stalled")
    device: str
    version: str
    reason: str | None = Field(default=None, description="why degraded, in words; null when ok")
    devices: dict[str, DeviceHealth] = Field(default_factory=dict, description="per device pair (name: default, ...)")


class StepResponsePublic(BaseModel):
    step_rad: float
    t_s: list[float] = Field(description="sample times, 500 Hz")
    theta_rad: list[float] = Field(description="encoder reading of the head angle")
    voltage_v: list[float]
    current_a: list[float]


class SimAdjustDisc(BaseModel):
    """The disc form of a change to the simulated floor: raise (delta > 0) or lower a flat disc, as a
    shim under a machine foot or a settling slab would, between two measurements."""

    model_config = ConfigDict(extra="forbid")
    x_mm: float = Field(ge=-1e6, le=1e6, description="centre of the disc on the floor")
    y_mm: float = Field(ge=-1e6, le=1e6)
    radius_mm: float = Field(gt=0, le=1e6)
    delta_mm: float = Field(ge=-100, le=100, description="height change inside the disc")


class SimAdjustFoot(BaseModel):
    """The foot form: raise (delta > 0) or lower one foot of a live job, as a jack screw turned or a
    shim added would; the detector standing on it moves up with it (sim/world.py bump_detector)."""

    model_config = ConfigDict(extra="forbid")
    job_id: int = Field(ge=1, le=2**62, description="a live job")
    label: str = Field(min_length=1, max_length=40, description="the foot's label in the job")
    delta_mm: float = Field(ge=-100, le=100, description="height change of the foot")


SimAdjust = Annotated[SimAdjustDisc | SimAdjustFoot, Field(description=(
    "either the disc form {x_mm, y_mm, radius_mm, delta_mm} or the foot form {job_id, label, delta_mm}"))]
