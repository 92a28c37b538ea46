"""Shapes of the sim-to-real gap diagnosis (issue 7): the measured-log format, the model file and
the report that ``laseralign diagnose`` prints and the API endpoint returns.

Log format (CSV, one header row, one row per sample, SI units in the column names):

* transmitter logs (model kind ``dc_motor_gear``): ``t_s, voltage_v, current_a, theta_rad``
  (``theta_rad`` is the encoder reading of the head angle); optional ``theta_ref_rad`` and PSD
  columns (``psd_x_m, psd_y_m``) are carried along and ignored by the diagnosis;
* other machines (model kind ``linear_axis``): ``t_s`` plus the columns the model file names.

Traces recorded by the service's jobs are valid inputs too: a JSON document holding either
``{"columns": {name: [values]}}`` or a list of event documents ``[{"data": {name: value}}, ...]``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

TRANSMITTER_LOG_COLUMNS: tuple[str, ...] = ("t_s", "voltage_v", "current_a", "theta_rad")
TRANSMITTER_OPTIONAL_COLUMNS: tuple[str, ...] = ("theta_ref_rad", "psd_x_m", "psd_y_m")


class LogColumn(BaseModel):
    name: str
    unit: str
    required: bool
    meaning: str


TRANSMITTER_LOG_FORMAT: tuple[LogColumn, ...] = (
    LogColumn(name="t_s", unit="s", required=True, meaning="sample time, strictly increasing"),
    LogColumn(name="voltage_v", unit="V", required=True, meaning="voltage command applied after the sample"),
    LogColumn(name="current_a", unit="A", required=True, meaning="armature current sensor reading"),
    LogColumn(name="theta_rad", unit="rad", required=True, meaning="encoder reading of the head angle"),
    LogColumn(name="theta_ref_rad", unit="rad", required=False, meaning="reference head angle"),
    LogColumn(name="psd_x_m", unit="m", required=False, meaning="PSD spot position, x"),
    LogColumn(name="psd_y_m", unit="m", required=False, meaning="PSD spot position, y"),
)

_STRICT = ConfigDict(extra="forbid", frozen=True)


class DcMotorGearModel(BaseModel):
    """Nominal linear model of a DC motor behind a gear; inertia and damping lumped at the motor
    shaft, ``gear_ratio`` = motor turns per head turn (as sim.params.DriveParams)."""

    model_config = _STRICT
    kind: Literal["dc_motor_gear"]
    resistance_ohm: float = Field(gt=0)
    inductance_h: float = Field(gt=0)
    torque_constant_nm_per_a: float = Field(gt=0)
    back_emf_constant_v_s_per_rad: float = Field(gt=0)
    inertia_kg_m2: float = Field(gt=0)
    viscous_damping_nm_s_per_rad: float = Field(ge=0)
    gear_ratio: float = Field(gt=0)
    supply_voltage_v: float = Field(gt=0)
    head_inertia_fraction: float | None = Field(default=None, gt=0, lt=1)


class LinearAxisModel(BaseModel):
    """Generic one-axis machine: force = M qdd + Fv qd + offset (inverse dynamic model).

    ``input = input_scale * log[input_column]`` (e.g. ``u_ctrl_V`` with ``input_scale = gtau``,
    or ``force_N`` with scale 1). Parameters left out are fitted by least squares (IDIM-LS).
    ``position_filter_hz``: zero-phase 4th-order Butterworth on the position before the central
    differences; ``decimation``: low-pass and decimate factor of the regressors and the input.
    """

    model_config = _STRICT
    kind: Literal["linear_axis"]
    input_column: str
    position_column: str
    input_scale: float = 1.0
    mass_kg: float | None = None
    viscous_friction_n_s_per_m: float | None = None
    offset_n: float | None = None
    position_filter_hz: float = Field(default=100.0, gt=0)
    decimation: int = Field(default=10, ge=1)
    drop_start_samples: int = Field(default=49, ge=0)


ModelFile = Annotated[DcMotorGearModel | LinearAxisModel, Field(discriminator="kind")]
MODEL_FILE_ADAPTER: TypeAdapter = TypeAdapter(ModelFile)


class HeldOutSplit(BaseModel):
    """Which samples were used to fit and which to score. Index ranges are half-open [start, stop)
    into the (possibly decimated) sample sequence the metric is computed on."""

    kind: Literal["alternating_blocks", "validation_log"]
    block_s: float | None = None
    fit_ranges: list[tuple[int, int]]
    score_ranges: list[tuple[int, int]]
    score_source: Literal["log", "validation_log"]
    n_fit: int
    n_score: int


class RegimeGap(BaseModel):
    n_samples: int
    error: float
    ratio_to_overall: float


class SignalGap(BaseModel):
    error_short_horizon: float | None = None
    error_replay: float | None = None
    windows: list[float] = Field(description="error in consecutive equal time windows")
    window_s: float
    regimes: dict[str, RegimeGap]
    band_power_fraction: dict[str, float] = Field(description="share of residual power per frequency band")
    whiteness_fraction_outside: float = Field(description="autocorrelation lags 1..25 outside the 99 % band")
    input_xcorr_fraction_outside: float = Field(description="input cross-correlation lags -25..25 outside")
    white: bool
    independent_of_input: bool


class GapReport(BaseModel):
    signals: dict[str, SignalGap]
    worst_regimes: list[str]
    summary: str


class EffectResult(BaseModel):
    name: str
    params: dict[str, float | str]
    uncertainty: dict[str, float] = Field(default_factory=dict, description="1-sigma, same units as params")
    error_before: float
    error_after: float
    shrink: float = Field(description="1 - error_after / error_before on held-out data")
    per_signal: dict[str, tuple[float, float]] = Field(default_factory=dict, description="(before, after)")
    per_regime: dict[str, tuple[float, float]] = Field(default_factory=dict, description="(before, after)")
    note: str = ""


class PairResult(BaseModel):
    names: tuple[str, str]
    params: dict[str, dict[str, float | str]]
    error_before: float
    error_after: float
    shrink: float
    significance: float = Field(default=0.0, description="paired t over held-out segments against the "
                                                          "best single effect")


class Advice(BaseModel):
    effects: tuple[str, str]
    reason: str
    experiment: str


class DiagnosisReport(BaseModel):
    metric: str
    metric_description: str
    model_kind: str
    split: HeldOutSplit
    gap: GapReport
    effects: list[EffectResult] = Field(description="catalog effects, best first")
    pairs: list[PairResult] = Field(default_factory=list)
    found: list[str] = Field(description="the diagnosis: the effect or effects that explain the gap")
    explained: bool
    unexplained: str = ""
    warnings: list[str] = Field(default_factory=list)
    advice: list[Advice] = Field(default_factory=list)
    reference: dict[str, float] = Field(default_factory=dict, description="checks against published numbers")
    plots: list[str] = Field(default_factory=list)


class BenchmarkCase(BaseModel):
    index: int
    true_effects: list[str]
    true_params: dict[str, dict[str, float | str]]
    found: list[str]
    top1: str
    correct: bool
    shrink: float
    excitation: str
    current_noise_a: float


class BenchmarkReport(BaseModel):
    cases: int
    seed: int
    single_cases: int
    pair_cases: int
    single_top1_accuracy: float
    pair_both_found_rate: float
    median_shrink: float
    confusion: dict[str, dict[str, int]] = Field(description="true effect -> top-1 effect -> count (singles)")
    results: list[BenchmarkCase]
