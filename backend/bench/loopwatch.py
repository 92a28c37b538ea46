"""Run ``laseralign serve`` with its event loop watched (``bench api`` only; never in the service).

    python /path/to/loopwatch.py OUT.json serve --port ...

Every loop callback is timed in the loop thread's own CPU time (``time.thread_time``), so the
figures say what the service's code does on the loop, not how often the machine's other work
preempted it (which wall-clock latencies on a shared machine mostly show). SIGUSR1 writes the
figures since the last SIGUSR1 to OUT.json (one JSON object per line) and starts afresh: the
benchmark sends it at each phase boundary. Run as a file (not ``-m``), so that the service
imported is whatever ``PYTHONPATH`` names: this checkout, or a baseline checkout.
"""

from __future__ import annotations

import asyncio.events
import collections
import json
import signal
import sys
import time

LONG_MS = (2.0, 5.0, 10.0)


class _Stats:
    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.t0_wall, self.t0_cpu = time.monotonic(), time.thread_time()
        self.busy_s, self.n = 0.0, 0
        self.long = collections.Counter()
        self.max_ms = 0.0
        self.by_name_ms: collections.Counter = collections.Counter()

    def summary(self) -> dict:
        wall = time.monotonic() - self.t0_wall
        top = [{"callback": k, "cpu_ms": round(v, 1)} for k, v in self.by_name_ms.most_common(8)]
        return {"wall_s": wall, "callbacks": self.n, "loop_cpu_s_per_s": self.busy_s / wall if wall else 0.0,
                **{f"callbacks_over_{t:g}_ms": self.long[t] for t in LONG_MS}, "max_callback_ms": self.max_ms,
                "cpu_ms_by_callback": top}


def _name(handle) -> str:
    cb = getattr(handle, "_callback", None)
    try:
        return "task " + cb.__self__.get_coro().__qualname__
    except AttributeError:
        return getattr(cb, "__qualname__", type(cb).__name__)


def main(out_path: str, argv: list[str]) -> int:
    stats = _Stats()
    run = asyncio.events.Handle._run

    def timed(handle):
        t0 = time.thread_time()
        try:
            return run(handle)
        finally:
            ms = (time.thread_time() - t0) * 1e3
            stats.n += 1
            stats.busy_s += ms / 1e3
            stats.max_ms = max(stats.max_ms, ms)
            for t in LONG_MS:
                if ms > t:
                    stats.long[t] += 1
            if ms > 1.0:
                stats.by_name_ms[_name(handle)] += ms

    asyncio.events.Handle._run = timed

    def dump(signum, frame):
        with open(out_path, "a") as fh:
            fh.write(json.dumps(stats.summary()) + "\n")
        stats.reset()

    signal.signal(signal.SIGUSR1, dump)
    from backend.cli import main as cli_main

    sys.argv = ["laseralign", *argv]
    return cli_main()


if __name__ == "__main__":
    sys.path.pop(0)  # this file's folder is not a package root (backend/bench/sim.py would shadow sim)
    sys.exit(main(sys.argv[1], sys.argv[2:]))
