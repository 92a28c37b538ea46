"""The live stream loses nothing: every telemetry sample the transmitter sent reaches every
subscriber, contiguous in the device's sample clock (the fan-out to real WebSocket clients under
load is measured by `laseralign bench api`)."""

import asyncio

import numpy as np

from backend.api.stream import Broadcaster
from tests.backend.test_app import client, settings, wait_state  # noqa: F401  (fixtures)

PERIOD_S = 0.002


def test_every_subscriber_gets_every_telemetry_sample_contiguous_in_device_time(client, settings):  # noqa: F811
    spec = {"kind": "measure", "unattended": True, "point": {"x_mm": 3000.0, "y_mm": 500.0},
            "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
    broadcaster = client.app.state.service.broadcaster
    queues = [broadcaster.subscribe() for _ in range(3)]
    job = client.post("/api/v1/jobs", json=spec).json()
    assert wait_state(client, job["id"], ("completed", "failed"))["state"] == "completed"
    per_client = []
    for q in queues:
        docs = []
        while not q.empty():
            docs.append(q.get_nowait())
        assert not getattr(q, "dropped", 0)
        per_client.append([t for d in docs if d["type"] == "telemetry" for t in d["t_device_s"]])
    t = np.asarray(per_client[0])
    assert t.size > 500  # more than a second of 500 Hz telemetry
    assert np.allclose(np.diff(t), PERIOD_S, rtol=0, atol=1e-9)  # no sample missing, none twice
    assert all(c == per_client[0] for c in per_client[1:])


def test_a_slow_subscriber_loses_its_oldest_documents_and_is_told_how_many():
    async def main():
        b = Broadcaster(maxsize=3)
        q = b.subscribe()
        for i in range(5):
            b.publish({"type": "telemetry", "i": i})
        return [q.get_nowait()["i"] for _ in range(3)], q.dropped

    kept, dropped = asyncio.run(main())
    assert kept == [2, 3, 4] and dropped == 2


def test_a_typed_subscriber_gets_only_its_types():
    from backend.api.stream import Broadcaster

    b = Broadcaster()
    everything, jobs_only = b.subscribe(), b.subscribe(types=frozenset({"job"}))
    for doc in ({"type": "telemetry", "t_s": [0.0]}, {"type": "job", "job_id": 1, "state": "running"}):
        b.publish(doc)
    assert everything.qsize() == 2
    assert jobs_only.qsize() == 1 and jobs_only.get_nowait()["type"] == "job"
