"""Job, grid, point and reading shapes (REST bodies and stored records). Units in names."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from api_schema.live import MAX_DETECTORS, LiveFoot
from api_schema.shims import ShimReference

JobKind = Literal["localize", "align", "measure", "flatness_grid", "live"]
JobState = Literal["queued", "running", "waiting_for_operator", "waiting_for_device", "paused",
                   "completed", "incomplete", "failed", "cancelled"]
ACTIVE_STATES = ("queued", "running", "waiting_for_operator", "waiting_for_device", "paused")
# completed: every point measured; incomplete: some measured, some failed; failed: none, or the job could not run
FINAL_STATES = ("completed", "incomplete", "failed", "cancelled")


class GridPoint(BaseModel):
    model_config = ConfigDict(extra="forbid")
    x_mm: float
    y_mm: float
    label: str | None = None


class RectangularGrid(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["rectangular"] = "rectangular"
    rows: int = Field(ge=1, le=100)
    columns: int = Field(ge=1, le=100)
    spacing_x_mm: float = Field(gt=0)
    spacing_y_mm: float = Field(gt=0)
    origin_x_mm: float = 0.0
    origin_y_mm: float = 0.0
    cells_off: list[tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]]] = Field(
        default_factory=list, max_length=10000,
        description="[row, column] pairs (1-based, as in the labels R<row>C<col>) not measured: obstacles")

    @model_validator(mode="after")
    def _cells_in_grid(self):
        bad = [list(c) for c in self.cells_off if c[0] > self.rows or c[1] > self.columns]
        if bad:
            raise ValueError(f"cells_off {bad} lie outside the {self.rows} x {self.columns} grid")
        if len(set(self.cells_off)) >= self.rows * self.columns:
            raise ValueError("cells_off switches off every cell of the grid")
        return self


class UnionJackGrid(BaseModel):
    """The Union Jack pattern of surface plates (ASME B89.3.7, Moody's eight lines): the four edges,
    the two diagonals and the two centre lines of a rectangle, each line divided into ``segments``
    equal steps (even, so the lines cross at stations)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["union_jack"] = "union_jack"
    length_x_mm: float = Field(ge=1.0, le=1e5, description="at least 1 mm")
    width_y_mm: float = Field(ge=1.0, le=1e5, description="at least 1 mm")
    segments: int = Field(default=4, ge=2, le=100, multiple_of=2, description="steps along every line (even)")
    origin_x_mm: float = 0.0
    origin_y_mm: float = 0.0


class CircularGrid(BaseModel):
    """Flange: points on concentric rings (radii in mm), equally spaced, starting at start_angle."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["circular"] = "circular"
    radii_mm: list[Annotated[float, Field(gt=0)]] = Field(min_length=1, max_length=20)
    points_per_ring: int = Field(ge=3, le=360)
    centre_x_mm: float = 0.0
    centre_y_mm: float = 0.0
    start_angle_rad: float = 0.0


class FreeGrid(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["free"] = "free"
    points: list[GridPoint] = Field(min_length=1, max_length=2000)


Grid = Annotated[RectangularGrid | CircularGrid | FreeGrid | UnionJackGrid, Field(discriminator="kind")]


class SimOperator(BaseModel):
    """Simulated operator (sim only): where the detector really lands relative to the plan."""

    model_config = ConfigDict(extra="forbid")
    placement_error_mm: float = Field(default=20.0, ge=0, le=500, description="uniform in a disc of this radius")
    yaw_error_rad: float = Field(default=0.02, ge=0, le=0.5)
    seed: int = 0


class Instrument(BaseModel):
    """What the uncertainty budget may assume beside the job's own readings (docs/measurement.md
    section 3): the instrument's data sheet and the floor class. A field left null keeps the
    service's default (the conservative figure in parentheses)."""

    model_config = ConfigDict(extra="forbid")
    psd_scale_u: float | None = Field(default=None, ge=0, le=0.1, description=(
        "relative standard uncertainty of the PSD's scale (0.003)"))
    psd_nonlinearity_at_edge_mm: float | None = Field(default=None, ge=0, le=1, description=(
        "the PSD's non-linearity bound at half its height (0.01 mm)"))
    mast_mm: float | None = Field(default=None, gt=0, le=5000, description="detector mast length (1000 mm)")
    tilt_sigma_rad: float | None = Field(default=None, ge=0, le=0.05, description=(
        "levelling tolerance of the mast per axis (0.002 rad)"))
    subgrid_slope_rms_mm_per_m: float | None = Field(default=None, ge=0, le=50, description=(
        "the floor class's rms slope between grid points, which no grid sees: a pilot survey on a "
        "dense grid or the class's figure (1.5 mm/m)"))
    subgrid_slope_factors: list[float] | None = Field(default=None, max_length=500, description=(
        "per-floor rms slopes of the pilot survey relative to their rms: how the slope varies from "
        "floor to floor of the class (none: the same on every floor)"))


