"""Shapes of the health and simulator-demo documents."""

from __future__ import annotations

from pydantic import BaseModel, Field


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
