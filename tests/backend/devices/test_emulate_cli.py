"""``laseralign emulate`` as a user runs it: a subprocess that prints two device paths, which
the drivers then open like any serial device (real time, the default controller)."""

import asyncio
import os
import select
import subprocess
import sys
from pathlib import Path

import pytest

from backend.factory import open_devices

ROOT = Path(__file__).resolve().parents[3]
STARTUP_LIMIT_S = 60.0  # a guard against a hung child, not a timing assertion


def start(*args):
    code = "import sys; from backend.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.Popen([sys.executable, "-c", code, "emulate", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(ROOT)})


def read_lines(proc, n):
    """The first ``n`` lines of the child's stdout, read from the raw pipe (no buffering games)."""
    fd, got = proc.stdout.fileno(), b""
    while got.count(b"\n") < n:
        ready, _, _ = select.select([fd], [], [], STARTUP_LIMIT_S)
        chunk = os.read(fd, 4096) if ready else b""
        if not chunk:
            pytest.fail(f"emulate printed {got!r} and then {'exited' if ready else 'nothing'}")
        got += chunk
    return [line.strip() for line in got.decode().splitlines()[:n]]


def check_links(proc, pty):
    tx_line, det_line = read_lines(proc, 2)
    assert tx_line.startswith("transmitter: ") and det_line.startswith("detector: ")
    tx_url, det_url = tx_line.split(": ", 1)[1], det_line.split(": ", 1)[1]
    if pty:
        assert os.path.exists(tx_url) and os.path.exists(det_url) and tx_url != det_url
    else:
        assert tx_url.startswith("socket://127.0.0.1:") and det_url.startswith("socket://127.0.0.1:")

    async def main():
        async with open_devices(f"{tx_url},{det_url}", timeout_s=10.0) as devices:
            await devices.transmitter.set_laser(True)
            return devices.transmitter.status, devices.detector.status

    tx, det = asyncio.run(main())
    assert tx.connected and tx.laser_on and det.placed


def test_emulate_prints_two_links_that_the_drivers_open():
    procs = {"pty": start("--pty"), "tcp": start("--tcp", "0")}  # both start up in parallel
    try:
        for where, proc in procs.items():
            check_links(proc, pty=where == "pty")
    finally:
        for proc in procs.values():
            proc.terminate()
            proc.wait(10)
    assert [proc.returncode for proc in procs.values()] == [0, 0]


async def open_and_list(setting):
    async with open_devices(setting, timeout_s=10.0) as devices:
        return [d.status for d in devices.detectors], [d.name for d in devices.detectors]


def test_emulate_with_three_detectors_prints_every_link_and_the_device_setting():
    procs = {"pty": start("--pty", "--detectors", "3"), "tcp": start("--tcp", "0", "--detectors", "3")}
    try:
        for where, proc in procs.items():
            lines = read_lines(proc, 5)
            names = [line.split(": ", 1)[0] for line in lines]
            assert names == ["transmitter", "detector", "detector 1", "detector 2", "device"], lines
            urls = [line.split(": ", 1)[1] for line in lines[:4]]
            assert lines[4] == "device: " + ",".join(urls) and len(set(urls)) == 4

            statuses, names = asyncio.run(open_and_list(lines[4].split(": ", 1)[1]))
            assert names == ["det", "det1", "det2"]
            assert [s.connected and s.placed for s in statuses] == [True, True, True], where
    finally:
        for proc in procs.values():
            proc.terminate()
            proc.wait(10)


def test_emulate_refuses_a_bad_detector_count(capsys):
    from backend.cli import main

    assert main(["emulate", "--detectors", "9"]) == 2
    assert "--detectors must be 1..8" in capsys.readouterr().err
