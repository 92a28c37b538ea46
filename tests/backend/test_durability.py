"""A point that the API reports as measured survives power loss (issue 10, item 9).

Power loss drops what the OS has not yet written to the disk, which kill -9 does not: so besides
killing a real service mid-job, the tests check the mechanism itself: every connection runs
``synchronous=FULL``, and each point's commit is fsynced (the WAL file, seen by strace) before
``record_point`` returns, i.e. before the API can report the point."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import httpx
import pytest
from sqlalchemy import text

from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from tests.backend.poses import KNOWN_POSE
from tests.backend.test_restart import LASERALIGN, ROOT, free_port, start


def test_every_sqlite_connection_commits_with_synchronous_full(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'd.sqlite'}")
    with engine.connect() as c:
        assert c.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert c.execute(text("PRAGMA synchronous")).scalar() == 2  # FULL (NORMAL is 1)
    engine.dispose()


CHILD = """
import sys
from api_schema.jobs import JobCreate, RectangularGrid
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
repo = Repo(make_sessionmaker(make_engine(sys.argv[1])))
job = repo.create_job(JobCreate(kind="flatness_grid", grid=RectangularGrid(rows=1, columns=3, spacing_x_mm=1000,
                                                                          spacing_y_mm=1000)))
for i in range(3):
    repo.record_point(job, i, state="measured", readings=[(0.0, 0.1, -0.2)] * 50, documents=[("event", {"i": i})],
                      attempts=1, height_mm=0.2)
    sys.stdout.write(f"RECORDED {i}\\n"); sys.stdout.flush()
"""


@pytest.mark.skipif(shutil.which("strace") is None, reason="needs strace (make test installs it)")
def test_each_point_commit_is_fsynced_before_record_point_returns(tmp_path):
    db = tmp_path / "p.sqlite"
    trace = tmp_path / "strace.txt"
    subprocess.run(["strace", "-f", "-qq", "-e", "trace=openat,fsync,fdatasync,write", "-o", str(trace),
                    sys.executable, "-c", CHILD, f"sqlite:///{db}"], cwd=ROOT, check=True, capture_output=True,
                   env={**os.environ, "PYTHONPATH": str(ROOT)})
    wal_fds: set[str] = set()
    synced, segments = False, []
    for line in trace.read_text().splitlines():
        if (m := re.search(r'openat\(.*"([^"]+)".* = (\d+)$', line)) and m.group(1) == f"{db}-wal":
            wal_fds.add(m.group(2))
        elif m := re.search(r"\b(?:fsync|fdatasync)\((\d+)\)", line):
            synced = synced or m.group(1) in wal_fds
        elif "RECORDED" in line and re.search(r"\bwrite\(1,", line):
            segments.append(synced)
            synced = False
    assert wal_fds, "the WAL file was never opened"
    assert segments == [True, True, True]  # a WAL fsync before each "recorded"


def test_points_reported_measured_survive_kill_9_during_writes(tmp_path):
    """kill -9 while a job is storing points: everything the API had reported is there after."""
    db = f"sqlite:///{tmp_path / 'k.sqlite'}"
    token = subprocess.run(LASERALIGN + ["token", "create", "--db", db], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.strip()
    port = free_port()
    proc = start(db, port)  # real time in-process simulator (tests/backend/test_restart.py)
    base = f"http://127.0.0.1:{port}/api/v1"
    reported: dict[int, float] = {}
    try:
        spec = {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": -1500, "transmitter_y_mm": -1500,
                "drift_check": False, **KNOWN_POSE,
                "grid": {"kind": "rectangular", "rows": 1, "columns": 4, "spacing_x_mm": 1500, "spacing_y_mm": 1500}}
        job = httpx.post(f"{base}/jobs", json=spec, headers={"Authorization": f"Bearer {token}"}).json()
        t_end = time.monotonic() + 300
        while len(reported) < 2 and time.monotonic() < t_end:
            for p in httpx.get(f"{base}/jobs/{job['id']}/points", timeout=5).json():
                if p["state"] == "measured":
                    reported[p["index"]] = p["height_mm"]
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)  # mid-job: the next point is being measured and written
        proc.wait()
    assert len(reported) >= 2, "the job did not report two points in time"
    engine = make_engine(db)
    repo = Repo(make_sessionmaker(engine))
    points = {p.index: p for p in repo.points(job["id"])}
    readings = repo.readings(job["id"])
    engine.dispose()
    assert {i: points[i].height_mm for i in reported} == reported
    for i in reported:
        assert points[i].state == "measured"
        assert sum(r["point_index"] == i for r in readings) == points[i].n_readings > 0
