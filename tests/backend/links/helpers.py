"""End-to-end helpers for the lost-link tests: the emulator on TCP or ptys in a thread (with its
fault injection), the service on those links through the real serial transport, and a small TCP
proxy that the test can cut from outside (a link cut not made by the emulator)."""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.emulator.core import EmulatorCore
from backend.emulator.faults import FaultPlan
from backend.emulator.server import EmulatorServer
from backend.emulator.worlds import sim_world
from backend.settings import Settings

FINAL = ("completed", "incomplete", "failed", "cancelled")
GRID = {"kind": "rectangular", "rows": 1, "columns": 2, "spacing_x_mm": 3000, "spacing_y_mm": 3000,
        "origin_x_mm": 2000, "origin_y_mm": 500}


@contextlib.contextmanager
def emulator(faults: list[str] = (), *, tcp: bool = True, lockstep: bool = True, port: int = 0):
    """Yields (server, {"tx": url, "det": url}); the simulated operator places the detector."""
    core = EmulatorCore(sim_world(0, detector_at_mm=None), lockstep=lockstep, faults=FaultPlan.parse(list(faults)))
    server = EmulatorServer(core, realtime=not lockstep)
    if tcp:
        ports = server.listen_tcp("127.0.0.1", port)
        urls = {k: f"socket://127.0.0.1:{v}" for k, v in ports.items()}
    else:
        urls = server.open_ptys()
    server.start()
    try:
        yield server, urls
    finally:
        server.close()


@contextlib.contextmanager
def service(device: str, tmp_path, lockstep_host: bool = True):
    settings = Settings(device=device + ("#lockstep" if lockstep_host else ""),
                        db_url=f"sqlite:///{tmp_path / 'links.sqlite'}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t')}"
        yield c


def run_job(c: TestClient, spec_extra: dict | None = None, limit_s: float = 240.0, during=None):
    """Submit a 1 x 2 unattended grid job, poll it and the health until it ends (bounded).
    Returns (job, points, states seen, health statuses seen)."""
    spec = {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": 0.0, "transmitter_y_mm": 0.0,
            "grid": GRID, **(spec_extra or {})}
    r = c.post("/api/v1/jobs", json=spec)
    assert r.status_code in (200, 201), r.text
    job_id = r.json()["id"]
    states, health = [], []
    t_end = time.monotonic() + limit_s
    while time.monotonic() < t_end:
        j = c.get(f"/api/v1/jobs/{job_id}").json()
        h = c.get("/api/v1/health").json()
        if not states or states[-1][0] != j["state"]:
            states.append((j["state"], (j.get("prompt") or {}).get("text")))
        health.append(h)
        if during is not None:
            during(j, h)
        if j["state"] in FINAL:
            break
        time.sleep(0.02)
    points = c.get(f"/api/v1/jobs/{job_id}/points").json()
    return j, points, states, health


def wait_health(c: TestClient, status: str, limit_s: float = 30.0) -> dict:
    t_end = time.monotonic() + limit_s
    while True:
        h = c.get("/api/v1/health").json()
        if h["status"] == status or time.monotonic() > t_end:
            return h
        time.sleep(0.05)


class CuttableProxy:
    """Forwards two TCP ports (transmitter, detector) to the emulator's; ``cut()`` closes every
    connection and refuses new ones until ``mend()``: a cable pulled outside the project's code."""

    def __init__(self, targets: dict[str, int]):
        self.targets = targets
        self.listeners = {k: socket.create_server(("127.0.0.1", 0)) for k in targets}
        self.ports = {k: s.getsockname()[1] for k, s in self.listeners.items()}
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._cut = False
        self._stop = False
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def cut(self) -> None:
        with self._lock:
            self._cut = True
            for a, b in self._pairs:
                a.close()
                b.close()
            self._pairs.clear()

    def mend(self) -> None:
        with self._lock:
            self._cut = False

    def close(self) -> None:
        self._stop = True
        self.cut()
        self._thread.join(5)
        for s in self.listeners.values():
            s.close()

    def _loop(self) -> None:
        while not self._stop:
            with self._lock:
                socks = list(self.listeners.values()) + [s for pair in self._pairs for s in pair]
            try:
                readable, _, _ = select.select(socks, [], [], 0.05)
            except (OSError, ValueError):
                continue
            for s in readable:
                with self._lock:
                    self._on_readable(s)

    def _on_readable(self, s: socket.socket) -> None:
        for key, listener in self.listeners.items():
            if s is listener:
                conn, _ = listener.accept()
                if self._cut:
                    conn.close()
                    return
                up = socket.create_connection(("127.0.0.1", self.targets[key]))
                self._pairs.append((conn, up))
                return
        for a, b in self._pairs:
            if s in (a, b):
                other = b if s is a else a
                try:
                    data = s.recv(65536)
                    if data:
                        other.sendall(data)
                        return
                except OSError:
                    pass
                a.close()
                b.close()
                self._pairs.remove((a, b))
                return
