"""``laseralign flatness POINTS.csv``: flatness of measured points about a reference plane.

The CSV needs a header with the columns x_mm, y_mm, height_mm (any order; an optional u_mm gives
each height's standard uncertainty; other columns are ignored). Rows are in measurement order and
are named by their 0-based data-row number (the header is not counted), in --ref-points and in the
output. With --drift, later rows at the same x_mm, y_mm as row 0 are re-readings of the first point:
they give the laser drift (linear in the row number) and are left out of the flatness evaluation.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from api_schema.flatness import FlatnessPointRow, FlatnessResult
from backend.analysis.flatness import (
    REFERENCES,
    DriftEstimate,
    correct_drift,
    duplicate_points,
    estimate_drift,
    evaluate_flatness,
)
from backend.analysis.flatness_result import result_document
from backend.cli.csvtable import read_table

REQUIRED_COLUMNS = ("x_mm", "y_mm", "height_mm")
OPTIONAL_COLUMNS = ("u_mm",)


@dataclass(frozen=True)
class PointsTable:
    rows: list[FlatnessPointRow]

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.rows], dtype=float)

    @property
    def has_u(self) -> bool:
        return bool(self.rows) and all(r.u_mm is not None for r in self.rows)


def read_points_csv(path: str | Path) -> PointsTable:
    """Parse a points CSV; every problem is a ValueError naming the row and column."""
    rows = read_table(path, REQUIRED_COLUMNS, OPTIONAL_COLUMNS, text_columns=())
    for k, r in enumerate(rows):
        if r.get("u_mm", 0.0) < 0:
            raise ValueError(f"negative u_mm {r['u_mm']} in data row {k}")
    return PointsTable([FlatnessPointRow(**r) for r in rows])


def parse_ref_points(text: str) -> tuple[int, int, int]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        raise ValueError(
            f"--ref-points must be three comma-separated 0-based data-row numbers like 0,4,8; got {text!r}"
        )
    refs = tuple(int(p) for p in parts)
    if len(set(refs)) != 3:
        raise ValueError(f"--ref-points must name three different rows; got {text!r}")
    return refs  # type: ignore[return-value]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("flatness", help="flatness of measured points", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("points", help="CSV with header x_mm,y_mm,height_mm[,u_mm]")
    p.add_argument("--reference", choices=REFERENCES, default="least-squares", help="reference plane")
    p.add_argument("--ref-points", metavar="I,J,K", help="three 0-based data rows (three-point)")
    p.add_argument("--tolerance-mm", type=float, metavar="T", help="pass if flatness <= T")
    p.add_argument("--point-tolerance-mm", type=float, metavar="T", help="per-point limit on |deviation|")
    p.add_argument("--uncertainty-mm", type=float, metavar="U",
                   help="standard uncertainty of every height (used when the CSV has no u_mm column)")
    p.add_argument("--uncertainty-method", choices=("monte-carlo", "linear"), default="monte-carlo")
    p.add_argument("--samples", type=int, default=1000, help="Monte Carlo samples (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (default 0)")
    p.add_argument("--drift", choices=("report", "correct"),
                   help="use re-readings of row 0 to report (and optionally correct) the laser drift")
    p.add_argument("--drift-model", choices=("linear", "piecewise"), default="linear",
                   help="drift correction: fitted line, or interpolation between the re-readings")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    table = read_points_csv(args.points)
    x, y, h = (table.column(c) for c in REQUIRED_COLUMNS)
    rows = np.arange(x.size)
    drift: DriftEstimate | None = None
    if args.drift:
        revisit = (x == x[0]) & (y == y[0])
        revisit[0] = False
        if not revisit.any():
            raise ValueError(
                "--drift needs the first point measured again: a later row with row 0's x_mm, y_mm"
            )
        drift = estimate_drift(h[0], list(zip(rows[revisit].tolist(), h[revisit].tolist(), strict=True)))
        rows = rows[~revisit]
        if args.drift == "correct":
            h = correct_drift(h, drift, np.arange(h.size), model=args.drift_model)
    if rows.size < 3:
        raise ValueError(f"need at least 3 points, got {rows.size}")
    dup = duplicate_points(x[rows], y[rows])
    if dup:
        i, j = dup[0]
        raise ValueError(f"duplicate points: data rows {rows[i]} and {rows[j]} have the same x_mm, y_mm "
                         f"({x[rows[i]]:g}, {y[rows[i]]:g})")
    refs = None
    if args.reference == "three-point":
        if args.ref_points is None:
            raise ValueError("--reference three-point needs --ref-points I,J,K (0-based data rows)")
        refs = []
        for r in parse_ref_points(args.ref_points):
            if r not in rows:
                raise ValueError(f"--ref-points row {r} is not a measured point (data rows 0..{x.size - 1}"
                                 f"{', drift re-readings excluded' if drift else ''})")
            refs.append(int(np.flatnonzero(rows == r)[0]))
    elif args.ref_points is not None:
        raise ValueError("--ref-points is only used with --reference three-point")
    u_all = args.uncertainty_mm
    if u_all is not None and not (math.isfinite(u_all) and u_all >= 0):
        raise ValueError(f"--uncertainty-mm must be >= 0, got {u_all}")
    u = table.column("u_mm")[rows] if table.has_u else u_all
    report = evaluate_flatness(
        x[rows], y[rows], h[rows], reference=args.reference, ref_points=refs,
        tolerance_mm=args.tolerance_mm, point_tolerance_mm=args.point_tolerance_mm, u_mm=u,
        uncertainty_method=args.uncertainty_method, n_samples=args.samples, seed=args.seed,
    )
    result = result_document(report, rows.tolist(), drift, corrected=args.drift == "correct")
    print(result.model_dump_json(indent=2) if args.json else summary(result))
    return 0


def summary(r: FlatnessResult) -> str:
    pl = r.plane
    out = [
        f"reference       {r.reference}" + (f" through rows {r.ref_points}" if r.ref_points else ""),
        f"points          {r.n_points}",
        f"flatness        {r.flatness_mm:.6f} mm",
        f"plane           z = {pl.a:.6g}*x {pl.b:+.6g}*y {pl.c_mm:+.6f} mm  "
        f"(slopes {pl.slope_x_mm_per_m:.4f}, {pl.slope_y_mm_per_m:.4f} mm/m)",
        f"contact points  upper {r.upper_contact_points}, lower {r.lower_contact_points}",
    ]
    if r.u_flatness_mm is not None:
        out.append(f"uncertainty     u = {r.u_flatness_mm:.6f} mm, "
                   f"U(k=2) = {r.expanded_uncertainty_mm:.6f} mm ({r.uncertainty_method})")
    if r.flatness_passed is not None:
        verdict = "PASS" if r.flatness_passed else "FAIL"
        near = " (near the limit: within 2u of the tolerance)" if r.near_limit else ""
        out.append(f"tolerance       {r.tolerance_mm} mm: {verdict}{near}")
    if r.points_passed is not None:
        bad = [row for row, ok in zip(r.point_rows, r.points_passed, strict=True) if not ok]
        verdict = "all within" if not bad else f"rows {bad} outside"
        out.append(f"point limit     {r.point_tolerance_mm} mm: {verdict}")
    if r.drift is not None:
        out.append(f"drift           {r.drift.drift_mm:.6f} mm over the run "
                   f"({'corrected' if r.drift.corrected else 'not corrected'})")
    out.append("deviations_mm   " + " ".join(f"{v:+.6f}" for v in r.deviations_mm))
    return "\n".join(out)
