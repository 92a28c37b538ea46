"""Safe retries (Idempotency-Key) and signed webhooks with retries, against the service (issue 15)."""

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from fastapi.testclient import TestClient

from api_schema.jobs import ACTIVE_STATES
from backend.app import create_app
from backend.settings import Settings
from backend.webhooks.dispatcher import event_of
from backend.webhooks.signing import sign, verify

MEASURE = {"kind": "measure", "point": {"x_mm": 1500, "y_mm": 0}, "unattended": True,
           "transmitter_x_mm": -1500, "transmitter_y_mm": -1500}  # where the served simulator stands


@pytest.fixture
def client(tmp_path):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'svc.sqlite'}", sim_realtime=False,
                        webhook_retry_delays_s=[0.05, 0.05, 0.05])
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('test', 'admin')}"
        yield c
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('teardown', 'admin')}"
        for job in c.get("/api/v1/jobs").json()["data"]:  # leave no job running into the shutdown
            if job["state"] in ACTIVE_STATES:
                c.post(f"/api/v1/jobs/{job['id']}/cancel")
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and any(
                j["state"] in ACTIVE_STATES for j in c.get("/api/v1/jobs").json()["data"]):
            time.sleep(0.05)


class Receiver:
    """A real HTTP server on loopback that records every POST; answers ``fail_first`` 500s first."""

    def __init__(self, fail_first: int = 0):
        self.requests: list[tuple[dict, bytes]] = []
        self.fail_first = fail_first
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):
                body = self.rfile.read(int(self.headers["Content-Length"]))
                outer.requests.append((dict(self.headers), body))
                code = 500 if len(outer.requests) <= outer.fail_first else 200
                self.send_response(code)
                self.end_headers()

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/hook"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def wait_for(self, n: int, timeout_s: float = 120.0) -> None:
        t0 = time.monotonic()
        while len(self.requests) < n and time.monotonic() - t0 < timeout_s:
            time.sleep(0.02)
        assert len(self.requests) >= n, f"received {len(self.requests)} of {n} posts"

    def close(self):
        self.httpd.shutdown()


def _jobs(c) -> int:
    return c.get("/api/v1/jobs").json()["count"]


def test_same_key_same_body_returns_the_first_job(client):
    h = {"Idempotency-Key": "retry-1"}
    a = client.post("/api/v1/jobs", json=MEASURE, headers=h)
    b = client.post("/api/v1/jobs", json=dict(reversed(list(MEASURE.items()))), headers=h)  # same body, other order
    assert a.status_code == b.status_code == 201
    assert a.json()["id"] == b.json()["id"]
    assert b.headers.get("Idempotent-Replayed") == "true" and "Idempotent-Replayed" not in a.headers
    assert _jobs(client) == 1


def test_same_key_other_body_is_a_conflict(client):
    client.post("/api/v1/jobs", json=MEASURE, headers={"Idempotency-Key": "k"})
    other = {**MEASURE, "point": {"x_mm": 2000, "y_mm": 0}}
    r = client.post("/api/v1/jobs", json=other, headers={"Idempotency-Key": "k"})
    assert r.status_code == 409
    assert "Idempotency-Key 'k'" in r.json()["detail"]
    assert _jobs(client) == 1


def test_without_a_key_every_post_creates(client):
    client.post("/api/v1/jobs", json=MEASURE)
    client.post("/api/v1/jobs", json=MEASURE)
    assert _jobs(client) == 2


def test_expired_keys_are_forgotten(client):
    from backend.storage.automation import IdempotencyRow

    client.post("/api/v1/jobs", json=MEASURE, headers={"Idempotency-Key": "old"})
    with client.app.state.service.repo.sessions.begin() as s:
        for row in s.query(IdempotencyRow):
            row.created_at = "2000-01-01T00:00:00.000+00:00"
    client.post("/api/v1/jobs", json=MEASURE, headers={"Idempotency-Key": "old"})
    assert _jobs(client) == 2


def test_webhook_gets_job_completed_signed(client):
    rx = Receiver()
    try:
        hook = client.post("/api/v1/webhooks", json={"url": rx.url, "events": ["job.completed"],
                                                     "secret": "s3cret-value"})
        assert hook.status_code == 201 and "secret" not in hook.json()
        job = client.post("/api/v1/jobs", json=MEASURE).json()
        rx.wait_for(1)
        headers, body = rx.requests[0]
        assert verify(body, "s3cret-value", headers["X-Laseralign-Signature"])
        doc = json.loads(body)
        assert doc["event"] == "job.completed" and doc["data"]["id"] == job["id"]
        assert doc["data"]["state"] == "completed" and headers["X-Laseralign-Delivery"] == doc["delivery_id"]
        log: list = []
        deadline = time.monotonic() + 60  # the attempt is logged just after the receiver answered
        while not log and time.monotonic() < deadline:
            log = client.get(f"/api/v1/webhooks/{hook.json()['id']}/deliveries").json()
            time.sleep(0.02)
        assert [d["ok"] for d in log] == [True]
    finally:
        rx.close()


