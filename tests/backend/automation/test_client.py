"""The Python client against a served simulator (uvicorn on loopback, lockstep sim): every route,
sync and async, errors as typed exceptions; every example in examples/ runs and exits 0."""

import asyncio
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from api_schema.jobs import GridPoint, JobCreate, JobPublic, PointPublic, RectangularGrid
from api_schema.live import LiveFoot, LiveState
from backend.client import AsyncClient, Client, Conflict, Invalid, NotFoundError, Unauthorized
from tests.frontend.conftest import ServerThread, free_port

ROOT = Path(__file__).resolve().parents[3]
MEASURE = JobCreate(kind="measure", unattended=True, point=GridPoint(x_mm=1500, y_mm=0),
                   transmitter_x_mm=-1500, transmitter_y_mm=-1500)  # where the served simulator stands


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from backend.app import create_app
    from backend.settings import Settings

    db = tmp_path_factory.mktemp("client") / "client.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False, webhook_retry_delays_s=[0.05])
    with ServerThread(create_app(settings), free_port()) as srv:
        srv.token = srv.app.state.service.repo.create_token("client-tests", "admin")
        yield srv
        with Client(srv.url, token=srv.token) as c:  # leave nothing running into the shutdown
            for j in c.jobs(limit=500).data:
                if j.state not in ("completed", "incomplete", "failed", "cancelled"):
                    c.cancel(j.id)
            for j in c.jobs(limit=500).data:
                c.wait(j.id, timeout_s=120, poll_s=0.05)


@pytest.fixture(scope="module")
def served_live(tmp_path_factory):
    """A served simulator with four detectors: a live job's four feet, one detector each (its own
    service: the detectors stay on the feet after a live job)."""
    from backend.app import create_app
    from backend.settings import Settings

    db = tmp_path_factory.mktemp("client-live") / "client.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False, sim_detectors=4)
    with ServerThread(create_app(settings), free_port()) as srv:
        srv.token = srv.app.state.service.repo.create_token("client-live-tests", "admin")
        yield srv
        with Client(srv.url, token=srv.token) as c:
            for j in c.jobs(limit=500).data:
                if j.state not in ("completed", "incomplete", "failed", "cancelled"):
                    c.cancel(j.id)
            for j in c.jobs(limit=500).data:
                c.wait(j.id, timeout_s=120, poll_s=0.05)


@pytest.fixture
def client(served):
    with Client(served.url, token=served.token) as c:
        yield c


def test_jobs_routes(client):
    job = client.create_job(MEASURE, idempotency_key="client-measure")
    again = client.create_job(MEASURE, idempotency_key="client-measure")
    assert isinstance(job, JobPublic) and again.id == job.id
    with pytest.raises(Conflict, match="Idempotency-Key"):
        client.create_job(MEASURE.model_copy(update={"tolerance_mm": 1.0}), idempotency_key="client-measure")
    done = client.wait(job.id, timeout_s=300, poll_s=0.05)
    assert done.state == "completed" and client.job(job.id).id == job.id
    assert any(j.id == job.id for j in client.jobs().data)
    pts = client.points(job.id)
    assert isinstance(pts[0], PointPublic) and pts[0].height_mm is not None
    assert client.results(job.id, tolerance_mm=0.5)["tolerance_mm"] == 0.5
    assert client.traces(job.id, point=0)["documents"]
    assert client.export_json(job.id)["job"]["id"] == job.id
    assert client.export_csv(job.id).splitlines()[0].startswith("index,")
    with pytest.raises(Conflict):
        client.confirm(job.id)  # finished: not waiting for the operator
    with pytest.raises(NotFoundError):
        client.job(10**9)


def test_control_routes(client):
    grid = JobCreate(kind="flatness_grid", grid=RectangularGrid(rows=1, columns=2, spacing_x_mm=500,
                                                                spacing_y_mm=500, origin_x_mm=1000),
                    transmitter_x_mm=-1500, transmitter_y_mm=-1500)
    job = client.create_job(grid)  # attended: waits for the operator's confirm
    for _ in range(2000):
        if client.job(job.id).state == "waiting_for_operator":
            break
    assert client.job(job.id).state == "waiting_for_operator"
    assert client.pause(job.id).id == job.id
    assert client.resume(job.id).id == job.id
    client.cancel(job.id)
    assert client.wait(job.id, timeout_s=120, poll_s=0.05).state == "cancelled"


