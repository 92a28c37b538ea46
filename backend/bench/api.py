"""``laseralign bench api``: service latency under load, telemetry fan-out, end-to-end accuracy.

1. A real uvicorn server on 127.0.0.1 (free port, temporary SQLite file, simulated transmitter
   in real time). Open-loop load of mixed GETs at ``rate_hz`` for ``seconds``, first with the
   service idle (the baseline, same run), then while an unattended sim grid job runs; p50/p99
   of each and their ratio.
2. During the loaded phase ``ws_clients`` WebSocket clients read ``/api/v1/stream``; every
   telemetry sample (500 Hz) must reach every client: the sample times must be contiguous
   2 ms steps and the counts equal across clients.
3. End to end in sim, as fast as possible: a 5 x 5 grid on a 10 m x 10 m floor with +-1 mm
   features, unattended; minimum-zone flatness against the truth, at the planned points and at
   the points where the simulated operator really put the detector.
Only loopback traffic; every loop is bounded in count and time.
"""

from __future__ import annotations

import asyncio
import json
import socket
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import numpy as np

JOB_GRID = {"kind": "rectangular", "rows": 3, "columns": 3, "spacing_x_mm": 2500, "spacing_y_mm": 2500}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    def __init__(self, settings):
        import uvicorn

        from backend.app import create_app

        self.app = create_app(settings)
        self.server = uvicorn.Server(uvicorn.Config(self.app, host="127.0.0.1", port=settings.port,
                                                    log_level="warning", ws="websockets"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self):
        self.thread.start()
        t0 = time.monotonic()
        while not self.server.started:
            if time.monotonic() - t0 > 60:
                raise RuntimeError("the service did not start within 60 s")
            time.sleep(0.05)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(30)


def _load(base: str, paths: list[str], rate_hz: float, seconds: float) -> np.ndarray:
    """Open-loop schedule: request i is due at t0 + i / rate; latency counts from its due time."""
    n = int(rate_hz * seconds)
    lat = np.full(n, np.nan)
    with httpx.Client(base_url=base, timeout=10.0) as c:
        c.get("/api/v1/health")
        t0 = time.perf_counter()
        for i in range(n):
            due = t0 + i / rate_hz
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            r = c.get(paths[i % len(paths)])
            r.raise_for_status()
            lat[i] = time.perf_counter() - due
    return lat


def _ws_reader(url: str, stop: threading.Event, out: dict, ready: threading.Barrier) -> None:
    from websockets.sync.client import connect

    times: list[float] = []
    dropped = 0
    with connect(url, open_timeout=10, max_size=None) as ws:
        ready.wait(10)
        while not stop.is_set():
            try:
                msg = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            doc = json.loads(msg)
            if doc.get("type") == "telemetry":
                times += doc["t_s"]
            elif doc.get("type") == "dropped":
                dropped += doc["count"]
    out["times"], out["dropped"] = times, dropped


def _percentiles_ms(lat: np.ndarray) -> dict:
    return {"p50_ms": float(np.nanpercentile(lat, 50) * 1e3), "p99_ms": float(np.nanpercentile(lat, 99) * 1e3)}


def _e2e_flatness(progress, placement_error_mm: float) -> dict:
    from api_schema.jobs import JobCreate, RectangularGrid, SimOperator
    from backend.analysis.flatness import evaluate_flatness
    from backend.jobs.devices import open_node
    from backend.jobs.runner import JobRunner
    from backend.plans.jobs import job_plan
    from backend.settings import Settings
    from backend.storage.db import make_engine, make_sessionmaker
    from backend.storage.repo import Repo

    settings = Settings(sim_realtime=False, sim_surface_size_mm=10000.0, sim_surface_amplitude_mm=1.0)
    with tempfile.TemporaryDirectory() as d:
        repo = Repo(make_sessionmaker(make_engine(f"sqlite:///{Path(d) / 'e2e.sqlite'}")))
        spec = JobCreate(kind="flatness_grid", unattended=True,
                         operator=SimOperator(placement_error_mm=placement_error_mm),
                         grid=RectangularGrid(rows=5, columns=5, spacing_x_mm=2500, spacing_y_mm=2500),
                         transmitter_x_mm=settings.sim_tx_x_mm, transmitter_y_mm=settings.sim_tx_y_mm)

        async def run():
            node = await open_node(settings, lambda doc: None)
            runner = JobRunner(repo, {"default": node}, job_plan)
            await runner.start()
            job_id = runner.submit(spec)
            t0 = time.monotonic()
            while repo.job(job_id).state not in ("completed", "failed") and time.monotonic() - t0 < 1200:
                await asyncio.sleep(0.05)
            await runner.stop()
            await node.close()
            return job_id, node

        progress("end to end: 5 x 5 grid, 10 m x 10 m, unattended, lockstep clock, over the wire protocol ...")
        job_id, ex = asyncio.run(run())
        world = ex.world
        pts = repo.points(job_id)
        job = repo.job(job_id)
    ok = [p for p in pts if p.state == "measured"]
    x = np.array([p.x_mm for p in ok])
    y = np.array([p.y_mm for p in ok])
    meas = np.array([p.height_mm for p in ok])
    planned = np.array([float(world.surface_height_mm(p.x_mm, p.y_mm)) for p in ok])
    xa = np.array([ex.placements[p.index].x_mm for p in ok])
    ya = np.array([ex.placements[p.index].y_mm for p in ok])
    placed = np.array([float(world.surface_height_mm(a, b)) for a, b in zip(xa, ya, strict=True)])
    mz = lambda xx, yy, hh: evaluate_flatness(xx, yy, hh, reference="minimum-zone").flatness_mm  # noqa: E731
    f_meas, f_planned, f_placed = mz(x, y, meas), mz(x, y, planned), mz(xa, ya, placed)
    return {"e2e_state": job.state, "e2e_points_measured": len(ok), "e2e_points": len(pts),
            "e2e_sim_time_s": world.tx.t_s, "e2e_flatness_mm": f_meas, "e2e_true_flatness_planned_mm": f_planned,
            "e2e_true_flatness_placed_mm": f_placed, "e2e_flatness_error_mm": f_meas - f_planned,
            "e2e_flatness_error_vs_placed_mm": mz(xa, ya, meas) - f_placed,
            "e2e_placement_error_mm": spec.operator.placement_error_mm}


def run(seconds: float = 10.0, rate_hz: float = 100.0, ws_clients: int = 5, e2e: bool = True,
        placement_error_mm: float = 5.0, load: bool = True, progress: Callable[[str], None] = lambda s: None) -> dict:
    out: dict = {}
    if load:
        out.update(_load_phase(seconds, rate_hz, ws_clients, progress))
    if e2e:
        out.update(_e2e_flatness(progress, placement_error_mm))
    return out


def _load_phase(seconds: float, rate_hz: float, ws_clients: int, progress) -> dict:
    from backend.settings import Settings

    out: dict = {}
    with tempfile.TemporaryDirectory() as d:
        settings = Settings(port=_free_port(), db_url=f"sqlite:///{Path(d) / 'bench.sqlite'}", sim_realtime=True)
        base = f"http://127.0.0.1:{settings.port}"
        with _Server(settings) as srv:
            service = srv.app.state.service
            token = service.repo.create_token("bench")
            paths = ["/api/v1/health", "/api/v1/jobs", "/api/v1/devices"]
            progress(f"baseline: {rate_hz:g} GET/s for {seconds:g} s, service idle ...")
            idle = _load(base, paths, rate_hz, seconds)
            stop, readers, threads = threading.Event(), [{} for _ in range(ws_clients)], []
            ready = threading.Barrier(ws_clients + 1)
            for r in readers:
                t = threading.Thread(target=_ws_reader, args=(base.replace("http", "ws") + "/api/v1/stream", stop, r,
                                                              ready), daemon=True)
                t.start()
                threads.append(t)
            ready.wait(30)
            spec = {"kind": "flatness_grid", "unattended": True, "grid": JOB_GRID,
                    "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
            job = httpx.post(base + "/api/v1/jobs", json=spec, headers={"Authorization": f"Bearer {token}"}).json()
            jp = [f"/api/v1/jobs/{job['id']}", f"/api/v1/jobs/{job['id']}/points"]
            progress(f"loaded: {rate_hz:g} GET/s for {seconds:g} s while job {job['id']} runs, "
                     f"{ws_clients} WebSocket clients ...")
            loaded = _load(base, paths + jp, rate_hz, seconds)
            state = httpx.get(base + f"/api/v1/jobs/{job['id']}").json()["state"]
            httpx.post(base + f"/api/v1/jobs/{job['id']}/cancel", headers={"Authorization": f"Bearer {token}"})
            time.sleep(0.5)
            stop.set()
            for t in threads:
                t.join(10)
        counts = [len(r.get("times", [])) for r in readers]
        gaps = []
        for r in readers:
            t = np.asarray(r.get("times", []))
            gaps.append(int(np.sum(np.abs(np.diff(t) - 0.002) > 1e-6)) if t.size > 1 else 0)
        out.update({
            "rate_hz": rate_hz, "seconds": seconds,
            "idle_" + "p50_ms": _percentiles_ms(idle)["p50_ms"], "baseline_p99_ms": _percentiles_ms(idle)["p99_ms"],
            "p50_ms": _percentiles_ms(loaded)["p50_ms"], "p99_ms": _percentiles_ms(loaded)["p99_ms"],
            "job_state_during_load": state,
            "ws_clients": ws_clients, "ws_samples_per_client": counts,
            "ws_gaps_per_client": gaps, "ws_dropped_per_client": [r.get("dropped", 0) for r in readers],
            "ws_samples_lost": int(max(counts) - min(counts) + sum(gaps)) if counts else None,
        })
        out["ratio"] = out["p99_ms"] / out["baseline_p99_ms"]
    return out