def test_failing_receiver_gets_the_retry_and_the_job_is_unaffected(client):
    rx = Receiver(fail_first=2)
    try:
        hook = client.post("/api/v1/webhooks", json={"url": rx.url, "events": ["job.completed"],
                                                     "secret": "another-secret"})
        client.post("/api/v1/jobs", json=MEASURE)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            log = client.get(f"/api/v1/webhooks/{hook.json()['id']}/deliveries").json()
            completed = [d for d in log if d["event"] == "job.completed"]
            if any(d["ok"] for d in completed):
                break
            time.sleep(0.05)
        assert any(d["ok"] for d in completed), log
        assert len({d["delivery_id"] for d in log}) == 1  # one delivery, retried under its id
        attempts = sorted(log, key=lambda d: d["attempt"])
        assert [(d["attempt"], d["status_code"]) for d in attempts] == [(1, 500), (2, 500), (3, 200)]
        assert attempts[0]["next_retry_s"] == 0.05 and attempts[-1]["next_retry_s"] is None
        bodies = {body for _, body in rx.requests}
        assert len(bodies) == 1  # the retry sends the same signed document
        assert client.get("/api/v1/jobs").json()["data"][0]["state"] == "completed"
    finally:
        rx.close()


def test_unreachable_url_is_a_logged_failure_not_a_job_error(client):
    hook = client.post("/api/v1/webhooks", json={"url": "http://127.0.0.1:9/none", "events": ["job.completed"],
                                                 "secret": "whatever-1"}).json()
    job = client.post("/api/v1/jobs", json=MEASURE).json()
    deadline = time.monotonic() + 120
    log = []
    while time.monotonic() < deadline and len(log) < 4:
        log = client.get(f"/api/v1/webhooks/{hook['id']}/deliveries").json()
        time.sleep(0.05)
    assert len(log) == 4 and not any(d["ok"] for d in log)  # first try + 3 retries
    assert log[0]["next_retry_s"] is None and log[0]["status_code"] is None and log[0]["error"]
    assert client.get(f"/api/v1/jobs/{job['id']}").json()["state"] == "completed"


def test_webhook_routes_errors(client):
    assert client.post("/api/v1/webhooks", json={"url": "ftp://x/y", "events": ["job.failed"],
                                                 "secret": "12345678"}).status_code == 422
    assert client.post("/api/v1/webhooks", json={"url": "http://x/y", "events": ["job.exploded"],
                                                 "secret": "12345678"}).status_code == 422
    assert client.get("/api/v1/webhooks/99").status_code == 404
    assert client.delete("/api/v1/webhooks/99").status_code == 404
    h = client.post("/api/v1/webhooks", json={"url": "http://x/y", "events": ["job.failed"], "secret": "12345678"})
    assert client.get("/api/v1/webhooks").json()["count"] == 1
    assert client.delete(f"/api/v1/webhooks/{h.json()['id']}").status_code == 204
    assert client.get("/api/v1/webhooks").json()["count"] == 0
    del client.headers["Authorization"]
    assert client.get("/api/v1/webhooks").status_code == 401


def test_events_only_on_a_change_of_state():
    last: dict = {}
    assert event_of({"type": "job", "job_id": 1, "state": "running"}, last) == ("job.running", {"job_id": 1})
    assert event_of({"type": "job", "job_id": 1, "state": "running", "points_done": 1}, last) is None
    assert event_of({"type": "telemetry", "t_s": [0.0]}, last) is None
    assert event_of({"type": "health", "status": "ok"}, last) is None
    assert event_of({"type": "health", "status": "degraded", "reason": "x"}, last)[0] == "device.degraded"
    assert event_of({"type": "health", "status": "ok"}, last)[0] == "device.ok"


def test_signature_is_hmac_sha256_of_the_body():
    # RFC 4231 test case 2: key "Jefe", data "what do ya want for nothing?"
    assert sign(b"what do ya want for nothing?", "Jefe") == (
        "sha256=5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843")
    assert not verify(b"tampered", "Jefe", sign(b"what do ya want for nothing?", "Jefe"))
