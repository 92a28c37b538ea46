"""Health with several detectors (issue 13 item 1): the service on a three-detector emulator over
TCP lists every detector link, goes degraded naming detector 1 while the fault plan cuts its link,
and back to ok when the link returns; the device card lists each detector."""

from __future__ import annotations

import contextlib

from backend.emulator.core import EmulatorCore
from backend.emulator.faults import FaultPlan
from backend.emulator.server import EmulatorServer
from backend.emulator.worlds import sim_world
from tests.backend.links.helpers import service, wait_health


@contextlib.contextmanager
def three_detector_emulator(faults: list[str]):
    core = EmulatorCore(sim_world(0, detector_at_mm=None, n_detectors=3), lockstep=True,
                        faults=FaultPlan.parse(faults))
    server = EmulatorServer(core, realtime=False)
    urls = {k: f"socket://127.0.0.1:{v}" for k, v in server.listen_tcp("127.0.0.1", 0).items()}
    server.start()
    try:
        yield ",".join(urls[link] for link in ("tx", "det", "det1", "det2"))
    finally:
        server.close()


def test_health_lists_three_detectors_and_is_degraded_while_detector_1_is_cut(tmp_path):
    with three_detector_emulator(["link-drop:at=0,for=4,device=detector1"]) as device, \
            service(device, tmp_path) as c:
        degraded = c.get("/api/v1/health").json()
        ok = wait_health(c, "ok")
        cards = c.get("/api/v1/devices").json()["devices"]["default"]
    assert degraded["status"] == "degraded", degraded
    assert "default detector 1 (det1) reconnecting" in degraded["reason"]
    assert "transmitter" not in degraded["reason"] and "detector (" not in degraded["reason"]
    links = degraded["devices"]["default"]
    assert [d["name"] for d in links["detectors"]] == ["det", "det1", "det2"]
    assert [d["state"] for d in links["detectors"]] == ["connected", "reconnecting", "connected"]
    assert links["detector"]["state"] == "connected" and not links["connected"]
    assert ok["status"] == "ok" and [d["state"] for d in ok["devices"]["default"]["detectors"]] == ["connected"] * 3
    assert [d["name"] for d in cards["detectors"]] == ["det", "det1", "det2"]
    assert [d["connected"] for d in cards["detectors"]] == [True, True, True]


def _grid_job_heights(tmp_path, n: int, place_others: bool) -> list[float]:
    """A 1 x 2 grid job (lockstep, detector 0) on a world with ``n`` detectors; with
    ``place_others`` detectors 1.. stand beside the grid's points, inside every search window."""
    from fastapi.testclient import TestClient

    from backend.app import create_app
    from backend.settings import Settings
    from sim.world import Placement
    from tests.backend.links.helpers import run_job

    settings = Settings(device="sim", db_url=f"sqlite:///{tmp_path / f'n{n}-{place_others}.sqlite'}",
                        sim_realtime=False, sim_tx_x_mm=0.0, sim_tx_y_mm=0.0, sim_detectors=n)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('t')}"
        if place_others:
            world = c.app.state.service.world()
            for i in range(1, n):
                world.place_detector(Placement(3500.0 + 300.0 * i, 700.0), index=i)
        job, points, _, _ = run_job(c)
        assert job["state"] == "completed", job
        assert len(c.get("/api/v1/health").json()["devices"]["default"]["detectors"]) == n
    return [p["height_mm"] for p in points]


def test_a_grid_job_sees_only_detector_0_whatever_the_other_detectors_do(tmp_path):
    """Detector 0 is the one-detector world bit for bit: extra detectors and their links change
    nothing of a grid job's heights (sim_detectors, lockstep), unplaced or standing on the floor
    after a live job (their beam events or readings must not end the job's searches early or read
    as a blocked beam)."""
    one = _grid_job_heights(tmp_path, 1, False)
    assert len(one) == 2
    assert _grid_job_heights(tmp_path, 3, False) == one
    assert _grid_job_heights(tmp_path, 3, True) == one
