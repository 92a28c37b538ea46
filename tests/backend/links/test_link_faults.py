"""Lost links end to end (issue 10 items 3, 4, 6, 7): the emulator's fault injection over TCP and
ptys, and a cut made from outside (a proxy): the job completes with every point measured exactly
once, or ends in an honest state with the reason; health flips to degraded and back."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from backend.emulator.core import EmulatorCore
from backend.emulator.server import EmulatorServer
from backend.emulator.worlds import sim_world
from tests.backend.links.helpers import CuttableProxy, emulator, run_job, service, wait_health

ROOT = Path(__file__).resolve().parents[3]


def both(urls) -> str:
    return f"{urls['tx']},{urls['det']}"


def assert_measured_once(c, job, points):
    assert job["state"] == "completed", job
    assert [p["state"] for p in points] == ["measured", "measured"]
    assert sorted(p["sequence"] for p in points) == [1, 2]  # each point measured once, in one sequence
    repo = c.app.state.service.repo
    for p in points:  # what is stored is one measurement of each point, not two
        assert len(repo.readings(job["id"], p["index"])) == p["n_readings"] > 0
        assert [d["kind"] for d in repo.documents(job["id"], p["index"])].count("start") == 1


def went_through_waiting(states) -> str:
    seen = [s for s, _ in states]
    assert "waiting_for_device" in seen, states
    assert seen.index("waiting_for_device") < len(seen) - 1 and seen[-1] == "completed", states
    return next(text for s, text in states if s == "waiting_for_device")


@pytest.mark.parametrize("tcp", [True, False], ids=["tcp", "pty"])
def test_link_drop_waits_reconnects_and_measures_every_point_once(tmp_path, tcp):
    with emulator(["link-drop:at=2,for=1"], tcp=tcp) as (_server, urls), service(both(urls), tmp_path) as c:
        job, points, states, health = run_job(c)
        assert_measured_once(c, job, points)
    prompt = went_through_waiting(states)
    assert prompt.startswith("Waiting for the transmitter since") or prompt.startswith("Waiting for the detector since")
    assert "degraded" in [h["status"] for h in health] and health[-1]["status"] == "ok"
    degraded = next(h for h in health if h["status"] == "degraded")
    links = degraded["devices"]["default"]
    assert degraded["reason"] and "reconnecting" in degraded["reason"]
    assert not (links["transmitter"]["connected"] and links["detector"]["connected"])
    assert health[-1]["devices"]["default"]["connected"] and health[-1]["reason"] is None
    assert job["result"]["link_recoveries"] >= 1


def test_a_link_cut_from_outside_is_survived(tmp_path):
    """A proxy between the service and the emulator closes every connection and refuses new ones
    for a while: not the emulator's own fault injection."""
    with emulator() as (_server, urls):
        proxy = CuttableProxy({k: int(u.rsplit(":", 1)[1]) for k, u in urls.items()})
        try:
            with service(f"socket://127.0.0.1:{proxy.ports['tx']},socket://127.0.0.1:{proxy.ports['det']}",
                         tmp_path) as c:
                cut = {}

                def during(j, h):
                    if not cut and j["state"] == "running" and j["current_point"] is not None:
                        proxy.cut()
                        cut["at"] = time.monotonic()
                    elif cut and "mended" not in cut and time.monotonic() - cut["at"] > 1.0:
                        proxy.mend()
                        cut["mended"] = True

                job, points, states, health = run_job(c, during=during)
                assert_measured_once(c, job, points)
        finally:
            proxy.close()
    assert cut.get("mended")
    went_through_waiting(states)
    assert "degraded" in [h["status"] for h in health] and health[-1]["status"] == "ok"


