"""The viser 3D/trace view in a real browser: it renders, follows a simulated job as it runs
(status, points, surface, traces), and its controls only submit commands to the API."""

from __future__ import annotations

import numpy as np
import pytest
from playwright.sync_api import Page, expect

from frontend import scene
from frontend.viser_view import ViserView


@pytest.fixture
def view(server):
    # on the port the service proxies under /viser/ (as `laseralign serve` starts it)
    v = ViserView(server.url, port=server.app.state.settings.viser_port, token=server.token, poll_s=0.2).start()
    try:
        yield v
    finally:
        v.stop()


def post_job(server, **kw) -> int:
    import httpx

    settings = server.app.state.settings
    spec = {"kind": "flatness_grid", "grid": {"kind": "rectangular", "rows": 2, "columns": 2, "spacing_x_mm": 3000,
                                              "spacing_y_mm": 3000},
            "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm, **kw}
    r = httpx.post(f"{server.url}/api/v1/jobs", json=spec, headers={"Authorization": f"Bearer {server.token}"})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_view_binds_to_loopback_by_default(view):
    assert view.server.get_host() == "127.0.0.1"


@pytest.mark.parametrize("browser_page", ["landscape"], indirect=True)
def test_view_renders_and_follows_a_running_job(browser_page: Page, view, server, artifacts):
    page = browser_page
    page.goto(view.url)
    expect(page.locator("canvas").first).to_be_visible()
    expect(page.get_by_text("Job controls")).to_be_visible()
    page.screenshot(path=str(artifacts / "viser-1-idle.png"))
    job_id = post_job(server, unattended=True)
    expect(page.get_by_text(f"Job {job_id}")).to_be_visible()
    expect(page.get_by_text("completed · point 4 of 4")).to_be_visible()
    expect(page.get_by_text("least-squares deviation")).to_be_visible()  # colour scale filled in
    page.wait_for_timeout(1500)  # let the software WebGL renderer draw the last scene before the picture
    page.screenshot(path=str(artifacts / "viser-2-job-done.png"))
    assert view.stream.samples > 0  # live telemetry reached the traces
    assert page.js_errors == []


@pytest.mark.parametrize("browser_page", ["landscape"], indirect=True)
def test_view_buttons_submit_commands_to_the_api(browser_page: Page, view, server, artifacts):
    import httpx

    page = browser_page
    job_id = post_job(server)  # an operator job: it waits for the placement to be confirmed
    page.goto(view.url)
    expect(page.get_by_text("waiting_for_operator · point 0 of 4")).to_be_visible()
    # the view commands with its token but never shows it (no token field, not in the page)
    expect(page.get_by_text("Job controls")).to_be_visible()
    assert page.get_by_label("Token").count() == 0 and server.token not in page.content()
    page.get_by_role("button", name="Confirm placement").click()
    expect(page.get_by_text("point 1 of 4")).to_be_visible()
    page.get_by_role("button", name="Cancel").click()
    expect(page.get_by_text("cancelled")).to_be_visible()
    page.screenshot(path=str(artifacts / "viser-3-cancelled.png"))
    assert httpx.get(f"{server.url}/api/v1/jobs/{job_id}").json()["state"] == "cancelled"


@pytest.mark.parametrize("browser_page", ["portrait"], indirect=True)
def test_view_is_embedded_in_the_console_on_its_origin(browser_page: Page, view, server, artifacts):
    page = browser_page
    page.goto(server.login_url())
    page.click("#setup-units [data-units=mm]")
    page.click("#setup-save")
    page.click("nav [data-screen=view]")
    frame = page.frame_locator("#viser-frame")
    expect(frame.get_by_text("Job controls")).to_be_visible()  # the scene's WebSocket came through /viser/
    job_id = post_job(server, unattended=True)
    expect(frame.get_by_text(f"Job {job_id}")).to_be_visible()
    src = page.locator("#viser-frame").get_attribute("src")
    assert src == "/viser/" and page.frames[1].url.startswith(server.url + "/viser/")
    page.wait_for_timeout(1000)
    page.screenshot(path=str(artifacts / "800x1280-3d-view-embedded.png"))
    assert page.js_errors == []


def test_surface_mesh_interpolates_between_points_and_colours_by_deviation():
    xy = np.array([[0.0, 0.0], [3000.0, 0.0], [3000.0, 3000.0], [0.0, 3000.0]])
    dev = np.array([-0.02, 0.02, -0.02, 0.02])
    v, f, c = scene.surface_mesh(xy, dev, exag_m_per_mm=10.0, n=11)
    assert v.shape == (121, 3) and f.shape == (200, 3) and c.shape == (121, 3)
    assert v[:, 2].max() == pytest.approx(0.2) and v[:, 2].min() == pytest.approx(-0.2)
    assert tuple(c[np.argmax(v[:, 2])]) == (178, 24, 43)  # the highest point is red


def test_detector_is_drawn_at_its_estimated_distance_and_bearing():
    p = scene.detector_position_m((-1500.0, -1500.0), 0.0, 2.0 ** 0.5 * 1.5, np.pi / 4)
    assert p[:2] == pytest.approx([0.0, 0.0], abs=1e-9)
