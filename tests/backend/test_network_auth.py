"""The tablet on the network (issue 14 item 5) against a real `laseralign serve`: HTTPS with a pair
from `laseralign cert create`, plain HTTP refused beyond loopback, reads need authentication, the
one-time login link, CSRF on cookie writes, the Origin of WebSocket upgrades, roles.

The service is bound to 0.0.0.0 (so it is "beyond loopback") on a free port; the tests connect to
127.0.0.1 only, so the traffic stays on loopback."""

import os
import re
import ssl
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from backend.cli import main as cli
from tests.backend.poses import KNOWN_POSE
from tests.backend.test_restart import free_port

ROOT = Path(__file__).resolve().parents[2]
LASERALIGN = [sys.executable, "-m", "backend.cli"]
SPEC = {"kind": "flatness_grid", "unattended": True, "transmitter_x_mm": -1500, "transmitter_y_mm": -1500, **KNOWN_POSE,
        "grid": {"kind": "rectangular", "rows": 1, "columns": 3, "spacing_x_mm": 2000, "spacing_y_mm": 2000}}


def _token(db: str, role: str) -> str:
    return subprocess.run(LASERALIGN + ["token", "create", "--role", role, "--db", db], cwd=ROOT,
                          capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    d = tmp_path_factory.mktemp("tls")
    out = subprocess.run(LASERALIGN + ["cert", "create", "--out", str(d), "--no-hostname"], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    assert "cert.pem" in out.stdout
    db = f"sqlite:///{d / 'net.sqlite'}"
    port = free_port()
    env = {**os.environ, "LASERALIGN_SIM_REALTIME": "false"}
    proc = subprocess.Popen(LASERALIGN + ["serve", "--host", "0.0.0.0", "--port", str(port), "--db", db, "--no-viser",
                                          "--tls-cert", str(d / "cert.pem"), "--tls-key", str(d / "key.pem")],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    link = None
    for line in proc.stdout:
        m = re.search(r"(https://\S+/\?login=([A-Za-z0-9_-]+))", line)
        if m:
            link = m.group(2)
            break
    assert link, "serve printed no https login link"
    threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()  # keep the pipe drained
    ctx = ssl.create_default_context(cafile=str(d / "cert.pem"))
    base = f"https://127.0.0.1:{port}"
    for _ in range(600):
        try:
            httpx.get(f"{base}/", verify=ctx, timeout=1.0)
            break
        except httpx.HTTPError:
            time.sleep(0.1)
    else:
        proc.kill()
        pytest.fail("service did not start")
    try:
        yield {"base": base, "ctx": ctx, "link": link, "db": db, "port": port, "cert": d / "cert.pem"}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def test_plain_http_refused_beyond_loopback_without_insecure_lan(tmp_path, capsys):
    db = f"sqlite:///{tmp_path / 'x.sqlite'}"
    rc = cli(["serve", "--host", "0.0.0.0", "--port", str(free_port()), "--db", db, "--no-viser"])
    err = capsys.readouterr().err
    assert rc == 2 and "--insecure-lan" in err and "--tls-cert" in err and len(err.strip().splitlines()) == 1
    rc = cli(["serve", "--host", "0.0.0.0", "--tls-cert", str(tmp_path / "nope.pem"), "--tls-key", "k.pem"])
    assert rc == 2 and "does not exist" in capsys.readouterr().err


def test_https_only_and_the_certificate_verifies(served):
    # the served certificate verifies against cert.pem for 127.0.0.1; plain HTTP on that port gets no answer
    assert httpx.get(f"{served['base']}/", verify=served["ctx"]).status_code == 200
    with pytest.raises(httpx.HTTPError):
        httpx.get(f"http://127.0.0.1:{served['port']}/api/v1/health", timeout=3.0)


def test_reads_need_authentication_beyond_loopback(served):
    b, ctx = served["base"], served["ctx"]
    for path in ("/api/v1/jobs", "/api/v1/health", "/api/v1/devices", "/openapi.json", "/docs"):
        r = httpx.get(b + path, verify=ctx)
        assert r.status_code == 401, (path, r.status_code)
    viewer = _token(served["db"], "viewer")
    r = httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers={"Authorization": f"Bearer {viewer}"})
    assert r.status_code == 200 and "data" in r.json()
    r = httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers={"Authorization": "Bearer not-a-token"})
    assert r.status_code == 401
    # the console's page and static files hold no data: they load so the login link can work
    assert httpx.get(f"{b}/ui/api.js", verify=ctx).status_code == 200


def test_login_link_cookie_once_then_csrf_and_origin(served):
    b, ctx = served["base"], served["ctx"]
    r = httpx.get(f"{b}/?login={served['link']}", verify=ctx, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/"
    cookies = r.headers.get_list("set-cookie")
    session = next(c for c in cookies if c.startswith("laseralign_session="))
    csrf_c = next(c for c in cookies if c.startswith("laseralign_csrf="))
    for flag in ("HttpOnly", "Secure", "SameSite=Strict"):
        assert flag in session, (flag, session)
    assert "HttpOnly" not in csrf_c and "Secure" in csrf_c  # the console's script reads it
    sid = session.split(";")[0].split("=", 1)[1]
    csrf = csrf_c.split(";")[0].split("=", 1)[1]
    # the link is spent
    again = httpx.get(f"{b}/?login={served['link']}", verify=ctx, follow_redirects=False)
    assert again.status_code == 403 and "already used" in again.json()["detail"]
    jar = {"Cookie": f"laseralign_session={sid}; laseralign_csrf={csrf}"}
    me = httpx.get(f"{b}/api/v1/auth/session", verify=ctx, headers=jar).json()
    assert me["role"] == "admin" and me["via"] == "session" and me["beyond_loopback"] is True
    assert httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers=jar).status_code == 200
    # a cookie write without the CSRF header is refused, with it accepted
    r = httpx.post(f"{b}/api/v1/jobs", json=SPEC, verify=ctx, headers=jar)
    assert r.status_code == 403 and "X-CSRF-Token" in r.json()["detail"]
    r = httpx.post(f"{b}/api/v1/jobs", json=SPEC, verify=ctx, headers={**jar, "X-CSRF-Token": "wrong"})
    assert r.status_code == 403
    r = httpx.post(f"{b}/api/v1/jobs", json=SPEC, verify=ctx, headers={**jar, "X-CSRF-Token": csrf})
    assert r.status_code == 201, r.text
    httpx.post(f"{b}/api/v1/jobs/{r.json()['id']}/cancel", verify=ctx, headers={**jar, "X-CSRF-Token": csrf})
    # WebSocket: the served origin with the session works; another origin is refused
    wss = f"wss://127.0.0.1:{served['port']}/api/v1/stream"
    with connect(wss, ssl=ctx, origin=f"https://127.0.0.1:{served['port']}", additional_headers=jar,
                 open_timeout=5) as ws:
        ws.ping().wait(5)
    with pytest.raises(InvalidStatus) as exc:
        connect(wss, ssl=ctx, origin="https://evil.example", additional_headers=jar, open_timeout=5)
    assert exc.value.response.status_code == 403
    with pytest.raises(InvalidStatus):  # no session, no token: refused beyond loopback
        connect(wss, ssl=ctx, open_timeout=5)
    # logging out ends the session
    assert httpx.post(f"{b}/api/v1/auth/logout", verify=ctx, headers=jar).status_code == 204
    assert httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers=jar).status_code == 401


