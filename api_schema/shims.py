"""Shape of ``laseralign shims --json``: the shims that put a machine's feet in one plane
(backend/analysis/shims.py, docs/levelling.md). Feet are numbered by their 0-based data row."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from api_schema.flatness import FlatnessPlane

ShimReference = Literal["minimum-shim", "least-squares", "three-point"]


class ShimsResult(BaseModel):
    model_config = ConfigDict(extra="forbid")

    reference: ShimReference
    shims_mm: list[float] = Field(description="shim under each foot (>= 0), in data-row order; with a "
                                              "shim set, the total of that foot's stack")
    total_mm: float = Field(description="sum of shims_mm")
    plane: FlatnessPlane = Field(description="the plane the shimmed feet lie in, z = a*x + b*y + c_mm")
    residual_mm: list[float] = Field(description="shims_mm minus the ideal shim: the foot's height above (+) "
                                                 "or below (-) the plane after shimming; zeros without a shim set")
    ideal_shims_mm: list[float] = Field(description="plane height minus foot height at each foot")
    heights_mm: list[float] = Field(description="the measured foot heights, as read")
    labels: list[str] | None = Field(default=None, description="the CSV's label column, if it has one")
    ref_points: list[int] | None = Field(default=None, description="three-point reference feet (data rows)")
    shim_set_mm: list[float] | None = Field(default=None, description="available thicknesses, ascending")
    max_pieces: int | None = Field(default=None, description="most shims stacked under one foot")
    pieces_mm: list[list[float]] | None = Field(default=None, description="the stack under each foot, "
                                                                          "thickest first")
    max_abs_residual_mm: float = Field(description="largest |residual_mm|")
