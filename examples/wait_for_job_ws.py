"""Start a one-point measure job and wait for its end on the WebSocket stream (no polling),
printing each state change. Exits 0 when the job completed.

    python examples/wait_for_job_ws.py --base-url http://127.0.0.1:8000 --token $TOKEN
"""

from __future__ import annotations

import json
import sys

from _common import parser
from websockets.sync.client import connect

from api_schema.jobs import FINAL_STATES, GridPoint, JobCreate
from backend.client import Client


def main() -> int:
    args = parser(__doc__.splitlines()[0]).parse_args()
    ws_url = args.base_url.replace("http", "ws", 1).rstrip("/") + "/api/v1/stream"
    with Client(args.base_url, token=args.token) as c, connect(ws_url) as ws:
        job = c.create_job(JobCreate(kind="measure", unattended=True, point=GridPoint(x_mm=1500, y_mm=0),
                      transmitter_x_mm=args.transmitter_x_mm, transmitter_y_mm=args.transmitter_y_mm))
        state = job.state
        print(f"job {job.id}: {state}")
        while state not in FINAL_STATES:
            doc = json.loads(ws.recv(timeout=600))
            if doc.get("type") == "job" and doc.get("job_id") == job.id and doc["state"] != state:
                state = doc["state"]
                print(f"job {job.id}: {state} ({doc.get('points_done')} of {doc.get('points_total')} points)")
        point = c.points(job.id)[0]
        print(f"height {point.height_mm:.4f} mm, spread {point.spread_mm:.4f} mm" if point.height_mm is not None
              else f"point not measured: {point.failure_reason}")
    return 0 if state == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
