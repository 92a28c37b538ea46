"""Run a live levelling job (one detector per foot; the simulated operator places them), wait until
every foot has been read a few times, print each foot's shim, stop the job (which records the feet
as a measurement) and print the recorded heights. Exits 0 when every foot was read and recorded.

    python examples/run_live_job.py --base-url http://127.0.0.1:8000 --token $TOKEN
    python examples/run_live_job.py ... --feet-csv feet.csv      # columns x_mm,y_mm[,label]

The service needs as many detectors as feet (the served simulator: LASERALIGN_SIM_DETECTORS=4).
"""

from __future__ import annotations

import csv
import sys
import uuid

from _common import parser

from api_schema.live import LiveFoot
from backend.client import ApiError, Client

# a machine of 2 m x 1.2 m on four feet, in front of the served simulator's transmitter
FEET = [LiveFoot(x_mm=0, y_mm=0, label="A"), LiveFoot(x_mm=2000, y_mm=0, label="B"),
        LiveFoot(x_mm=2000, y_mm=1200, label="C"), LiveFoot(x_mm=0, y_mm=1200, label="D")]


def read_feet(path: str) -> list[LiveFoot]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [LiveFoot(x_mm=float(r["x_mm"]), y_mm=float(r["y_mm"]), label=r.get("label") or chr(65 + i))
            for i, r in enumerate(rows)]


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--feet-csv", help="the feet: a CSV with x_mm,y_mm[,label] (default: four feet A-D)")
    p.add_argument("--reference", default="minimum-shim", choices=["minimum-shim", "least-squares", "three-point"])
    p.add_argument("--tolerance-mm", type=float, default=0.05)
    p.add_argument("--cycles", type=int, default=2, help="complete cycles over every foot before stopping")
    args = p.parse_args()
    feet = read_feet(args.feet_csv) if args.feet_csv else FEET
    with Client(args.base_url, token=args.token) as c:
        try:
            job = c.create_live_job(feet, tolerance_mm=args.tolerance_mm, reference=args.reference, unattended=True,
                                    transmitter_x_mm=args.transmitter_x_mm, transmitter_y_mm=args.transmitter_y_mm,
                                    idempotency_key=f"example-live-{uuid.uuid4()}")
            print(f"live job {job.id} started: {len(feet)} feet", file=sys.stderr)
            live = c.wait_live(job.id, lambda s: s.cycles >= args.cycles, timeout_s=600, poll_s=0.2)
            print(f"job {job.id}: {live.cycles} cycles, cycle {live.cycle_s or float('nan'):.2f} s, "
                  f"reference {live.reference}, tolerance {live.tolerance_mm} mm")
            print(f"  {'foot':6s} {'height mm':>10s} {'deviation mm':>13s} {'shim mm':>8s}  in tolerance")
            for f in live.feet:
                print(f"  {f.label:6s} {_mm(f.height_mm):>10s} {_mm(f.deviation_mm):>13s} {_mm(f.shim_mm, ''):>8s}  "
                      f"{'yes' if f.in_tolerance else 'no'}")
            print(f"  total shim {_mm(live.total_shim_mm, '')} mm; all in tolerance: {live.all_in_tolerance}")
            job = c.stop(job.id)
            job = c.wait(job.id, timeout_s=120, poll_s=0.2)
            points = c.points(job.id)
        except (ApiError, TimeoutError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    recorded = {p.label: p.height_mm for p in points if p.height_mm is not None}
    print(f"stopped: job {job.id} {job.state}, {len(recorded)} of {len(feet)} feet recorded")
    return 0 if job.state == "completed" and len(recorded) == len(feet) else 1


def _mm(v: float | None, sign: str = "+") -> str:
    return "—" if v is None else f"{v:{sign}.3f}"


if __name__ == "__main__":
    sys.exit(main())
