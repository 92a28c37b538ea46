"""The simulator's own process (started by backend/factory/sim_process.py, never by hand).

stdin, first line: the spec (``world_builder`` "module:function", ``world_kwargs``); then the world
is built, an ``EmulatorServer`` listens in real time on free loopback TCP ports, one per link, and
the ports go to stdout as one JSON line. After that each stdin line is a request about the world
(truth, surface heights, a changed floor) and gets one JSON line back. The process ends when stdin
closes: the service stopped or is gone.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
from typing import Any

HOST = "127.0.0.1"


def _answer(world, req: dict) -> Any:
    op = req.get("op")
    if op == "truth":
        return world.truth()
    if op == "height":
        return float(world.surface_height_mm(req["x_mm"], req["y_mm"]))
    if op == "surface":
        return world.surface.to_dict()
    if op == "set_surface":
        from sim.surfaces import Surface

        world.surface = Surface.from_dict(req["surface"])
        return None
    if op == "ping":
        return os.getpid()
    raise ValueError(f"unknown op {op!r}")


def child_main() -> int:
    from backend.emulator.core import EmulatorCore
    from backend.emulator.server import EmulatorServer

    spec = json.loads(sys.stdin.readline())
    module, _, name = spec["world_builder"].partition(":")
    world = getattr(importlib.import_module(module), name)(**spec["world_kwargs"])
    core = EmulatorCore(world, lockstep=False, boot_prefix=os.urandom(3).hex())
    server = EmulatorServer(core, realtime=True)
    ports = server.listen_tcp(HOST, 0)
    out = sys.stdout
    sys.stdout = sys.stderr  # only answers go to the parent's pipe
    out.write(json.dumps(ports) + "\n")
    out.flush()
    server.start()
    try:
        for line in sys.stdin:  # ends when the parent closes the pipe or is gone
            req = json.loads(line)
            try:
                answer = {"result": _answer(world, req)}
            except Exception as exc:  # a bad request is answered, never the end of the devices
                answer = {"error": repr(exc)}
            out.write(json.dumps(answer) + "\n")
            out.flush()
    finally:
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(child_main())