def test_a_reboot_restores_the_transmitter_and_rechecks_a_measured_point(tmp_path):
    # emulator time 6 s: after the first point (about 4 s of job time in this world with a fixed
    # 0.5 s measuring window; the adaptive window would make the point's timing depend on the noise)
    with emulator(["reboot:at=6"], tcp=False) as (_server, urls), service(both(urls), tmp_path) as c:
        job, points, states, health = run_job(c, {"quality": {"window_s": 0.5, "max_window_s": 0.5}})
        assert_measured_once(c, job, points)
        tx_health = health[-1]["devices"]["default"]["transmitter"]
        tx = c.app.state.service.devices["default"].devices.transmitter
        assert tx.status.telemetry_on  # switched on again in the new session
    went_through_waiting(states)
    assert tx_health["reboots"] == 1 and "boot id" in tx_health["last_reboot"]
    assert "re-homed" in job["result"]["last_recovery"]["steps"]
    checks = job["result"]["reboot_checks"]
    assert len(checks) == 1 and checks[0]["status"] == "measured" and checks[0]["agrees"], checks


def test_garbled_frames_cost_no_point(tmp_path):
    with emulator(["garble:rate=0.005"], tcp=False) as (_server, urls), service(both(urls), tmp_path) as c:
        job, points, _states, _health = run_job(c)
        assert_measured_once(c, job, points)
        faults = c.app.state.service.devices["default"].devices.transmitter.link_faults
    assert faults["bad_checksum"] + faults["malformed"] + faults["truncated"] > 0  # garbling happened


def test_a_blocked_beam_ends_in_an_honest_state(tmp_path):
    with emulator(["beam-block:at=1,for=3"], tcp=True) as (_server, urls), service(both(urls), tmp_path) as c:
        job, points, _states, _health = run_job(c)
    assert job["state"] in ("completed", "incomplete", "failed")
    measured = [p for p in points if p["state"] == "measured"]
    if job["state"] == "completed":
        assert len(measured) == len(points)
    else:
        assert job["error"] or all(p["failure_reason"] for p in points if p["state"] != "measured")


def test_a_stalled_device_degrades_health_and_the_job_waits_then_fails_after_link_timeout(tmp_path):
    """A lockstep emulator behind a real-time host: the links are up, but time never passes for
    the devices, so no telemetry comes."""
    with emulator(lockstep=True) as (_server, urls), service(both(urls), tmp_path, lockstep_host=False) as c:
        job, points, states, health = run_job(c, {"link_timeout_s": 3.0}, limit_s=120)
    waiting = [text for s, text in states if s == "waiting_for_device"]
    assert waiting and "no telemetry from the transmitter for 2 s" in waiting[0]
    stalled = [h for h in health if h["status"] == "degraded"]
    assert stalled and "stalled" in stalled[0]["reason"]
    assert stalled[0]["devices"]["default"]["transmitter"]["state"] == "stalled"
    assert job["state"] == "failed" and "link_timeout_s = 3 s" in job["error"] and "no telemetry" in job["error"]
    assert all(p["state"] != "measured" for p in points)


def test_a_device_absent_at_start_gives_a_degraded_service_that_keeps_trying(tmp_path):
    with emulator() as (server, urls):
        ports = {k: int(u.rsplit(":", 1)[1]) for k, u in urls.items()}
    # nothing listens on these ports now: the service starts all the same, degraded
    with service(both(urls), tmp_path) as c:
        h = c.get("/api/v1/health").json()
        assert h["status"] == "degraded" and "reconnecting" in h["reason"] and "Connection refused" in h["reason"]
        assert not h["devices"]["default"]["transmitter"]["connected"]
        late = EmulatorServer(EmulatorCore(sim_world(0, detector_at_mm=None), lockstep=True), realtime=False)
        late.listen_tcp("127.0.0.1", ports["tx"], det_port=ports["det"])
        late.start()
        try:
            h = wait_health(c, "ok")
            assert h["status"] == "ok" and h["devices"]["default"]["connected"], h
            assert c.get("/api/v1/devices").json()["devices"]["default"]["simulated"]
        finally:
            late.close()


def test_a_malformed_device_setting_is_a_one_line_error():
    r = subprocess.run([sys.executable, "-m", "backend.cli", "serve", "--no-viser", "--device", "socket://nohost"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "socket://nohost" in lines[0] and "accepted: 'sim', 'URL_TX,URL_DET'" in lines[0]
