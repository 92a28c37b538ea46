"""``laseralign merge-stations A.csv B.csv [C.csv ...]``: measurements from several transmitter
stations merged into the first station's frame through their common points.

Each CSV has a header label,x_mm,y_mm,height_mm (any order; other columns are ignored), one row
per point, heights in that station's own laser-plane frame; x_mm, y_mm are floor coordinates of
the plan, the same for a point in every station. Points are matched by label. Every station's
offset and tilt, h + a·x + b·y + c, come from one least-squares fit over all common points
(backend/jobs/stations.py, the same as POST /api/v1/stations/merge); each station needs at least 3
common points not on one line. Printed: the merged points (mean of the corrected heights), each
station's plane, the merge residual of every common point in every station (its corrected height
minus the merged height), their rms and largest, and the minimum-zone flatness of the merged map.
Stations are numbered 0, 1, … in command-line order; station 0 is the frame.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from api_schema.jobs import PointPublic
from backend.cli.csvtable import read_table
from backend.jobs.stations import merge_stations

NUMERIC_COLUMNS = ("x_mm", "y_mm", "height_mm")


def read_station_csv(path: str | Path) -> list[PointPublic]:
    """The points of one station file as measured points; every problem is a ValueError naming the
    file, the row and the column."""
    table = read_table(path, NUMERIC_COLUMNS, row_name="point row", what="station")
    if not table:
        raise ValueError(f"{path}: no points after the header")
    if "label" not in table[0]:
        raise ValueError(f"{path}: missing column 'label' (common points are matched by label)")
    for k, row in enumerate(table):
        if not row["label"]:
            raise ValueError(f"{path}: point row {k} has an empty label (common points are matched by label)")
    return [PointPublic(index=k, x_mm=r["x_mm"], y_mm=r["y_mm"], label=r["label"], state="measured",
                        height_mm=r["height_mm"]) for k, r in enumerate(table)]


def merge_files(files: list[str]) -> dict:
    """The merge document of station files, stations named by their 0-based number and file."""
    if len(files) < 2:
        raise ValueError(f"merge-stations needs at least 2 station files, got {len(files)}")
    stations = [(k, read_station_csv(f)) for k, f in enumerate(files)]
    try:
        doc = merge_stations(stations)
    except ValueError as exc:  # MergeError names "job k": here the k-th file
        raise ValueError(str(exc).replace("job ", "station ")) from None
    return {
        "stations": [{"station": s["job_id"], "file": files[s["job_id"]], "n_shared": s["n_shared"],
                      "plane": s["plane"]} for s in doc["stations"]],
        "points": [{"label": p["label"], "x_mm": p["x_mm"], "y_mm": p["y_mm"], "height_mm": p["height_mm"],
                    "stations": p["jobs"]} for p in doc["points"]],
        "residuals": [{"label": r["label"], "station": r["job_id"], "residual_mm": r["residual_mm"]}
                      for r in doc["residuals"]],
        "residual_rms_mm": doc["residual_rms_mm"], "residual_max_mm": doc["residual_max_mm"],
        "flatness_mm": doc["flatness_mm"],
    }


def summary(doc: dict) -> str:
    out = []
    for s in doc["stations"]:
        pl = s["plane"]
        out.append(f"station {s['station']} ({s['file']}): {s['n_shared']} common points, offset "
                   f"{pl['offset_mm']:+.4f} mm, tilt {pl['slope_x_mm_per_m']:+.4f}, {pl['slope_y_mm_per_m']:+.4f} mm/m")
    out.append(f"merge residuals: rms {doc['residual_rms_mm']:.4f} mm, largest {doc['residual_max_mm']:.4f} mm "
               f"({len(doc['residuals'])} residuals of common points)")
    if doc["flatness_mm"] is not None:
        out.append(f"merged map: {len(doc['points'])} points, minimum-zone flatness {doc['flatness_mm']:.4f} mm")
    out.extend(f"  {r['label']:>10}  station {r['station']}  residual {r['residual_mm']:+.4f} mm"
               for r in doc["residuals"])
    return "\n".join(out)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("merge-stations", help="merge several transmitter stations through common points",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stations", nargs="+", metavar="STATION.csv",
                   help="CSV with header label,x_mm,y_mm,height_mm; the first is the reference frame")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    doc = merge_files(list(args.stations))
    print(json.dumps(doc, indent=2) if args.json else summary(doc))
    return 0