def test_roles_enforced(served):
    b, ctx = served["base"], served["ctx"]
    h = {role: {"Authorization": f"Bearer {_token(served['db'], role)}"} for role in ("viewer", "operator", "admin")}
    r = httpx.post(f"{b}/api/v1/jobs", json=SPEC, verify=ctx, headers=h["viewer"])
    assert r.status_code == 403 and "operator" in r.json()["detail"]
    r = httpx.post(f"{b}/api/v1/jobs", json=SPEC, verify=ctx, headers=h["operator"])
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    assert httpx.post(f"{b}/api/v1/jobs/{job_id}/cancel", verify=ctx, headers=h["viewer"]).status_code == 403
    assert httpx.post(f"{b}/api/v1/jobs/{job_id}/cancel", verify=ctx, headers=h["operator"]).status_code in (200, 409)
    # devices and webhooks are the admin's
    hook = {"url": "https://example.invalid/hook", "events": ["job.finished"], "secret": "s" * 16}
    for role in ("viewer", "operator"):
        assert httpx.post(f"{b}/api/v1/devices/connect", json={"device": "sim"}, verify=ctx,
                          headers=h[role]).status_code == 403
        assert httpx.get(f"{b}/api/v1/webhooks", verify=ctx, headers=h[role]).status_code == 403
        assert httpx.post(f"{b}/api/v1/webhooks", json=hook, verify=ctx, headers=h[role]).status_code == 403
    assert httpx.get(f"{b}/api/v1/webhooks", verify=ctx, headers=h["admin"]).status_code == 200
    # tokens over the API are the admin's too: create (shown once), list (no secret), revoke
    assert httpx.post(f"{b}/api/v1/tokens", json={"name": "x"}, verify=ctx, headers=h["operator"]).status_code == 403
    r = httpx.post(f"{b}/api/v1/tokens", json={"name": "tablet-2", "role": "viewer"}, verify=ctx, headers=h["admin"])
    assert r.status_code == 201 and r.json()["role"] == "viewer"
    made = r.json()
    listed = httpx.get(f"{b}/api/v1/tokens", verify=ctx, headers=h["admin"]).json()
    assert any(t["id"] == made["id"] and t["role"] == "viewer" for t in listed)
    assert all("token" not in t for t in listed)
    made_h = {"Authorization": f"Bearer {made['token']}"}
    assert httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers=made_h).status_code == 200
    assert httpx.delete(f"{b}/api/v1/tokens/{made['id']}", verify=ctx, headers=h["admin"]).status_code == 204
    assert httpx.get(f"{b}/api/v1/jobs", verify=ctx, headers=made_h).status_code == 401  # revoked
    # the proxied 3D view acts with an operator token: a viewer may not reach it (here it is not started: 503)
    assert httpx.get(f"{b}/viser/", verify=ctx, headers=h["viewer"]).status_code == 403
    assert httpx.get(f"{b}/viser/", verify=ctx, headers=h["operator"]).status_code == 503
    # a viewer reads
    assert httpx.get(f"{b}/api/v1/jobs/{job_id}", verify=ctx, headers=h["viewer"]).status_code == 200


def test_loopback_reads_stay_open_and_check_transport():
    from backend.cli.serve import check_transport
    from backend.settings import Settings

    assert check_transport(Settings(host="127.0.0.1")) is None
    assert check_transport(Settings(host="0.0.0.0", insecure_lan=True)) is None
    assert "refusing plain HTTP" in check_transport(Settings(host="192.168.1.20"))
    assert not Settings(host="localhost").beyond_loopback and Settings(host="::").beyond_loopback
