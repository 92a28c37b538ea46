"""The default "sim": the simulated devices in a process of their own, behind the byte protocol
(backend/factory/sim_process.py). Real processes and real loopback TCP throughout: the child is
started, spoken to over the wire, killed, and must never outlive the service."""

import asyncio
import os
import signal
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from backend.devices.tcp import TcpTransport
from backend.factory import open_devices, parse_device_setting
from backend.factory.inprocess import InProcessEmulator
from backend.factory.sim_process import SimProcess
from backend.jobs.devices import open_node
from backend.plans import messages as m
from backend.settings import Settings
from tests.backend.test_shutdown import poll, sigterm, start_service

PERIOD_S = 0.002


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1][0] != "Z"
    except (FileNotFoundError, IndexError):
        return False


def children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def test_sim_is_its_own_process_and_the_other_forms_stay_in_process():
    assert not parse_device_setting("sim").in_process
    assert parse_device_setting("sim#inprocess").in_process and parse_device_setting("sim#lockstep").in_process
    assert isinstance(open_devices("sim").emulator, SimProcess)
    assert isinstance(open_devices("sim#inprocess").emulator, InProcessEmulator)
    with pytest.raises(ValueError, match="simulated in this process only"):
        open_devices("sim", world=object())


def test_the_sim_process_serves_every_device_streams_every_sample_and_ends_with_close():
    async def main():
        published = []
        node = await open_node(Settings(sim_detectors=2), published.append)
        sim = node.devices.emulator
        pid = sim.proc.pid
        try:
            assert isinstance(node.devices.transmitter.transport, TcpTransport) and pid != os.getpid()
            assert sim.links == ("tx", "det", "det1")  # one connection per device, detectors included
            assert alive(pid) and node.link_health()["ok"] and all(d.connected for d in node.devices.drivers)
            truth = node.world.truth()  # the sim routes' view of the child's world
            for _ in range(10):  # a second of telemetry, in chunks
                await node.execute(m.Wait(0.1))
        finally:
            await node.close()
        return pid, truth, published

    pid, truth, published = asyncio.run(main())
    assert not alive(pid)
    defaults = Settings()
    assert (truth["tx_x_mm"], truth["tx_y_mm"]) == (defaults.sim_tx_x_mm, defaults.sim_tx_y_mm)
    t = np.array([s for d in published if d["type"] == "telemetry" for s in d["t_device_s"]])
    assert t.size > 300
    assert np.allclose(np.diff(t), PERIOD_S, rtol=0, atol=1e-9)  # nothing lost or doubled on the way


def test_a_crashed_sim_process_is_a_lost_link_that_reconnects_to_a_new_one():
    async def main():
        node = await open_node(Settings(), lambda doc: None)
        sim = node.devices.emulator
        first = sim.proc.pid
        try:
            os.kill(first, signal.SIGKILL)
            states = []  # health of the links, every 50 ms, until it is ok again after the crash
            t_end = time.monotonic() + 60
            while time.monotonic() < t_end and not (states and states[-1] and False in states):
                await asyncio.sleep(0.05)
                states.append(node.link_health()["ok"])
            health = node.link_health()
            second = sim.proc.pid
        finally:
            await node.close()
        return first, second, states, health

    first, second, states, health = asyncio.run(main())
    assert False in states and states[-1]  # degraded, then ok again
    assert second != first and not alive(second)
    assert health["transmitter"]["reboots"] >= 1  # a new process is a new boot: the executor restores


def test_serve_leaves_no_simulator_process_on_sigterm_nor_after_kill_9(tmp_path):
    """``laseralign serve`` with the default device (what ``make run`` starts) has one child, the
    simulator; it is gone after the service stops, and after the service is killed outright."""
    for kill in (signal.SIGTERM, signal.SIGKILL):
        proc, base = start_service(f"sqlite:///{tmp_path / f'{kill.name}.sqlite'}", None,
                                   {"LASERALIGN_SIM_REALTIME": "true", "LASERALIGN_DEVICE": "sim"})
        kids = poll(lambda: children(proc.pid), "serve started its simulator process")  # noqa: B023
        assert len(kids) == 1
        poll(lambda: httpx.get(f"{base}/health", timeout=5).json()["status"] == "ok",  # noqa: B023
                   "the simulated devices are connected")
        if kill == signal.SIGTERM:
            sigterm(proc)
        else:
            proc.kill()
            proc.wait()
        poll(lambda: not alive(kids[0]), f"the simulator process ends after {kill.name}")  # noqa: B023
