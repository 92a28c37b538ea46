"""Browser-test fixtures: the service in-process on a free loopback port (uvicorn in a thread, the
simulator as fast as it runs), and Debian's chromium driven by Playwright (no browser download)."""

from __future__ import annotations

import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

import pytest

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts" / "frontend"
CHROMIUM = "/usr/bin/chromium"
# without the background-networking flags Chromium's own connections are refused on a closed network
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SIZES = {"landscape": {"width": 1280, "height": 800}, "portrait": {"width": 800, "height": 1280}}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerThread:
    """uvicorn.Server on 127.0.0.1 in a daemon thread; the app (and its service) stay reachable."""

    def __init__(self, app, port: int):
        import uvicorn

        self.app = app
        self.port = port
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                                    timeout_graceful_shutdown=2))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def __enter__(self):
        self.thread.start()
        for _ in range(2000):
            if self.server.started:
                return self
            time.sleep(0.01)
        raise RuntimeError("the test server did not start")

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(timeout=30)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


# a service and a Playwright driver per test module, not per session: under pytest-xdist a worker runs
# several modules, and a job one module left running or queued on a shared service held the next
# module's jobs ("Queued", fourteenth session); Playwright's sync API keeps its event loop running in
# the main thread until it stops, and every later asyncio.run() in that worker failed
@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from backend.app import create_app
    from backend.settings import Settings

    db = tmp_path_factory.mktemp("ui") / "ui.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False, viser_port=free_port())
    with ServerThread(create_app(settings), free_port()) as srv:
        srv.token = srv.app.state.service.repo.create_token("browser-tests", "admin")  # for httpx and viser
        srv.login_url = lambda: f"{srv.url}/?login={srv.app.state.auth.new_login_link()}"  # one use each
        yield srv


@pytest.fixture(scope="module")
def playwright_driver():
    from playwright.sync_api import expect

    expect.set_options(timeout=60_000)  # an upper bound for slow machines, never a timing assertion
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: `make browser-deps` installs Debian's chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        yield p


@pytest.fixture
def browser_page(playwright_driver, request):
    """A fresh chromium profile (its own --user-data-dir) at the viewport named by the param."""
    size = SIZES[getattr(request, "param", "landscape")]
    profile = tempfile.mkdtemp(prefix="chromium-")
    context = playwright_driver.chromium.launch_persistent_context(
        profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, viewport=size,
        has_touch=True, accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.js_errors = errors
    try:
        yield page
    finally:
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:  # what the operator saw when it failed
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / f"FAILED-{request.node.name}.png"), full_page=True)
        context.close()
        shutil.rmtree(profile, ignore_errors=True)
