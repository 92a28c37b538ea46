"""The simulated devices in a process of their own, behind the byte protocol (the default "sim").

The service's event loop then only moves bytes, as with real hardware: the world's numerics (the
plant, the firmware twin, the optics at 500 Hz) run in the child, an ``EmulatorServer`` in real
time on two loopback TCP ports (transmitter, detector), and the host drivers reach it through
``TcpTransport``s. ``sim#lockstep`` (tests, batch work) stays in process (backend/factory/inprocess.py).

Life cycle (docs/service.md "Simulated devices"):

* ``start``: spawn ``python -m backend.factory.sim_child`` in its own session (a Ctrl-C on the
  terminal reaches the service, which stops it; the child is never signalled behind its back).
  The first stdin line is the spec (world builder and its arguments, ports); the child builds the
  world, listens, and answers with its ports on stdout.
* The child exits when its stdin closes, so it never outlives the service, whatever way the service
  ends (``close``, SIGTERM, a crash, ``kill -9``): the kernel closes the pipe.
* A child that dies on its own (a crash) is a device that went away: the links are lost (health
  degraded), a supervisor task starts a new child (backoff 0.5 s doubling to 5 s; new ports: the
  transports ask for the address at every open), the links reconnect by themselves and see a new
  boot (the executor restores the devices).
* ``world`` is a ``WorldProxy``: the sim routes' truth and floor changes, over the same stdin/stdout
  pipe (one JSON line each way).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from backend.devices.tcp import TcpTransport

log = logging.getLogger(__name__)
HOST = "127.0.0.1"
START_TIMEOUT_S = 60.0
RESTART_FIRST_S, RESTART_MAX_S = 0.5, 5.0
STOP_WAIT_S = 0.5
CODE_ROOT = Path(__file__).resolve().parents[2]


class SimProcessError(RuntimeError):
    pass


class SimProcess:
    """Parent side. ``world_builder`` is "module:function", called in the child with ``world_kwargs``."""

    def __init__(self, world_builder: str, world_kwargs: dict[str, Any] | None = None, restart: bool = True,
                 links: tuple[str, ...] = ("tx", "det")):
        self.world_builder, self.world_kwargs, self.restart = world_builder, dict(world_kwargs or {}), restart
        self.links = tuple(links)  # the transmitter's, then one per detector of the world the child builds
        self.ports: dict[str, int] = dict.fromkeys(self.links, 0)
        self.proc: subprocess.Popen | None = None
        self.restarts = 0
        self._rpc_lock = threading.Lock()
        self._closing = False
        self._supervisor: asyncio.Task | None = None
        self.transports = {link: TcpTransport(f"sim-process:{link}", lambda link=link: self._address(link))
                           for link in self.links}
        self.world = WorldProxy(self)

    def _address(self, link: str) -> tuple[str, int]:
        if self.proc is None or self.proc.poll() is not None or not self.ports[link]:
            raise SimProcessError("the simulator process is not running")
        return HOST, self.ports[link]

    def _spawn(self) -> None:
        """Start a child and wait for its ports (blocking: run it in a thread)."""
        proc = subprocess.Popen([sys.executable, "-m", "backend.factory.sim_child"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, bufsize=1, start_new_session=True,
                                cwd=CODE_ROOT)  # the child runs this very checkout's code
        spec = {"world_builder": self.world_builder, "world_kwargs": self.world_kwargs}
        try:
            proc.stdin.write(json.dumps(spec) + "\n")
            proc.stdin.flush()
            line = _readline(proc, START_TIMEOUT_S)
            hello = json.loads(line)
        except (OSError, ValueError, SimProcessError) as exc:
            _kill(proc)
            raise SimProcessError(f"the simulator process did not start: {exc}") from exc
        self.ports = {link: int(hello[link]) for link in self.transports}
        for link, t in self.transports.items():
            t.name = f"sim-process:{link} ({HOST}:{self.ports[link]}, pid {proc.pid})"
        self.proc = proc
        log.info("simulator process %d on %s, ports %s", proc.pid, HOST, self.ports)

    async def start(self) -> None:
        if self.proc is None:
            self._closing = False
            await asyncio.to_thread(self._spawn)
        if self.restart and self._supervisor is None:
            self._supervisor = asyncio.get_running_loop().create_task(self._supervise(), name="sim process watch")

    async def _supervise(self, period_s: float = 0.2) -> None:
        delay = RESTART_FIRST_S
        while not self._closing:
            await asyncio.sleep(period_s)
            proc = self.proc
            if proc is None or proc.poll() is None:
                continue
            log.warning("simulator process %d exited (code %s): starting a new one", proc.pid, proc.returncode)
            _kill(proc)
            await asyncio.sleep(delay)
            try:
                await asyncio.to_thread(self._spawn)
            except SimProcessError as exc:
                log.warning("%s; trying again in %.1f s", exc, delay)
                delay = min(2 * delay, RESTART_MAX_S)
                continue
            self.restarts += 1
            delay = RESTART_FIRST_S

    async def close(self) -> None:
        """Stop the child now (the links are closed first by Devices.close); bounded by STOP_WAIT_S."""
        self._closing = True
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._supervisor
            self._supervisor = None
        proc, self.proc = self.proc, None
        if proc is not None:
            await asyncio.to_thread(_kill, proc)

    # ---- the world, over the pipe -----------------------------------------------------------------
    def rpc(self, op: str, **kw) -> Any:
        """One request to the child's world (blocking; the sim routes call it from their thread)."""
        with self._rpc_lock:
            proc = self.proc
            if proc is None or proc.poll() is not None:
                raise SimProcessError("the simulator process is not running")
            try:
                proc.stdin.write(json.dumps({"op": op, **kw}) + "\n")
                proc.stdin.flush()
                answer = json.loads(_readline(proc, 10.0))
            except (OSError, ValueError) as exc:
                raise SimProcessError(f"the simulator process did not answer {op}: {exc}") from exc
        if "error" in answer:
            raise SimProcessError(f"simulator process: {op}: {answer['error']}")
        return answer["result"]


class WorldProxy:
    """What the sim routes use of a ``sim.world.World``, answered by the world in the child."""

    def __init__(self, sim: SimProcess):
        self._sim = sim

    def truth(self) -> dict:
        return self._sim.rpc("truth")

    def surface_height_mm(self, x_mm, y_mm):
        return self._sim.rpc("height", x_mm=float(x_mm), y_mm=float(y_mm))

    @property
    def surface(self):
        from sim.surfaces import Surface

        return Surface.from_dict(self._sim.rpc("surface"))

    @surface.setter
    def surface(self, value) -> None:
        self._sim.rpc("set_surface", surface=value.to_dict())


def _readline(proc: subprocess.Popen, timeout_s: float) -> str:
    """A line from the child's stdout within ``timeout_s`` (the child may be dead or stuck)."""
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    if not out or not out[0]:
        raise SimProcessError(f"no answer (exit code {proc.poll()})")
    return out[0]


def _kill(proc: subprocess.Popen) -> None:
    """Close the pipe (the child exits by itself), SIGTERM, and SIGKILL if it still runs."""
    for f in (proc.stdin, proc.stdout):
        with contextlib.suppress(Exception):
            f.close()
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            proc.wait(STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
