"""Shapes of a live levelling job (issue 13): the feet of a machine, each watched by its own
detector, refreshed by the transmitter cycling between them (docs/levelling.md).

``GET /api/v1/jobs/{id}/live`` returns ``LiveState``; the stream pushes the same document with
``"type": "live"`` and ``"job_id"`` at every foot update. Heights are the surface height at each
foot (up = +), from the PSD's vertical reading; deviation and shim follow the job's reference
(backend/analysis/shims.py, the same numbers as ``laseralign shims``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from api_schema.shims import ShimReference

MAX_DETECTORS = 8


class LiveFoot(BaseModel):
    """A machine foot to level: where it stands on the floor and its name (A, B, 'front left'...)."""

    model_config = ConfigDict(extra="forbid")
    x_mm: float = Field(ge=-1e6, le=1e6)
    y_mm: float = Field(ge=-1e6, le=1e6)
    label: str = Field(min_length=1, max_length=40, pattern=r"^[^<>&\"']+$",
                       description="shown on the foot's tile; unique within the job")


class LiveFootState(BaseModel):
    label: str
    x_mm: float
    y_mm: float
    detector: int | None = Field(default=None, description="index of the detector on this foot (0 = the first)")
    height_mm: float | None = Field(default=None, description="surface height at the foot, latest reading")
    deviation_mm: float | None = Field(default=None, description="foot height minus the reference plane (+: high)")
    shim_mm: float | None = Field(default=None, description="shim to add under the foot (>= 0; with a shim set, "
                                  "the stack's total)")
    in_tolerance: bool | None = Field(default=None, description="|shim_mm| within the job's tolerance_mm")
    updated_at_s: float | None = Field(default=None, description="job time of the latest reading")
    age_s: float | None = Field(default=None, description="time since the latest reading, now")
    spread_mm: float | None = None
    n_readings: int = 0
    soft_foot_mm: float | None = Field(default=None, description="height change when the bolt was loosened "
                                       "(soft-foot check); null if not checked")
    state: Literal["waiting", "live", "lost"] = "waiting"


class LiveState(BaseModel):
    job_id: int
    state: str = Field(description="the job's state")
    reference: ShimReference
    tolerance_mm: float
    cycle_s: float | None = Field(default=None, description="median time between two refreshes of the same foot")
    cycles: int = Field(default=0, description="complete cycles over every foot so far")
    t_s: float = Field(description="job time now")
    plane: dict | None = Field(default=None, description="the reference plane z = a*x + b*y + c_mm")
    total_shim_mm: float | None = None
    all_in_tolerance: bool = False
    feet: list[LiveFootState]
    soft_foot: dict | None = Field(default=None, description="a soft-foot check under way: label, step, text")


class SoftFootRequest(BaseModel):
    """``POST /api/v1/jobs/{id}/soft-foot``: start the guided soft-foot check of one foot."""

    model_config = ConfigDict(extra="forbid")
    label: str = Field(min_length=1, max_length=40, description="the foot to check")
