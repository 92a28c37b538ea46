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

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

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
    speed_column: str | None = Field(default=None, description=(
        "a head speed column (rad/s) to use instead of theta_rad: the angle is its integral per run "
        "(from 0), so the encoder grid cannot be read"))
    drive_tolerance: float = Field(default=0.15, ge=0, le=0.5, description=(
        "relative uncertainty of resistance, torque constant (= back-EMF constant), inertia and viscous "
        "damping: the diagnosis refits them within it before any effect (0: take them as exact)"))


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
    position_column: str | None = None
    speed_column: str | None = Field(default=None, description="a speed column to use when there is no "
                                     "position: the position is its integral per run")
    input_scale: float = 1.0
    mass_kg: float | None = None
    viscous_friction_n_s_per_m: float | None = None
    offset_n: float | None = None
    position_filter_hz: float | None = Field(default=None, gt=0, description=(
        "cutoff of the zero-phase position filter; None: chosen from the data (held-out error of the "
        "nominal model over a grid of cutoffs below the Nyquist rate)"))
    known_load_sin_n: float | None = Field(default=None, description=(
        "a known position-dependent load (e.g. gravity m g l of a pendulum): known_load_sin_n * "
        "sin(position + known_load_zero) is added to the model, not fitted"))
    known_load_zero: float = 0.0
    exclude_standstill: bool = Field(default=True, description=(
        "leave standstill rows (|speed| < 1 % of its 99th percentile) out of the regression and the "
        "score: there the force can be anything inside the static friction band"))
    decimation: int = Field(default=10, ge=1)
    drop_start_samples: int = Field(default=49, ge=0)

    @model_validator(mode="after")
    def _one_motion_signal(self):
        if self.position_column is None and self.speed_column is None:
            raise ValueError("position_column or speed_column is required")
        return self


ModelFile = Annotated[DcMotorGearModel | LinearAxisModel, Field(discriminator="kind")]
MODEL_FILE_ADAPTER: TypeAdapter = TypeAdapter(ModelFile)


class HeldOutSplit(BaseModel):
    """Which samples were used to fit and which to score. Index ranges are half-open [start, stop)
    into the (possibly decimated) sample sequence the metric is computed on."""

    kind: Literal["alternating_blocks", "nested_blocks", "validation_log"]
    block_s: float | None = None
    fit_ranges: list[tuple[int, int]]
    score_ranges: list[tuple[int, int]] = Field(description="where the model is chosen (nested: choice blocks)")
    test_ranges: list[tuple[int, int]] = Field(default_factory=list, description="nested split: blocks no choice "
                                               "saw, where the *_test errors are reported")
    score_source: Literal["log", "validation_log"]
    n_fit: int
    n_score: int
    n_test: int = 0
    runs: list[tuple[int, int]] = Field(default_factory=list, description="run boundaries [start, stop) of the "
                                        "fit log in samples; no filter, warm-up or block crosses them")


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
    error_after_test: float | None = Field(default=None, description="nested split: error on the test blocks")
    shrink_test: float | None = Field(default=None, description="nested split: shrink on the test blocks")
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
    significance_reverse: float | None = Field(
        default=None, description="crossed test of a near-miss pair: the t of the pair and its lead both fitted "
                                  "on the choice blocks and scored on the fit blocks (then significance is the two "
                                  "directions' t summed / sqrt 2)")
    error_after_test: float | None = None
    shrink_test: float | None = None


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
    shrink_test: float | None = Field(default=None, description="held-out shrink of the found model on the test "
                                      "blocks (nested split) or the validation log")
    significance: float = Field(default=0.0, description="paired t over held-out segments of the found model "
                                "against the (refitted) nominal model")
    quantization: dict[str, float | str] = Field(default_factory=dict, description="reading grid of the position "
                                                 "signal: step, counts per turn, evidence")
    cogging: dict[str, float | str] = Field(default_factory=dict, description="detent torque read off the torque "
                                            "balance (dc_motor_gear): fitted on the fit blocks, tested on the "
                                            "held-out choice blocks; period count, amplitude, evidence")
    current_offset: dict[str, float | str] = Field(default_factory=dict, description="the current sensor's zero "
                                                   "(dc_motor_gear): read at rest with zero command, where the "
                                                   "true current is zero (found_by rest), else as the intercept "
                                                   "of the armature equation at held commands (found_by "
                                                   "armature): offset, t, evidence")
    drive_refit: dict[str, float] = Field(default_factory=dict, description="the drive's own parameters "
                                          "refitted within the model file's tolerance (dc_motor_gear)")
    drive_uncertainty: dict[str, float] = Field(default_factory=dict, description="1-sigma of drive_refit")
    not_identified: list[str] = Field(default_factory=list, description="what this log cannot identify and why")
    warnings: list[str] = Field(default_factory=list)
    advice: list[Advice] = Field(default_factory=list)
    reference: dict[str, float] = Field(default_factory=dict, description="checks against published numbers")
    plots: list[str] = Field(default_factory=list)


