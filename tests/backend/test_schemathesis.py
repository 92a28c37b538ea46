"""Property-based requests generated from the exported OpenAPI document find no server error
(5xx) on a live service (real uvicorn on loopback, temporary SQLite file, fast sim clock)."""

import json
import socket
import threading
import time

import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from backend.cli.openapi import OPENAPI_PATH

schema = schemathesis.openapi.from_dict(json.loads(OPENAPI_PATH.read_text()))


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    import uvicorn

    from backend.app import create_app
    from backend.settings import Settings

    port = _free_port()
    db = tmp_path_factory.mktemp("st") / "st.sqlite"
    app = create_app(Settings(port=port, db_url=f"sqlite:///{db}", sim_realtime=False))
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(600):
        if server.started:
            break
        time.sleep(0.05)
    state = {"token": app.state.service.repo.create_token("schemathesis", "admin"), "repo": app.state.service.repo}
    yield f"http://127.0.0.1:{port}", state
    server.should_exit = True
    thread.join(30)


@schema.parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error(case, live):
    base_url, state = live
    response = case.call(base_url=base_url, headers={"Authorization": f"Bearer {state['token']}"}, timeout=30)
    assert response.status_code < 500, f"{case.method} {case.formatted_path}: {response.status_code} {response.text}"
    if state["repo"].token_role(state["token"]) is None:  # DELETE /tokens/{id} revoked our own: make another
        state["token"] = state["repo"].create_token("schemathesis", "admin")
