"""Stopping the service mid-job (SIGTERM: a service manager, a container stop): every running
plan's clean-up drives the device to its safe state (laser off, motor stopped), the process ends,
and the job is left resumable; the next start finishes it with nothing lost or doubled.

Real processes throughout: ``laseralign emulate`` serves the devices over TCP, ``laseralign serve``
drives them; after the service has gone the test asks the emulator itself what state the
transmitter was left in. The in-process simulator in lockstep (which used to hang the shutdown
for more than 10 minutes) is covered too."""

import asyncio
import os
import signal
import subprocess
import time

import httpx
import pytest

from backend.devices.clock import RealTimeClock
from backend.devices.transmitter import TransmitterDriver
from backend.devices.transport import SerialTransport
from backend.storage.db import make_engine, make_sessionmaker
from backend.storage.repo import Repo
from tests.backend.poses import KNOWN_POSE
from tests.backend.test_restart import LASERALIGN, ROOT, free_port

EXIT_BOUND_S = 30.0  # generous: the figure itself is measured in docs/service.md


def start_emulator(lockstep: bool):
    cmd = LASERALIGN + ["emulate", "--tcp", "0", "--no-detector"] + (["--lockstep"] if lockstep else [])
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    urls = {}
    for _ in range(2):
        name, url = proc.stdout.readline().strip().split(": ", 1)
        urls[name] = url
    return proc, urls["transmitter"], urls["detector"]


def start_service(db: str, device: str | None, env: dict | None = None):
    port = free_port()
    cmd = LASERALIGN + ["serve", "--port", str(port), "--db", db, "--no-viser"]
    cmd += ["--device", device] if device else []
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}/api/v1"
    for _ in range(600):
        try:
            httpx.get(f"{base}/health", timeout=1.0)
            return proc, base
        except httpx.HTTPError:
            if proc.poll() is not None:
                pytest.fail(f"service exited at start: {proc.stderr.read()[-2000:]}")
            time.sleep(0.1)
    proc.kill()
    pytest.fail("service did not start")


def poll(pred, what: str, timeout_s: float = 180.0):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        got = pred()
        if got:
            return got
        time.sleep(0.05)
    pytest.fail(f"condition not reached within {timeout_s:g} s: {what}")


def job_spec(rows: int, columns: int, emulator: bool) -> dict:
    """The in-process simulator's transmitter stands at (-1500, -1500) mm, the emulator's at 0
    (the geometry of tests/backend/test_serial_grid.py)."""
    tx_mm, origin_mm, spacing_mm = (0.0, (2000.0, 500.0), 3000.0) if emulator else (-1500.0, (0.0, 0.0), 2000.0)
    return {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": tx_mm, "transmitter_y_mm": tx_mm,
            **KNOWN_POSE,
            "grid": {"kind": "rectangular", "rows": rows, "columns": columns, "spacing_x_mm": spacing_mm,
                     "spacing_y_mm": spacing_mm, "origin_x_mm": origin_mm[0], "origin_y_mm": origin_mm[1]}}


def measuring_with_laser_on(base: str, job_id: int):
    """The job has stored a point, is running and the laser is on: a stop now must clean up."""
    job = httpx.get(f"{base}/jobs/{job_id}", timeout=5).json()
    if job["state"] in ("completed", "incomplete", "failed", "cancelled"):
        pytest.fail(f"the job ended before the stop: {job}")
    dev = httpx.get(f"{base}/devices", timeout=5).json()["devices"]["default"]
    return job["state"] == "running" and job["points_done"] >= 1 and dev["laser_on"]


def sigterm(proc) -> str:
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=EXIT_BOUND_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"the service did not exit within {EXIT_BOUND_S:g} s of SIGTERM:\n{err[-3000:]}")
    return err


def stored(db: str, job_id: int):
    engine = make_engine(db)
    try:
        repo = Repo(make_sessionmaker(engine))
        return repo.job(job_id), repo.points(job_id), repo.readings(job_id)
    finally:
        engine.dispose()


async def transmitter_state(url: str, lockstep: bool):
    """Ask the emulator (the device itself) what the service left it in; let the motor settle."""
    tx = TransmitterDriver(SerialTransport(url), RealTimeClock().now)
    await tx.connect()
    try:
        st = await tx.get_status()
        laser_on, mode = st.laser_on, st.mode
        for _ in range(100):
            if lockstep:
                await tx.sim_advance(0.1)
            else:
                await asyncio.sleep(0.05)
            st = await tx.get_status()
            if not st.moving:
                break
        return laser_on, mode, st
    finally:
        await tx.close()


