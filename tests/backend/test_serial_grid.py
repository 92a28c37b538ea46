"""A whole grid job end to end over the serial path: ``laseralign emulate --pty --lockstep`` in
its own process, the service on its two pty device paths, the simulated operator's placements
sent over the protocol, the fast (lockstep) clock."""

import subprocess
import sys
import time
from pathlib import Path

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from tests.backend.poses import KNOWN_POSE

ROOT = Path(__file__).resolve().parents[2]


def test_grid_job_over_the_pty_emulator(tmp_path):
    emu = subprocess.Popen([sys.executable, "-m", "backend.cli", "emulate", "--pty", "--lockstep", "--no-detector"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        links = dict(emu.stdout.readline().strip().split(": ", 1) for _ in range(2))
        device = f"{links['transmitter']},{links['detector']}#lockstep"
        settings = Settings(device=device, db_url=f"sqlite:///{tmp_path / 'serial.sqlite'}", sim_realtime=False)
        with TestClient(create_app(settings)) as c:
            token = c.app.state.service.repo.create_token("t", "admin")
            status = c.get("/api/v1/devices").json()["devices"]["default"]
            assert status["transmitter"]["connected"] and status["device"] == device
            spec = {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": 0.0, "transmitter_y_mm": 0.0,
                    **KNOWN_POSE,
                    "grid": {"kind": "rectangular", "rows": 2, "columns": 2, "spacing_x_mm": 3000,
                             "spacing_y_mm": 3000, "origin_x_mm": 2000, "origin_y_mm": 500}}
            job = c.post("/api/v1/jobs", json=spec, headers={"Authorization": f"Bearer {token}"}).json()
            for _ in range(3000):
                j = c.get(f"/api/v1/jobs/{job['id']}").json()
                if j["state"] in ("completed", "failed"):
                    break
                time.sleep(0.05)
            assert j["state"] == "completed", j
            pts = c.get(f"/api/v1/jobs/{job['id']}/points").json()
            assert c.get("/api/v1/sim/truth").status_code == 404  # the world is in the other process
    finally:
        emu.terminate()
        emu.wait(30)
    assert [p["state"] for p in pts] == ["measured"] * 4
    # the emulator's floor is flat: every height is the laser plane's, within the PSD noise
    assert max(abs(p["height_mm"]) for p in pts) < 0.01
    assert all(p["distance_m"] > 2.0 for p in pts)
