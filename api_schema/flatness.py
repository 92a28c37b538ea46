"""Shapes of flatness evaluation: the measured-point CSV row and the JSON result."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

FlatnessReference = Literal["least-squares", "three-point", "minimum-zone"]


class FlatnessPointRow(BaseModel):
    """One data row of a points CSV (header ``x_mm,y_mm,height_mm[,u_mm]``), in measurement order."""

    model_config = ConfigDict(extra="forbid")

    x_mm: float = Field(allow_inf_nan=False)
    y_mm: float = Field(allow_inf_nan=False)
    height_mm: float = Field(allow_inf_nan=False)
    u_mm: float | None = Field(
        default=None, ge=0, allow_inf_nan=False, description="standard uncertainty of height_mm"
    )


class FlatnessPlane(BaseModel):
    """Reference plane z = a*x + b*y + c_mm."""

    a: float = Field(description="slope along x, mm/mm")
    b: float = Field(description="slope along y, mm/mm")
    c_mm: float = Field(description="plane height at x = y = 0")
    slope_x_mm_per_m: float
    slope_y_mm_per_m: float


class FlatnessDrift(BaseModel):
    """Laser drift from re-readings of the first point (sequence index = data-row number)."""

    sequence_index: list[float]
    height_mm: list[float]
    rate_mm_per_index: float
    drift_mm: float = Field(description="fitted drift between the first reading and the last revisit")
    corrected: bool = Field(description="whether the heights were corrected before evaluation")


class FlatnessBudgetRow(BaseModel):
    term: str
    u_mm: float = Field(description="contribution to the standard uncertainty of the flatness")


class FlatnessResult(BaseModel):
    reference: FlatnessReference
    flatness_mm: float = Field(description="peak-to-valley of deviations_mm")
    plane: FlatnessPlane = Field(description="the reference plane; for minimum-zone the zone's mid-plane")
    deviations_mm: list[float] = Field(description="signed height minus plane, one per point")
    point_rows: list[int] = Field(description="0-based data-row number of each entry of deviations_mm")
    contact_points: list[int] = Field(
        description="0-based data-row numbers of the points that set the flatness (upper and lower)"
    )
    upper_contact_points: list[int]
    lower_contact_points: list[int]
    ref_points: list[int] | None = Field(default=None, description="three-point reference rows")
    n_points: int
    tolerance_mm: float | None = None
    point_tolerance_mm: float | None = None
    flatness_passed: bool | None = Field(default=None, description="flatness_mm <= tolerance_mm")
    points_passed: list[bool] | None = Field(default=None, description="|deviation| <= point_tolerance_mm")
    passed: bool | None = Field(default=None, description="all requested checks passed")
    u_flatness_mm: float | None = Field(default=None, description="standard uncertainty of flatness_mm")
    expanded_uncertainty_mm: float | None = Field(
        default=None, description="k * u_flatness_mm; with a budget (Monte Carlo): the half-width about "
        "flatness_mm that covers the 95 % coverage interval")
    coverage_factor: float = 2.0
    uncertainty_method: Literal["monte-carlo", "linear"] | None = None
    near_limit: bool | None = Field(
        default=None, description="pass/fail is marginal: the tolerance lies inside the coverage interval "
        "(without a budget: |flatness_mm - tolerance_mm| < k * u_flatness_mm)"
    )
    coverage_interval_mm: list[float] | None = Field(
        default=None, description="95 % coverage interval of the true flatness (Monte Carlo, GUM-S1)")
    bias_mm: float | None = Field(
        default=None, description="Monte Carlo estimate of the upward bias of the evaluation under noise")
    budget: list[FlatnessBudgetRow] | None = Field(
        default=None, description="contribution of each uncertainty term to u_flatness_mm, largest first")
    drift: FlatnessDrift | None = None
