"""Shapes of the flatness workbench (issue 14): re-evaluation of stored jobs, assets (the machine or
floor being measured) and their history, comparison of two jobs. Units in names."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from api_schema.flatness import FlatnessReference

PointIndex = Annotated[int, Field(ge=0, le=100000)]


class EvaluateRequest(BaseModel):
    """Evaluate a job again from its stored readings: other exclusions, reference or tolerance."""

    model_config = ConfigDict(extra="forbid")
    exclude: list[PointIndex] = Field(default_factory=list, max_length=2000,
                                      description="point indices left out of the evaluation (a chip, a bolt hole)")
    outlier_sigma: float | None = Field(default=None, gt=0, le=100, description=(
        "also leave out points whose deviation from the least-squares plane exceeds this many standard "
        "deviations of the residuals; they are listed in `outliers`, never dropped silently"))
    reference: FlatnessReference = Field(default="minimum-zone",
                                         description="the reference whose flatness is `flatness_mm` at the top level")
    ref_points: list[PointIndex] | None = Field(default=None, min_length=3, max_length=3,
                                                description="three point indices for the three-point reference")
    tolerance_mm: float | None = Field(default=None, gt=0, le=1e6,
                                       description="tolerance for the verdict; default: the job's")


class Outlier(BaseModel):
    index: int
    label: str | None = None
    deviation_mm: float = Field(description="from the least-squares plane of the points before the rule")
    z: float = Field(description="deviation in standard deviations of the residuals")


class AssetCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=200)
    description: str = Field(default="", max_length=4000)


class AssetJob(BaseModel):
    id: int
    state: str
    created_at: str
    n_measured: int
    flatness_mm: float | None = Field(description="minimum-zone flatness (None: fewer than 3 measured points)")
    least_squares_flatness_mm: float | None = None
    tolerance_mm: float | None = None
    passed: bool | None = None


class AssetPublic(BaseModel):
    id: int
    name: str
    description: str
    created_at: str
    jobs: list[AssetJob] = Field(description="the asset's jobs over time, oldest first, with their flatness")


class AssetsPublic(BaseModel):
    data: list[AssetPublic]
    count: int


CompareAlign = Literal["none", "least-squares", "ref-points"]


class ComparePoint(BaseModel):
    label: str | None
    x_mm: float
    y_mm: float
    from_index: int
    to_index: int
    from_height_mm: float
    to_height_mm: float
    difference_mm: float = Field(description="to minus from, after the alignment")


class CompareResult(BaseModel):
    asset_id: int
    from_job: int
    to_job: int
    align: CompareAlign
    matched_by: Literal["label", "position"]
    ref_points: list[int] | None = Field(default=None, description="align=ref-points: the from-job point indices used")
    points: list[ComparePoint]
    flatness_from_mm: float = Field(description="minimum-zone flatness of the common points, first job")
    flatness_to_mm: float
    flatness_change_mm: float = Field(description="flatness_to_mm - flatness_from_mm")
    difference_pv_mm: float = Field(description="peak to valley of the differences")
    difference_rms_mm: float
    unmatched_from: list[int] = Field(default_factory=list)
    unmatched_to: list[int] = Field(default_factory=list)


class MergeRequest(BaseModel):
    """Jobs measured from different transmitter stations over one floor frame, merged by label."""

    model_config = ConfigDict(extra="forbid")
    jobs: list[Annotated[int, Field(ge=1, le=2**62)]] = Field(min_length=2, max_length=50,
                                                              description="the first job's laser plane is the frame")