class BenchmarkCase(BaseModel):
    index: int
    seed: int
    true_effects: list[str]
    true_params: dict[str, dict[str, float | str]]
    found: list[str]
    top1: str = Field(description="the first found effect, 'nothing' when nothing was found")
    correct: bool = Field(description="single: top1 is the withheld effect; pair: both are found")
    spurious: list[str] = Field(default_factory=list, description="found effects that were not withheld")
    shrink: float = Field(description="held-out shrink of the found model on the test blocks")
    best_single: str = Field(default="", description="the best single effect on the choice blocks")
    best_single_gain: float = Field(default=0.0, description="its error gain over the refitted nominal model")
    significance: float = Field(default=0.0, description="its paired t over choice segments")
    excitation: str
    current_noise_a: float
    error: str = Field(default="", description="why the diagnosis refused this case's log (counted as a miss)")
    unresolvable: str = Field(default="", description="why the log's angle reading cannot place the withheld detent "
                                                      "torque, by the generator's truth ('' when it can); the case "
                                                      "still counts in the strict scores")


class Rate(BaseModel):
    """k successes in n cases, with the Wilson score 95 % interval."""

    k: int
    n: int
    rate: float
    lo: float
    hi: float


class BenchmarkSeed(BaseModel):
    seed: int | None = Field(description="None: all seeds pooled")
    cases: int
    single_top1: Rate
    pair_both_found: Rate
    single_no_spurious: Rate
    median_test_shrink: float
    pair_both_found_resolvable: Rate | None = Field(
        default=None, description="pairs both found among the pairs whose withheld effects the log's reading can "
                                  "resolve (without the cases with a non-empty 'unresolvable'); beside the strict "
                                  "pair_both_found, not in its place")


class BenchmarkReport(BaseModel):
    cases: int = Field(description="cases per seed")
    seeds: list[int]
    generator: str
    split: str
    single_cases: int
    pair_cases: int
    single_top1_accuracy: float
    pair_both_found_rate: float
    single_no_spurious_rate: float
    median_shrink: float = Field(description="median held-out shrink on test blocks, all cases")
    per_seed: list[BenchmarkSeed]
    pooled: BenchmarkSeed
    confusion: dict[str, dict[str, int]] = Field(description="true effect -> top-1 effect -> count (singles)")
    results: list[BenchmarkCase]


class BatchItem(BaseModel):
    name: str = Field(description="the log file, or the folder of a run set")
    runs: list[str]
    found: list[str] = Field(default_factory=list)
    explained: bool | None = None
    error_before: float | None = None
    error_after: float | None = None
    shrink_test: float | None = None
    warnings: int = 0
    error: str | None = Field(default=None, description="why this log could not be diagnosed")
    report: DiagnosisReport | None = None


class BatchReport(BaseModel):
    directory: str
    model: str
    items: list[BatchItem]
    summary: dict[str, int] = Field(description="logs, diagnosed, failed, explained, and per found effect")
