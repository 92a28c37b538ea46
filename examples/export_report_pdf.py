"""Measure a small grid for an asset, re-evaluate it without its first point, and save the
server-rendered PDF report. Exits 0 when the report was written.

    python examples/export_report_pdf.py --base-url http://127.0.0.1:8000 --token $TOKEN --out report.pdf
"""

from __future__ import annotations

import sys
from pathlib import Path

from _common import parser

from api_schema.jobs import JobCreate, RectangularGrid
from backend.client import ApiError, Client


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--out", default="laseralign-report.pdf", help="where to write the PDF")
    p.add_argument("--asset", default="Example CNC table", help="the asset the job measures")
    args = p.parse_args()
    with Client(args.base_url, token=args.token) as c:
        try:
            asset = c.create_asset(args.asset, "made by examples/export_report_pdf.py")
            job = c.create_job(JobCreate(
                kind="flatness_grid", unattended=True, tolerance_mm=0.5, asset_id=asset.id,
                transmitter_x_mm=args.transmitter_x_mm, transmitter_y_mm=args.transmitter_y_mm,
                grid=RectangularGrid(rows=2, columns=3, spacing_x_mm=1000, spacing_y_mm=1000,
                                     origin_x_mm=1000, origin_y_mm=-500)))
            job = c.wait(job.id, poll_s=0.2)
            ev = c.evaluate(job.id, {"exclude": [0], "reference": "minimum-zone"})
            pdf = c.report_pdf(job.id)
        except ApiError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    Path(args.out).write_bytes(pdf)
    print(f"job {job.id} ({job.state}) for asset {asset.id}: re-evaluated without point 0 -> "
          f"{ev['flatness_mm']:.4f} mm; report {args.out} ({len(pdf)} bytes)")
    return 0 if pdf.startswith(b"%PDF") and job.state == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
