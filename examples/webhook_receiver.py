"""Register a webhook, run a measure job, and receive its signed ``job.completed`` event on a small
HTTP server of our own (verifying the HMAC-SHA256 signature), then delete the webhook.

    python examples/webhook_receiver.py --base-url http://127.0.0.1:8000 --token $ADMIN_TOKEN [--listen-port 0]

(webhooks are admin-only: `laseralign token create --role admin`)

The receiver listens on 127.0.0.1: the service must be able to reach it (same machine here).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import queue
import secrets
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from _common import parser

from api_schema.jobs import GridPoint, JobCreate
from backend.client import Client


def verify(body: bytes, secret: str, header: str | None) -> bool:
    """What any receiver does: recompute sha256=HMAC(secret, raw body) and compare in constant time."""
    expected = "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()
    return header is not None and hmac.compare_digest(expected, header)


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--listen-port", type=int, default=0)
    args = p.parse_args()
    secret = secrets.token_urlsafe(24)
    got: queue.Queue = queue.Queue()

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            body = self.rfile.read(int(self.headers["Content-Length"]))
            ok = verify(body, secret, self.headers.get("X-Laseralign-Signature"))
            self.send_response(204 if ok else 401)
            self.end_headers()
            got.put((ok, json.loads(body)))

        def log_message(self, *a):
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", args.listen_port), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{httpd.server_address[1]}/laseralign"
    with Client(args.base_url, token=args.token) as c:
        hook = c.create_webhook(url, ["job.completed", "job.incomplete", "job.failed"], secret)
        try:
            job = c.create_job(JobCreate(kind="measure", unattended=True, point=GridPoint(x_mm=1500, y_mm=0),
                      transmitter_x_mm=args.transmitter_x_mm, transmitter_y_mm=args.transmitter_y_mm))
            while True:
                ok, doc = got.get(timeout=600)
                if doc["data"]["id"] == job.id:
                    break
            print(f"received {doc['event']} for job {job.id} (delivery {doc['delivery_id']}), "
                  f"signature {'valid' if ok else 'INVALID'}")
        finally:
            c.delete_webhook(hook.id)
            httpd.shutdown()
    return 0 if ok and doc["event"] == "job.completed" else 1


if __name__ == "__main__":
    sys.exit(main())
