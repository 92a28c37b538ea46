"""Running many independent diagnoses (``diagnose-batch``, ``diagnose-benchmark``): in this
process, on every local core (a process pool), or on a Dask distributed cluster given by its
scheduler address (``tcp://host:8786``). Every job carries its own seed, so the answers do not
depend on the engine, the worker or the order in which jobs finish: results come back in job
order."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run_jobs(fn: Callable, jobs: list, *, workers: int | None = None, cluster: str | object | None = None,
             on_result: Callable[[int, object], None] = lambda i, r: None) -> list:
    """``[fn(job) for job in jobs]``, in job order, on the chosen engine. ``cluster``: a Dask
    scheduler address or a ``distributed.Client``; ``workers``: local processes (default: every
    core; 1 runs in this process). ``on_result(index, result)`` is called as each one finishes."""
    n = len(jobs)
    out: list = [None] * n
    if cluster is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = cluster if isinstance(cluster, Client) else Client(cluster)
        try:
            futures = client.map(fn, jobs, key=[f"{getattr(fn, '__name__', 'job')}-{i}" for i in range(n)],
                                 pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in dask_completed(futures):
                i = index[fut.key]
                out[i] = fut.result()
                on_result(i, out[i])
        finally:
            if client is not cluster:
                client.close()
        return out
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers == 1 or n <= 1:
        for i, job in enumerate(jobs):
            out[i] = fn(job)
            on_result(i, out[i])
        return out
    with ProcessPoolExecutor(max_workers=min(workers, n)) as ex:
        futs = {ex.submit(fn, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futs):
            i = futs[fut]
            out[i] = fut.result()
            on_result(i, out[i])
    return out


def chunks(xs: Iterable, size: int) -> list[list]:
    xs = list(xs)
    return [xs[i:i + size] for i in range(0, len(xs), size)]