def resume_and_check(db: str, device: str | None, job_id: int, env: dict | None = None) -> None:
    """Restart on the same database: the job finishes; what was measured before the stop is kept as
    it was, every other point is recorded exactly once and measured, and each point's readings are
    all there. Asked of lockstep runs only (deterministic; in real time on a loaded machine a point
    may fail to be found, which is the plan's business, not the restart's). Over the lockstep
    emulator this caught the host clock starting at 0 against an emulator that had run before:
    the first point after the restart lost its readings; LockstepClock.sync fixes it.)"""
    _, before, _ = stored(db, job_id)
    kept = {p.index: (p.height_mm, p.sequence) for p in before if p.state == "measured"}
    proc, base = start_service(db, device, env)
    try:
        done = poll(lambda: (j := httpx.get(f"{base}/jobs/{job_id}", timeout=5).json())["state"] in (
            "completed", "incomplete", "failed") and j, "the resumed job ends")
    finally:
        sigterm(proc)
    _, points, readings = stored(db, job_id)
    report = [(p.index, p.state, p.failure_reason, p.sequence) for p in points]
    assert done["state"] in ("completed", "incomplete"), done
    assert {p.index: (p.height_mm, p.sequence) for p in points if p.index in kept} == kept  # nothing redone
    assert sorted(p.sequence for p in points) == list(range(1, len(points) + 1)), report  # each recorded once
    assert all(p.state == "measured" for p in points), report
    per_point = {p.index: sum(r["point_index"] == p.index for r in readings) for p in points}
    assert per_point == {p.index: p.n_readings for p in points}  # nothing lost, nothing twice


@pytest.mark.parametrize("lockstep", [False, True], ids=["real-time", "lockstep"])
def test_sigterm_mid_job_over_tcp_leaves_laser_off_motor_stopped_and_the_job_resumable(tmp_path, lockstep):
    db = f"sqlite:///{tmp_path / 'stop.sqlite'}"
    token = subprocess.run(LASERALIGN + ["token", "create", "--db", db], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.strip()
    emulator, url_tx, url_det = start_emulator(lockstep)
    device = f"{url_tx},{url_det}" + ("#lockstep" if lockstep else "")
    try:
        proc, base = start_service(db, device)
        try:
            job = httpx.post(f"{base}/jobs", json=job_spec(2, 2, emulator=True),
                             headers={"Authorization": f"Bearer {token}"}).json()
            poll(lambda: measuring_with_laser_on(base, job["id"]), "job measuring with the laser on")
        finally:
            err = sigterm(proc)
        assert "plan cleaned up, job left resumable" in err, err[-3000:]
        laser_on, mode, settled = asyncio.run(transmitter_state(url_tx, lockstep))
        assert not laser_on and mode == "position"  # the laser went off and the motor got a stop
        assert not settled.laser_on and not settled.moving
        left, points, _ = stored(db, job["id"])
        assert left.state == "queued" and left.points_done >= 1
        if lockstep:  # the resume itself is the same code in real time; run once, deterministically
            resume_and_check(db, device, job["id"])
    finally:
        emulator.terminate()
        emulator.wait(10)


def test_sigterm_mid_job_with_the_in_process_simulator_in_lockstep(tmp_path):
    """The mode that used to hang in "Waiting for application shutdown"."""
    db = f"sqlite:///{tmp_path / 'stop.sqlite'}"
    token = subprocess.run(LASERALIGN + ["token", "create", "--db", db], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.strip()
    env = {"LASERALIGN_SIM_REALTIME": "false"}
    proc, base = start_service(db, None, env)
    try:
        job = httpx.post(f"{base}/jobs", json=job_spec(3, 3, emulator=False),
                         headers={"Authorization": f"Bearer {token}"}).json()
        poll(lambda: measuring_with_laser_on(base, job["id"]), "job measuring with the laser on")
    finally:
        err = sigterm(proc)
    assert "plan cleaned up, job left resumable" in err, err[-3000:]
    assert f"job {job['id']}: safe state: laser off, motor stopped" in err, err[-3000:]
    left, _, _ = stored(db, job["id"])
    assert left.state == "queued" and 1 <= left.points_done < 9
    resume_and_check(db, None, job["id"], env)

