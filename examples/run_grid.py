"""Run a 3 x 3 grid job on the simulator (the simulated operator places the detector), wait for it
and print the flatness. Exits 0 when every point was measured.

    python examples/run_grid.py --base-url http://127.0.0.1:8000 --token $TOKEN
"""

from __future__ import annotations

import sys
import uuid

from _common import parser

from api_schema.jobs import JobCreate, RectangularGrid
from backend.client import ApiError, Client


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, default=3)
    p.add_argument("--columns", type=int, default=3)
    p.add_argument("--spacing-mm", type=float, default=1000.0)
    args = p.parse_args()
    spec = JobCreate(kind="flatness_grid", unattended=True, tolerance_mm=0.5,
                     transmitter_x_mm=args.transmitter_x_mm, transmitter_y_mm=args.transmitter_y_mm,
                     grid=RectangularGrid(rows=args.rows, columns=args.columns,
                                          spacing_x_mm=args.spacing_mm, spacing_y_mm=args.spacing_mm,
                                          origin_x_mm=1000.0, origin_y_mm=-1000.0))
    with Client(args.base_url, token=args.token) as c:
        try:
            # a retry with the same key after a network timeout returns this job, not a second one
            job = c.create_job(spec, idempotency_key=f"example-grid-{uuid.uuid4()}")
            print(f"job {job.id} created: {job.points_total} points", file=sys.stderr)
            job = c.wait(job.id, poll_s=0.2)
            res = c.results(job.id)
        except ApiError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    print(f"job {job.id}: {job.state}, {job.points_done} of {job.points_total} points measured")
    refs = res.get("references") or {}
    for name, block in refs.items():
        print(f"  {name:14s} flatness {block['flatness_mm']:.4f} mm")
    if not refs:
        print(f"no flatness: {res.get('note')}", file=sys.stderr)
    return 0 if job.state == "completed" and "minimum-zone" in refs else 1


if __name__ == "__main__":
    sys.exit(main())