def test_service_sim_and_ui_routes(client):
    assert client.health()["device"] == "sim"
    assert "default" in str(client.devices())
    assert len(client.sim_step_response(step_rad=0.2, duration_s=1.0)["t_s"]) == 500
    assert "surface" in str(client.sim_truth()).lower() or client.sim_truth()
    assert client.ui_config()
    assert len(client.ui_grid_preview({"kind": "rectangular", "rows": 2, "columns": 2, "spacing_x_mm": 100,
                                       "spacing_y_mm": 100})) == 4
    assert client.ui_reports() is not None
    with pytest.raises(Invalid, match="step_rad"):
        client.sim_step_response(step_rad="abc")


def test_workbench_routes(client):
    asset = client.create_asset("bed 1", idempotency_key="asset-bed-1")
    assert client.create_asset("bed 1", idempotency_key="asset-bed-1").id == asset.id
    assert any(a.id == asset.id for a in client.assets().data)
    grid = JobCreate(kind="flatness_grid", unattended=True, asset_id=asset.id, tolerance_mm=0.5,
                     transmitter_x_mm=-1500, transmitter_y_mm=-1500,
                     grid=RectangularGrid(rows=2, columns=2, spacing_x_mm=1000, spacing_y_mm=1000, origin_x_mm=1000))
    first = client.wait(client.create_job(grid).id, timeout_s=300, poll_s=0.05)
    ev = client.evaluate(first.id, {"exclude": [3], "reference": "least-squares"})
    assert ev["flatness_mm"] >= 0 and client.evaluations(first.id)
    with pytest.raises(Invalid):
        client.evaluate(first.id, {"exclude": [0, 1, 2, 3]})
    assert client.report_pdf(first.id).startswith(b"%PDF")
    client.sim_adjust({"x_mm": 1000, "y_mm": 0, "radius_mm": 300, "delta_mm": 0.2})
    second = client.wait(client.create_job(grid).id, timeout_s=300, poll_s=0.05)
    cmp = client.compare(asset.id, first.id, second.id, align="none")
    assert len(cmp.points) == 4 and max(abs(p.difference_mm) for p in cmp.points) > 0.1
    assert [j.id for j in client.asset(asset.id).jobs] == [first.id, second.id]
    assert client.merge_stations({"jobs": [first.id, second.id]})
    with pytest.raises(NotFoundError):
        client.asset(10**9)


LIVE_FEET = [LiveFoot(x_mm=0, y_mm=0, label="A"), LiveFoot(x_mm=2000, y_mm=0, label="B"),
             LiveFoot(x_mm=2000, y_mm=1200, label="C"), LiveFoot(x_mm=0, y_mm=1200, label="D")]


def _foot(state: LiveState, label: str):
    return next(f for f in state.feet if f.label == label)


def test_live_routes(served_live):
    with Client(served_live.url, token=served_live.token) as client:
        _live_routes(client)


