"""``laseralign bench api``: service latency under load, telemetry fan-out, end-to-end accuracy.

1. A real ``laseralign serve`` process on 127.0.0.1 (free port, temporary SQLite file, simulated
   devices in real time). Open-loop load of mixed GETs at ``rate_hz`` for ``seconds`` from this
   process, first with the service idle, then while an unattended sim grid job runs.
2. During the loaded phase ``ws_clients`` WebSocket clients (in a process of their own) read
   ``/api/v1/stream``; every telemetry sample (500 Hz) must reach every client: the samples'
   device times (``t_device_s``) must be contiguous 2 ms steps and the counts equal across
   clients. The host times (``t_s``) step when the link re-estimates the device clock's offset:
   those steps are counted apart (``ws_host_time_steps_per_client``); they are not lost samples.
3. Before and after in the same run: each of ``repeats`` rounds starts the service once per
   configuration, interleaved (a change of the machine's load falls on both alike): "sim-process"
   (the default device, the simulator in its own process) and the baseline, "in-process" (the
   simulator stepping its world on the service's event loop, ``sim#inprocess``) or, with
   ``baseline_root``, the service of another checkout (e.g. the code before this change) with its
   default device. p50/p95/p99 of the pooled rounds with 95 % moving-block bootstrap intervals
   (backend/bench/latency.py), and the loaded p99 ratio after / before with its interval.
4. End to end in sim, as fast as possible: a 5 x 5 grid on a 10 m x 10 m floor with +-1 mm
   features, unattended; minimum-zone flatness against the truth, at the planned points and at
   the points where the simulated operator really put the detector.
Only loopback traffic; every loop is bounded in count and time.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import numpy as np

from backend.bench import latency

JOB_GRID = {"kind": "rectangular", "rows": 3, "columns": 3, "spacing_x_mm": 2500, "spacing_y_mm": 2500}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    """``laseralign serve`` as its own process, as in the field: the benchmark's clients (this
    process and the WebSocket process) do not share its interpreter."""

    def __init__(self, port: int, db_url: str, env: dict | None = None, loop_log: Path | None = None):
        self.port, self.db_url, self.env, self.loop_log = port, db_url, dict(env or {}), loop_log
        self.proc: subprocess.Popen | None = None

    def token(self) -> str:
        return subprocess.run([sys.executable, "-m", "backend.cli", "token", "create", "--db", self.db_url],
                              capture_output=True, text=True, check=True).stdout.strip()

    def __enter__(self):
        root = str(Path(__file__).resolve().parents[2])  # this checkout, unless the configuration names another
        env = {**os.environ, "LASERALIGN_SIM_REALTIME": "true", "PYTHONPATH": root, **self.env}
        serve = ["serve", "--port", str(self.port), "--db", self.db_url, "--no-viser"]
        watch = [str(Path(__file__).with_name("loopwatch.py")), str(self.loop_log)] if self.loop_log else []
        self.proc = subprocess.Popen([sys.executable, *(watch or ["-m", "backend.cli"]), *serve], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while True:
            try:
                httpx.get(f"http://127.0.0.1:{self.port}/api/v1/health", timeout=1.0)
                return self
            except httpx.HTTPError:
                if self.proc.poll() is not None or time.monotonic() - t0 > 180:
                    self.__exit__()
                    raise RuntimeError("the service did not start within 180 s") from None
                time.sleep(0.05)

    def __exit__(self, *exc):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _cpu_s(pid: int) -> float:
    """CPU time (user + system) of a process so far, from /proc (0 where there is none)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _children(pid: int) -> list[int]:
    try:
        return [int(k) for t in Path(f"/proc/{pid}/task").iterdir() for k in (t / "children").read_text().split()]
    except OSError:
        return []


class _Cpu:
    """CPU seconds per wall second of the service process and of its children (the simulator
    process) over a phase: the work the service does, whatever else the machine runs."""

    def __init__(self, pid: int):
        self.pid = pid

    def __enter__(self):
        self.t0, self.own0 = time.monotonic(), _cpu_s(self.pid)
        self.kids0 = {k: _cpu_s(k) for k in _children(self.pid)}
        return self

    def __exit__(self, *exc):
        dt = time.monotonic() - self.t0
        self.service = (_cpu_s(self.pid) - self.own0) / dt
        self.children = sum(_cpu_s(k) - self.kids0.get(k, 0.0) for k in _children(self.pid)) / dt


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

    device_times: list[float] = []
    host_times: list[float] = []
    dropped = 0
    with connect(url, open_timeout=10, max_size=None) as ws:
        ready.wait(10)
        while True:  # after ``stop``, read on until the stream has been quiet for 0.5 s (what is sent is read)
            try:
                msg = ws.recv(timeout=0.5)
            except TimeoutError:
                if stop.is_set():
                    break
                continue
            doc = json.loads(msg)
            if doc.get("type") == "telemetry":
                device_times += doc["t_device_s"]
                host_times += doc["t_s"]
            elif doc.get("type") == "dropped":
                dropped += doc["count"]
    out["device_times"], out["host_times"], out["dropped"] = device_times, host_times, dropped