class QualityGate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    max_spread_mm: float = Field(default=0.05, gt=0, description="std of the PSD readings in the window")
    max_centring_residual_mm: float = Field(default=0.5, gt=0)
    window_s: float = Field(default=3.0, gt=0, le=10, description="shortest measuring window: at least ~10 "
                            "correlation times of the beam wander (0.3 s indoors), or its effect cannot be seen")
    target_u_mm: float = Field(default=0.004, gt=0, description="average until the standard uncertainty of the "
                               "point's mean (from the effective sample count) is this small ...")
    max_window_s: float = Field(default=12.0, gt=0, le=120, description="... or this much time has passed")
    max_attempts: int = Field(default=3, ge=1, le=10)


class JobCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: JobKind
    device: str = "default"
    grid: Grid | None = None
    point: GridPoint | None = Field(default=None, description="target point for localize/align/measure")
    tolerance_mm: float | None = Field(default=None, gt=0)
    unattended: bool = Field(default=False, description="sim: the simulated operator confirms each placement")
    operator: SimOperator = Field(default_factory=SimOperator)
    quality: QualityGate = Field(default_factory=QualityGate)
    drift_check: bool = Field(default=True, description="revisit the first point at the end (grid jobs)")
    drift_check_every: int | None = Field(default=None, ge=1, description="also revisit point 0 every k points")
    drift_check_every_s: float | None = Field(default=None, gt=0,
                                              description="also revisit point 0 when this much time has passed")
    warmup_wait: bool = Field(default=False, description="at the first point, wait until the laser height has "
                              "stopped creeping (warm-up); the job result gets ready: true/false")
    drift_correct: bool = Field(default=False, description="subtract the fitted laser drift from the heights")
    instrument: Instrument = Field(default_factory=Instrument, description=(
        "the data sheet and floor-class inputs of the uncertainty budget"))
    transmitter_x_mm: float = 0.0
    transmitter_y_mm: float = 0.0
    transmitter_heading_rad: float | None = Field(
        default=0.0, description="entered heading; null: unknown, the first point is searched over the full turn")
    transmitter_position_tolerance_mm: float = Field(
        default=300.0, ge=0, le=5000, description="how far the entered position may be off")
    transmitter_heading_tolerance_rad: float = Field(
        default=0.26, ge=0, le=3.1416, description="how far the entered heading may be off (0.26 rad ~ 15 deg)")
    link_timeout_s: float = Field(default=300.0, gt=0, le=86400,
                                  description="a lost device link fails the job only after this long")
    beam_block_timeout_s: float = Field(default=10.0, gt=0, le=600,
                                        description="vanished readings: wait this long, then retry the point")
    asset_id: int | None = Field(default=None, ge=1, le=2**62, description=(
        "the asset (machine bed, surface plate, floor) this job measures: POST /api/v1/assets"))
    operator_name: str | None = Field(default=None, max_length=200, description="who measured (on the report)")
    # ---- live levelling (kind "live"; docs/levelling.md) ----
    feet: list[LiveFoot] | None = Field(default=None, min_length=3, max_length=MAX_DETECTORS, description=(
        "live jobs: the machine's feet, one detector each"))
    reference: ShimReference = Field(default="minimum-shim", description="live jobs: the plane the feet are "
                                     "levelled to (as laseralign shims --reference)")
    shim_set_mm: list[float] | None = Field(default=None, min_length=1, max_length=20, description=(
        "live jobs: available shim thicknesses; each foot's shim is made of them"))
    duration_s: float | None = Field(default=None, gt=0, le=86400, description=(
        "live jobs: stop after this long; null: until stopped (POST /jobs/{id}/stop)"))

    @model_validator(mode="after")
    def _live_needs_feet(self):
        if self.kind == "live":
            if not self.feet:
                raise ValueError("a live job needs feet: [{x_mm, y_mm, label}, ...] (3 to 8)")
            labels = [f.label for f in self.feet]
            if len(set(labels)) != len(labels):
                raise ValueError(f"feet labels must be unique, got {labels}")
        elif self.feet is not None:
            raise ValueError(f"feet are for live jobs only (kind {self.kind!r})")
        return self


class PointPublic(BaseModel):
    index: int
    x_mm: float
    y_mm: float
    label: str | None = None
    state: Literal["pending", "measuring", "measured", "failed", "skipped"] = "pending"
    height_mm: float | None = None
    spread_mm: float | None = None
    centring_residual_mm: float | None = None
    distance_m: float | None = None
    bearing_rad: float | None = None
    attempts: int = 0
    n_readings: int = 0
    sequence: int | None = Field(default=None, description="order in which the point was measured (1 = first)")
    failure_reason: str | None = Field(
        default=None, description="why a point failed: not found in window, beam blocked, quality gate, device lost…")


class Prompt(BaseModel):
    point_index: int
    x_mm: float
    y_mm: float
    text: str


class JobPublic(BaseModel):
    id: int
    kind: JobKind
    state: JobState
    device: str
    created_at: str
    updated_at: str
    points_total: int
    points_done: int
    current_point: int | None = None
    prompt: Prompt | None = None
    error: str | None = None
    result: dict | None = Field(default=None, description="plan summary: failed points, pose, drift revisits")
    spec: JobCreate


class JobsPublic(BaseModel):
    data: list[JobPublic]
    count: int
