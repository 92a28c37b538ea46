"""Benchmark cases in order, on a local process pool or in this process: each case carries its own
seed (STYLE.md pattern 15), so the engine does not change the answers."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor


def map_cases(fn: Callable, cases: Sequence, workers: int, on_result: Callable[[int, object], None]) -> list:
    """``[fn(c) for c in cases]`` in order; ``on_result(k, result)`` after each (progress)."""
    out: list = []
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            for r in pool.map(fn, cases):
                out.append(r)
                on_result(len(out), r)
    else:
        for c in cases:
            out.append(fn(c))
            on_result(len(out), out[-1])
    return out
