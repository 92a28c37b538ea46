"""``laseralign shims FEET.csv``: the shims that put a machine's feet in one plane.

FEET.csv has a header naming x_mm, y_mm, height_mm (any order; an optional label column names the
feet; other columns are ignored), one row per foot. Feet are numbered by their 0-based data row
(the header is not counted), in --ref-points and in the output. Shims only raise a foot; the
reference picks the plane (docs/levelling.md): minimum-shim (least total shim, a linear program),
least-squares (its tilt, raised until no shim is negative) or three-point (through --ref-points,
raised likewise). With --shim-set each foot gets the stack of at most --max-pieces available
shims nearest to its ideal shim, and residual_mm says how far each foot then is from the plane.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from api_schema.flatness import FlatnessPlane
from api_schema.shims import ShimsResult
from backend.analysis.flatness import duplicate_points
from backend.analysis.shims import DEFAULT_MAX_PIECES, SHIM_REFERENCES, ShimPlan, compute_shims
from backend.cli.csvtable import read_table
from backend.cli.flatness import parse_ref_points

REQUIRED_COLUMNS = ("x_mm", "y_mm", "height_mm")


def read_feet_csv(path: str | Path) -> tuple[list[list[float]], list[str] | None]:
    """Rows [x_mm, y_mm, height_mm] and the labels (None without a label column); every problem is
    a ValueError naming the row and the column."""
    table = read_table(path, REQUIRED_COLUMNS, row_name="foot row", what="feet")
    rows = [[r[c] for c in REQUIRED_COLUMNS] for r in table]
    labels = [r["label"] for r in table] if table and "label" in table[0] else None
    if len(rows) < 3:
        raise ValueError(f"{path}: need at least 3 feet, got {len(rows)}")
    dup = duplicate_points([r[0] for r in rows], [r[1] for r in rows])
    if dup:
        i, j = dup[0]
        raise ValueError(f"foot rows {i} and {j} have the same x_mm, y_mm ({rows[i][0]:g}, {rows[i][1]:g})")
    return rows, labels


def parse_shim_set_text(text: str) -> list[float]:
    out = []
    for part in text.split(","):
        try:
            out.append(float(part.strip()))
        except ValueError:
            raise ValueError(f"--shim-set must be comma-separated thicknesses in mm like 0.05,0.1,0.2; "
                             f"{part.strip()!r} is not a number") from None
    return out


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("shims", help="shims that put a machine's feet in one plane", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("feet", help="CSV with header x_mm,y_mm,height_mm[,label]")
    p.add_argument("--reference", choices=SHIM_REFERENCES, default="minimum-shim", help="the plane (default "
                   "minimum-shim)")
    p.add_argument("--ref-points", metavar="I,J,K", help="three 0-based foot rows (three-point)")
    p.add_argument("--shim-set", metavar="T1,T2,...", help="available shim thicknesses in mm")
    p.add_argument("--max-pieces", type=int, default=DEFAULT_MAX_PIECES,
                   help=f"most shims under one foot with --shim-set (default {DEFAULT_MAX_PIECES})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def result_document(plan: ShimPlan, heights_mm: list[float], labels: list[str] | None) -> ShimsResult:
    pl = plan.plane
    return ShimsResult(
        reference=plan.reference, shims_mm=plan.shims_mm.tolist(), total_mm=plan.total_mm,
        plane=FlatnessPlane(a=pl.a, b=pl.b, c_mm=pl.c_mm, slope_x_mm_per_m=pl.slope_x_mm_per_m,
                            slope_y_mm_per_m=pl.slope_y_mm_per_m),
        residual_mm=plan.residual_mm.tolist(), ideal_shims_mm=plan.ideal_shims_mm.tolist(),
        heights_mm=heights_mm, labels=labels,
        ref_points=list(plan.ref_points) if plan.ref_points else None,
        shim_set_mm=list(plan.shim_set_mm) if plan.shim_set_mm else None, max_pieces=plan.max_pieces,
        pieces_mm=[list(p) for p in plan.pieces_mm] if plan.pieces_mm is not None else None,
        max_abs_residual_mm=float(abs(plan.residual_mm).max()),
    )


def run(args: argparse.Namespace) -> int:
    rows, labels = read_feet_csv(args.feet)
    refs = None
    if args.reference == "three-point":
        if args.ref_points is None:
            raise ValueError("--reference three-point needs --ref-points I,J,K (0-based foot rows)")
        refs = parse_ref_points(args.ref_points)
        for r in refs:
            if r >= len(rows):
                raise ValueError(f"--ref-points row {r} is not a foot (foot rows 0..{len(rows) - 1})")
    elif args.ref_points is not None:
        raise ValueError("--ref-points is only used with --reference three-point")
    shim_set = parse_shim_set_text(args.shim_set) if args.shim_set is not None else None
    if shim_set is None and args.max_pieces != DEFAULT_MAX_PIECES:
        raise ValueError("--max-pieces is only used with --shim-set")
    x, y, h = ([r[i] for r in rows] for i in range(3))
    plan = compute_shims(x, y, h, reference=args.reference, ref_points=refs, shim_set_mm=shim_set,
                         max_pieces=args.max_pieces)
    doc = result_document(plan, h, labels)
    print(doc.model_dump_json(indent=2) if args.json else summary(doc))
    return 0


def _z(v: float) -> float:
    """No "-0" in the summary for a slope that is zero up to LP round-off."""
    return 0.0 if abs(v) < 1e-12 else v


def summary(r: ShimsResult) -> str:
    pl = r.plane
    out = [f"reference  {r.reference}" + (f" through feet {r.ref_points}" if r.ref_points else ""),
           f"plane      z = {_z(pl.a):.6g}*x {_z(pl.b):+.6g}*y {pl.c_mm:+.4f} mm "
           f"(slopes {_z(pl.slope_x_mm_per_m):.4f}, {_z(pl.slope_y_mm_per_m):.4f} mm/m)"]
    names = r.labels or [str(i) for i in range(len(r.shims_mm))]
    for i, name in enumerate(names):
        line = f"foot {name:>6}  height {r.heights_mm[i]:+.4f}  shim {r.shims_mm[i]:.4f} mm"
        if r.pieces_mm is not None:
            stack = " + ".join(f"{p:g}" for p in r.pieces_mm[i]) or "none"
            line += f"  ({stack}; residual {r.residual_mm[i]:+.4f})"
        out.append(line)
    out.append(f"total      {r.total_mm:.4f} mm")
    return "\n".join(out)