def _ws_clients(url: str, n: int, ready, stop, results) -> None:
    """``n`` WebSocket clients in their own process (threads); each one's samples go to ``results``."""
    stop_t, outs = threading.Event(), [{} for _ in range(n)]
    barrier = threading.Barrier(n + 1)
    threads = [threading.Thread(target=_ws_reader, args=(url, stop_t, o, barrier), daemon=True) for o in outs]
    for t in threads:
        t.start()
    barrier.wait(30)
    ready.set()
    stop.wait(600)
    stop_t.set()
    for t in threads:
        t.join(10)
    results.put(outs)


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


CONFIGS = {
    # the service as it ships: the simulated devices in their own process (backend/factory/sim_process.py)
    "sim-process": {"LASERALIGN_DEVICE": "sim"},
    # before (the same run's baseline): the simulator stepping its world on the service's event loop
    "in-process": {"LASERALIGN_DEVICE": "sim#inprocess"},
}


def run(seconds: float = 10.0, rate_hz: float = 100.0, ws_clients: int = 5, e2e: bool = True,
        placement_error_mm: float = 5.0, load: bool = True, repeats: int = 1, baseline: bool = True,
        baseline_root: str | None = None, progress: Callable[[str], None] = lambda s: None) -> dict:
    out: dict = {}
    if load:
        configs = {"sim-process": CONFIGS["sim-process"]}
        if baseline_root:  # the other checkout's service, its default device, its own code
            root = str(Path(baseline_root).resolve())
            configs[f"baseline {root}"] = {"LASERALIGN_DEVICE": "sim", "PYTHONPATH": root}
        elif baseline:
            configs["in-process"] = CONFIGS["in-process"]
        out.update(_load_phase(seconds, rate_hz, ws_clients, repeats, configs, progress))
    if e2e:
        out.update(_e2e_flatness(progress, placement_error_mm))
    return out


def _one_run(env: dict, seconds: float, rate_hz: float, ws_clients: int, progress) -> dict:
    """One service start: the idle load, then the same load while a job runs and ``ws_clients`` read
    the stream; the latencies (s) and what each WebSocket client received."""
    from backend.settings import Settings

    defaults = Settings()
    with tempfile.TemporaryDirectory() as d:
        port = _free_port()
        base = f"http://127.0.0.1:{port}"
        loop_log = Path(d) / "loop.jsonl"
        with _Server(port, f"sqlite:///{Path(d) / 'bench.sqlite'}", env, loop_log) as srv:
            token = srv.token()
            srv.proc.send_signal(signal.SIGUSR1)  # the loop figures from here on (start-up apart)
            paths = ["/api/v1/health", "/api/v1/jobs", "/api/v1/devices"]
            progress(f"  idle: {rate_hz:g} GET/s for {seconds:g} s ...")
            with _Cpu(srv.proc.pid) as cpu_idle:
                idle = _load(base, paths, rate_hz, seconds)
            srv.proc.send_signal(signal.SIGUSR1)
            ctx = multiprocessing.get_context("spawn")
            ready, stop, results = ctx.Event(), ctx.Event(), ctx.Queue()
            clients = ctx.Process(target=_ws_clients, args=(base.replace("http", "ws") + "/api/v1/stream", ws_clients,
                                                            ready, stop, results), daemon=True)
            clients.start()
            if not ready.wait(60):
                raise RuntimeError("the WebSocket clients did not connect within 60 s")
            spec = {"kind": "flatness_grid", "unattended": True, "grid": JOB_GRID,
                    "transmitter_x_mm": defaults.sim_tx_x_mm, "transmitter_y_mm": defaults.sim_tx_y_mm}
            auth = {"Authorization": f"Bearer {token}"}
            job = httpx.post(base + "/api/v1/jobs", json=spec, headers=auth).json()
            jp = [f"/api/v1/jobs/{job['id']}", f"/api/v1/jobs/{job['id']}/points"]
            progress(f"  loaded: {rate_hz:g} GET/s for {seconds:g} s while job {job['id']} runs, "
                     f"{ws_clients} WebSocket clients (own process) ...")
            with _Cpu(srv.proc.pid) as cpu_loaded:
                loaded = _load(base, paths + jp, rate_hz, seconds)
            srv.proc.send_signal(signal.SIGUSR1)
            state = httpx.get(base + f"/api/v1/jobs/{job['id']}").json()["state"]
            httpx.post(base + f"/api/v1/jobs/{job['id']}/cancel", headers=auth)
            time.sleep(0.5)
            stop.set()
            readers = results.get(timeout=60)
            clients.join(10)
        loop = _loop_phases(loop_log)
    return {"loop": loop, "idle": idle, "loaded": loaded, "readers": readers, "state": state,
            "cpu": {"idle_service": cpu_idle.service, "idle_children": cpu_idle.children,
                    "loaded_service": cpu_loaded.service, "loaded_children": cpu_loaded.children}}


