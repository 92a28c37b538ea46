"""device.degraded and device.ok webhooks when a link drops and comes back (issues 15 and 10):
the emulator over TCP with a link-drop fault, a real receiver on loopback."""

import json
import time

from backend.webhooks.signing import verify
from tests.backend.automation.test_idempotency_webhooks import Receiver
from tests.backend.links.helpers import emulator, run_job, service


def test_a_dropped_link_is_told_as_device_degraded_then_device_ok(tmp_path):
    rx = Receiver()
    try:
        with emulator(["link-drop:at=2,for=1"], tcp=True) as (_server, urls), \
                service(f"{urls['tx']},{urls['det']}", tmp_path) as c:
            c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('admin', 'admin')}"
            r = c.post("/api/v1/webhooks", json={"url": rx.url, "events": ["device.degraded", "device.ok"],
                                                 "secret": "device-secret"})
            assert r.status_code == 201, r.text
            job, _points, _states, _health = run_job(c)
            deadline = time.monotonic() + 30
            while len(rx.requests) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
        events = [json.loads(body)["event"] for _, body in rx.requests]
        assert events[:2] == ["device.degraded", "device.ok"], events
        headers, body = rx.requests[0]
        assert verify(body, "device-secret", headers["X-Laseralign-Signature"])
        doc = json.loads(body)
        assert doc["data"]["status"] == "degraded" and "reconnecting" in doc["data"]["reason"]
        assert job["state"] == "completed"
    finally:
        rx.close()
