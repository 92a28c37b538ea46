"""A job survives kill -9 of the service and resumes at its point, with no reading lost or doubled."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.backend.poses import KNOWN_POSE

LASERALIGN = [sys.executable, "-m", "backend.cli"]
ROOT = Path(__file__).resolve().parents[2]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(db, port, realtime: bool = True):
    env = {**os.environ, "LASERALIGN_SIM_REALTIME": "true" if realtime else "false"}
    proc = subprocess.Popen(LASERALIGN + ["serve", "--port", str(port), "--db", db, "--no-viser"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(600):
        try:
            httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1.0)
            return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    pytest.fail("service did not start")


def poll(url, pred, tries=1200):
    for _ in range(tries):
        r = httpx.get(url, timeout=5.0)
        assert r.status_code == 200 and r.headers.get("content-type", "").startswith("application/json"), (
            r.status_code, r.headers, r.text[:300])
        j = r.json()
        if pred(j):
            return j
        time.sleep(0.1)
    pytest.fail(f"condition not reached: {j}")


def test_job_resumes_after_kill_9(tmp_path):
    db = f"sqlite:///{tmp_path / 'restart.sqlite'}"
    token = subprocess.run(LASERALIGN + ["token", "create", "--db", db], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.strip()
    port = free_port()
    proc = start(db, port)
    base = f"http://127.0.0.1:{port}/api/v1"
    try:
        spec = {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": -1500, "transmitter_y_mm": -1500,
                **KNOWN_POSE,  # what is tested is the restart, not the rough search
                "grid": {"kind": "rectangular", "rows": 1, "columns": 3, "spacing_x_mm": 2000, "spacing_y_mm": 2000}}
        job = httpx.post(f"{base}/jobs", json=spec, headers={"Authorization": f"Bearer {token}"}).json()
        poll(f"{base}/jobs/{job['id']}", lambda j: j["points_done"] >= 1 and j["state"] == "running")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    port = free_port()
    proc = start(db, port, realtime=False)  # the kill came in real time; the rest of the job may run in lockstep
    base = f"http://127.0.0.1:{port}/api/v1"
    try:
        done = poll(f"{base}/jobs/{job['id']}", lambda j: j["state"] in ("completed", "failed"))
        assert done["state"] == "completed"
        pts = httpx.get(f"{base}/jobs/{job['id']}/points").json()
        export = httpx.get(f"{base}/jobs/{job['id']}/export", params={"format": "json"}).json()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
    assert [p["state"] for p in pts] == ["measured"] * 3
    per_point = {}
    for r in export["readings"]:
        per_point.setdefault(r["point_index"], set()).add(r["attempt"])
    counts = {p["index"]: sum(1 for r in export["readings"] if r["point_index"] == p["index"]) for p in pts}
    assert counts == {p["index"]: p["n_readings"] for p in pts}  # nothing lost, nothing twice
    assert all(len(a) == 1 for a in per_point.values())
