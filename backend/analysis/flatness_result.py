"""Flatness report -> api_schema document (shared by the CLI and the REST API)."""

from __future__ import annotations

from api_schema.flatness import FlatnessBudgetRow, FlatnessDrift, FlatnessPlane, FlatnessResult
from backend.analysis.flatness import DriftEstimate, FlatnessReport


def result_document(
    report: FlatnessReport, point_rows: list[int], drift: DriftEstimate | None = None, corrected: bool = False
) -> FlatnessResult:
    """The JSON document of a report; point indices are translated to data-row numbers."""
    def to_rows(idx):
        return [int(point_rows[i]) for i in idx]

    p = report.plane
    return FlatnessResult(
        reference=report.reference,  # type: ignore[arg-type]
        flatness_mm=report.flatness_mm,
        plane=FlatnessPlane(a=p.a, b=p.b, c_mm=p.c_mm, slope_x_mm_per_m=p.slope_x_mm_per_m,
                            slope_y_mm_per_m=p.slope_y_mm_per_m),
        deviations_mm=[float(v) for v in report.deviations_mm],
        point_rows=list(point_rows),
        contact_points=to_rows(report.contact_points),
        upper_contact_points=to_rows(report.upper_contact_points),
        lower_contact_points=to_rows(report.lower_contact_points),
        ref_points=None if report.ref_points is None else to_rows(report.ref_points),
        n_points=len(point_rows),
        tolerance_mm=report.tolerance_mm,
        point_tolerance_mm=report.point_tolerance_mm,
        flatness_passed=report.flatness_passed,
        points_passed=None if report.points_passed is None else list(report.points_passed),
        passed=report.passed,
        u_flatness_mm=report.u_flatness_mm,
        expanded_uncertainty_mm=report.expanded_uncertainty_mm,
        uncertainty_method=report.uncertainty_method,  # type: ignore[arg-type]
        near_limit=report.near_limit,
        coverage_interval_mm=None if report.coverage_interval_mm is None else list(report.coverage_interval_mm),
        bias_mm=report.bias_mm,
        budget=None if report.budget_mm is None else [
            FlatnessBudgetRow(term=k, u_mm=v) for k, v in sorted(report.budget_mm.items(), key=lambda kv: -kv[1])],
        drift=None if drift is None else FlatnessDrift(
            sequence_index=list(drift.sequence_index), height_mm=list(drift.height_mm),
            rate_mm_per_index=drift.rate_mm_per_index, drift_mm=drift.drift_mm, corrected=corrected),
    )