def _loop_phases(path: Path) -> dict:
    """The loop watch's figures of the idle and the loaded phase (backend/bench/loopwatch.py)."""
    for _ in range(50):  # the service writes them when it gets the signal
        lines = path.read_text().splitlines() if path.exists() else []
        if len(lines) >= 3:
            return {"idle": json.loads(lines[1]), "loaded": json.loads(lines[2])}
        time.sleep(0.1)
    return {}


def _pooled_ws(rounds: list[dict]) -> dict:
    """Per-client lists of every round one after the other; the losses summed over the rounds."""
    out = {k: [v for r in rounds for v in r[k]] for k in rounds[0] if k != "ws_samples_lost"}
    out["ws_samples_lost"] = sum(r["ws_samples_lost"] or 0 for r in rounds)
    return out


def _load_phase(seconds: float, rate_hz: float, ws_clients: int, repeats: int, configs_env: dict[str, dict],
                progress) -> dict:
    """``repeats`` rounds; in each, one service start per configuration (interleaved, so a change of
    the machine's load falls on both alike)."""
    out: dict = {"loadavg_1min_at_start": os.getloadavg()[0], "cpu_count": os.cpu_count(), "rate_hz": rate_hz,
                 "seconds": seconds, "repeats": repeats, "p99_target_ms": 25.0}
    names = list(configs_env)
    runs: dict[str, list[dict]] = {n: [] for n in names}
    for r in range(repeats):
        for n in names:
            progress(f"round {r + 1}/{repeats}, {n} (device {configs_env[n]['LASERALIGN_DEVICE']}):")
            runs[n].append(_one_run(configs_env[n], seconds, rate_hz, ws_clients, progress))
    configs = {}
    for n in names:
        idle, loaded = [x["idle"] for x in runs[n]], [x["loaded"] for x in runs[n]]
        configs[n] = {"device": configs_env[n]["LASERALIGN_DEVICE"],
                      "idle": latency.percentiles_ms(idle), "loaded": latency.percentiles_ms(loaded),
                      "loaded_p99_ms_per_run": [latency.p50_p99_ms(x)["p99_ms"] for x in loaded],
                      "p99_ratio_loaded_over_idle": latency.ratio(loaded, idle),
                      "job_state_during_load": [x["state"] for x in runs[n]],
                      "cpu_s_per_s": {k: float(np.mean([x["cpu"][k] for x in runs[n]])) for k in runs[n][0]["cpu"]},
                      "loop": latency.loop_summary([x["loop"] for x in runs[n]]),
                      **_pooled_ws([latency.ws_summary(x["readers"]) for x in runs[n]])}
    out["configs"] = configs
    main = configs[names[0]]  # the figures of the service as it ships, as before
    out.update({"idle_p50_ms": main["idle"]["p50_ms"]["value"], "baseline_p99_ms": main["idle"]["p99_ms"]["value"],
                "p50_ms": main["loaded"]["p50_ms"]["value"], "p99_ms": main["loaded"]["p99_ms"]["value"],
                "p50_ratio": main["loaded"]["p50_ms"]["value"] / main["idle"]["p50_ms"]["value"],
                "p99_ratio": main["p99_ratio_loaded_over_idle"]["value"],
                "job_state_during_load": main["job_state_during_load"][-1], "ws_clients": ws_clients,
                **{k: v for k, v in main.items() if k.startswith("ws_")}})
    out["ratio"] = out["p99_ratio"]
    if len(names) > 1:
        before = [x["loaded"] for x in runs[names[1]]]
        after = [x["loaded"] for x in runs[names[0]]]
        out["loaded_p99_after_over_before"] = latency.ratio(after, before)
        out["loaded_p50_after_over_before"] = latency.ratio(after, before, q=50)
    out["loadavg_1min_at_end"] = os.getloadavg()[0]
    return out