def _live_routes(client):
    kw = {"tolerance_mm": 0.05, "unattended": True, "transmitter_x_mm": -1500, "transmitter_y_mm": -1500}
    job = client.create_live_job(LIVE_FEET, idempotency_key="client-live", **kw)
    assert job.kind == "live" and client.create_live_job(LIVE_FEET, idempotency_key="client-live", **kw).id == job.id
    state = client.wait_live(job.id, lambda s: all(f.shim_mm is not None for f in s.feet), timeout_s=300, poll_s=0.05)
    assert isinstance(state, LiveState) and [f.label for f in state.feet] == ["A", "B", "C", "D"]
    assert state.state == "running" and state.reference == "minimum-shim"
    # the foot needing the most shim sinks 0.4 mm: below the plane, the plane stays and its shim grows by 0.4 mm
    x = max(state.feet, key=lambda f: f.shim_mm)
    assert x.shim_mm > 0.01, state  # the simulated floor under the feet is not flat
    cycles = state.cycles
    assert client.sim_adjust_foot(job.id, x.label, -0.4)["detector"] == x.detector
    # a reading under way when the foot sank averages samples from before and after: wait for the
    # second reading that ends after the adjustment, which began after it (the first may straddle it)
    t_adjusted_s = client.live(job.id).t_s
    first = client.wait_live(job.id, lambda s: (_foot(s, x.label).updated_at_s or 0.0) > t_adjusted_s,
                             timeout_s=300, poll_s=0.05)
    t_first_s = _foot(first, x.label).updated_at_s
    state = client.wait_live(job.id, lambda s: _foot(s, x.label).updated_at_s > t_first_s, timeout_s=300,
                             poll_s=0.05)
    assert 0.35 < _foot(state, x.label).shim_mm - x.shim_mm < 0.45, (x, _foot(state, x.label))
    assert state.cycles - cycles <= 3  # followed within a few cycles (of every foot)
    with pytest.raises(Invalid, match="Z"):
        client.soft_foot(job.id, "Z")  # no such foot
    assert client.soft_foot(job.id, "B").id == job.id  # unattended on the simulator: the steps confirm themselves
    state = client.wait_live(job.id, lambda s: _foot(s, "B").soft_foot_mm is not None, timeout_s=300, poll_s=0.05)
    assert abs(_foot(state, "B").soft_foot_mm) < 0.05  # nothing loosened on the simulator: no soft foot
    assert client.stop(job.id).id == job.id
    done = client.wait(job.id, timeout_s=120, poll_s=0.05)
    assert done.state == "completed"
    assert sorted(p.label for p in client.points(job.id)) == ["A", "B", "C", "D"]
    assert client.live(job.id).state == "completed"  # the final state stays readable
    with pytest.raises(Conflict):
        client.stop(job.id)  # finished
    other = client.create_job(MEASURE)
    with pytest.raises(Conflict, match="not a live job"):
        client.live(other.id)
    client.wait(other.id, timeout_s=300, poll_s=0.05)


def test_webhook_routes(client):
    hook = client.create_webhook("http://127.0.0.1:9/x", ["job.failed"], "secret-123")
    assert client.webhook(hook.id).url == "http://127.0.0.1:9/x"
    assert any(h.id == hook.id for h in client.webhooks().data)
    assert client.deliveries(hook.id) == []
    client.delete_webhook(hook.id)
    with pytest.raises(NotFoundError):
        client.webhook(hook.id)


def test_a_bad_token_is_unauthorized(served):
    with Client(served.url, token="nope") as c, pytest.raises(Unauthorized):
        c.create_job(MEASURE)


def test_wait_ws_is_told_by_the_stream(client):
    job = client.create_job(MEASURE)
    assert client.wait_ws(job.id, timeout_s=300).state == "completed"


def test_async_client(served):
    async def run():
        async with AsyncClient(served.url, token=served.token) as c:
            assert (await c.health())["device"] == "sim"
            job = await c.create_job(MEASURE, idempotency_key="async-1")
            assert (await c.create_job(MEASURE, idempotency_key="async-1")).id == job.id
            done = await c.wait(job.id, timeout_s=300, poll_s=0.05)
            return done, await c.points(job.id)

    # in a thread of its own: a browser test earlier in the session may leave this thread's loop running
    with ThreadPoolExecutor(1) as pool:
        done, pts = pool.submit(asyncio.run, run()).result()
    assert done.state == "completed" and pts[0].height_mm is not None


@pytest.mark.parametrize("example", sorted(p.name for p in (ROOT / "examples").glob("*.py")
                                           if not p.name.startswith("_")))
def test_example_runs(request, example, tmp_path):
    served = request.getfixturevalue("served_live" if example == "run_live_job.py" else "served")
    r = subprocess.run([sys.executable, str(ROOT / "examples" / example), "--base-url", served.url,
                        "--token", served.token], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, f"{example} exited {r.returncode}\n{r.stdout}\n{r.stderr}"
    assert r.stdout.strip()
    if example == "run_grid.py":
        assert "minimum-zone   flatness" in r.stdout
    if example == "run_live_job.py":
        assert "4 of 4 feet recorded" in r.stdout and "total shim" in r.stdout
