"""Shapes of the health and simulator-demo documents."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class HealthPublic(BaseModel):
    status: str
    device: str
    version: str


class StepResponsePublic(BaseModel):
    step_rad: float
    t_s: list[float] = Field(description="sample times, 500 Hz")
    theta_rad: list[float] = Field(description="encoder reading of the head angle")
    voltage_v: list[float]
    current_a: list[float]


class SimAdjust(BaseModel):
    """The disc form of a change to the simulated floor: raise (delta > 0) or lower a flat disc, as a
    shim under a machine foot or a settling slab would, between two measurements."""

    model_config = ConfigDict(extra="forbid")
    x_mm: float = Field(ge=-1e6, le=1e6, description="centre of the disc on the floor")
    y_mm: float = Field(ge=-1e6, le=1e6)
    radius_mm: float = Field(gt=0, le=1e6)
    delta_mm: float = Field(ge=-100, le=100, description="height change inside the disc")
