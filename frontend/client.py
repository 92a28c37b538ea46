"""A small client of the public laseralign API (stdlib HTTP and the websockets package that viser
already brings): the 3D view reads documents and submits commands through it, nothing else."""

from __future__ import annotations

import json
import ssl
import threading
import urllib.error
import urllib.request
from collections import deque


class ApiError(RuntimeError):
    pass


def tls_context(ca_file: str | None) -> ssl.SSLContext | None:
    """Verification against the service's own (self-signed) certificate when one is given."""
    return ssl.create_default_context(cafile=ca_file) if ca_file else None


class ApiClient:
    def __init__(self, base_url: str, token: str | None = None, timeout_s: float = 5.0, ca_file: str | None = None):
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.timeout_s = timeout_s
        self.ssl = tls_context(ca_file)

    def _request(self, method: str, path: str, body: dict | None = None):
        headers = {"Accept": "application/json"}
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        if self.token:  # beyond loopback reads need it too
            headers["Authorization"] = f"Bearer {self.token}"
        req = urllib.request.Request(self.base_url + path, data=data, headers=headers, method=method)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s, context=self.ssl) as r:
                return json.loads(r.read() or b"null")
        except urllib.error.HTTPError as exc:
            try:
                detail = json.loads(exc.read()).get("detail")
            except (ValueError, AttributeError):
                detail = exc.reason
            raise ApiError(f"{method} {path}: {exc.code} {detail}") from None
        except (urllib.error.URLError, TimeoutError, ConnectionError) as exc:
            raise ApiError(f"{method} {path}: {exc}") from None

    def get(self, path: str):
        return self._request("GET", path)

    def post(self, path: str, body: dict | None = None):
        return self._request("POST", path, body)


class TelemetryStream:
    """Reads ``WS /api/v1/stream`` in a daemon thread and keeps the last ``seconds`` of telemetry
    (500 Hz) in ring buffers; job documents only bump ``job_events`` (the poller re-reads)."""

    KEYS = ("t_s", "theta_rad", "theta_ref_rad", "voltage_v", "current_a")

    def __init__(self, base_url: str, seconds: float = 4.0, rate_hz: int = 500, token: str | None = None,
                 ca_file: str | None = None):
        self.headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.ssl = tls_context(ca_file)
        self.url = base_url.rstrip("/").replace("http://", "ws://").replace("https://", "wss://") + "/api/v1/stream"
        n = int(seconds * rate_hz)
        self.buffers = {k: deque(maxlen=n) for k in self.KEYS}
        self.lock = threading.Lock()
        self.job_events = 0
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viser-telemetry", daemon=True)

    def start(self) -> TelemetryStream:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3)

    def snapshot(self) -> dict[str, list[float]]:
        with self.lock:
            return {k: list(v) for k, v in self.buffers.items()}

    def _run(self) -> None:
        from websockets.sync.client import connect

        while not self._stop.is_set():
            try:
                with connect(self.url, open_timeout=3, close_timeout=1, additional_headers=self.headers,
                             **({"ssl": self.ssl} if self.ssl and self.url.startswith("wss") else {})) as ws:
                    while not self._stop.is_set():
                        try:
                            msg = ws.recv(timeout=0.5)
                        except TimeoutError:
                            continue
                        self._on(json.loads(msg))
            except Exception:  # the service restarts or is not up yet: retry
                self._stop.wait(1.0)

    def _on(self, doc: dict) -> None:
        if doc.get("type") == "telemetry":
            with self.lock:
                for k in self.KEYS:
                    self.buffers[k].extend(doc.get(k, []))
                self.samples += len(doc.get("t_s", []))
        elif doc.get("type") == "job":
            self.job_events += 1
