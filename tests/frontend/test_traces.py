"""The trace and capture charts on uPlot in a real browser (Debian's chromium via Playwright) at
both tablet sizes, under the console's own strict Content-Security-Policy (no inline script or
style), so the vendored uPlot must load and draw as its own script file. Screenshots go to
test-artifacts/frontend/."""

from __future__ import annotations

import time

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.frontend.test_console import TIMEOUT_MS, setup_console, shot


def record_csp_violations(page: Page) -> None:
    page.add_init_script("window.__csp = []; document.addEventListener('securitypolicyviolation', "
                         "(e) => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI));")


def finished_job(server) -> int:
    """A two-point unattended sim job made through the API (the traces need measured points)."""
    auth = {"Authorization": f"Bearer {server.token}"}
    with httpx.Client(base_url=server.url, headers=auth, timeout=30) as c:
        truth = c.get("/api/v1/sim/truth").json()
        job = c.post("/api/v1/jobs", json={
            "kind": "flatness_grid", "unattended": True, "drift_check": False,
            "grid": {"kind": "free", "points": [{"x_mm": 0, "y_mm": 0, "label": "A"},
                                                {"x_mm": 3000, "y_mm": 0, "label": "B"}]},
            "transmitter_x_mm": truth["tx_x_mm"], "transmitter_y_mm": truth["tx_y_mm"]})
        assert job.status_code in (200, 201), job.text
        job_id = job.json()["id"]
        for _ in range(3000):  # bounded poll, no timing assertion
            state = c.get(f"/api/v1/jobs/{job_id}").json()["state"]
            if state in ("completed", "incomplete", "failed", "cancelled"):
                break
            time.sleep(0.1)
        assert state == "completed", state
        return job_id


def x_range(page: Page, host: str) -> tuple[float, float]:
    el = page.locator(host)
    return float(el.get_attribute("data-x-min")), float(el.get_attribute("data-x-max"))


def drag_zoom(page: Page, host: str, frac0: float, frac1: float) -> None:
    """Press, move and release the mouse across a fraction of the chart's plotting area."""
    box = page.locator(f"{host} .u-over").bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + frac0 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + (frac0 + frac1) / 2 * box["width"], y, steps=5)
    page.mouse.move(box["x"] + frac1 * box["width"], y, steps=5)
    page.mouse.up()


@pytest.mark.parametrize("browser_page", ["landscape", "portrait"], indirect=True, ids=["1280x800", "800x1280"])
def test_live_trace_is_a_uplot_chart_that_zooms_under_a_strict_csp(browser_page: Page, server, artifacts, request):
    page = browser_page
    size = request.node.callspec.id
    page.set_default_timeout(TIMEOUT_MS)
    job_id = finished_job(server)
    record_csp_violations(page)
    csp = httpx.get(f"{server.url}/").headers.get("content-security-policy", "")
    assert "script-src 'self'" in csp and "unsafe-inline" not in csp, csp  # the console's strict policy
    setup_console(page, server, "mm")
    page.evaluate(f"localStorage.setItem('laseralign.job', '{job_id}')")
    page.click("nav [data-screen=traces]")
    expect(page.locator("#trace-point option")).to_have_count(2)
    for host in ("#trace-theta", "#trace-drive", "#trace-psd"):
        expect(page.locator(f"{host} .uplot canvas")).to_have_count(1)
    expect(page.locator("#trace-theta .u-legend")).to_contain_text("θ_ref (mrad)")
    t0, t1 = x_range(page, "#trace-theta")
    assert t1 > t0
    drag_zoom(page, "#trace-theta", 0.3, 0.6)
    z0, z1 = x_range(page, "#trace-theta")
    assert t0 < z0 < z1 < t1
    assert (z1 - z0) < 0.5 * (t1 - t0)  # about 30 % of the trace is left in view
    assert x_range(page, "#trace-drive") == (z0, z1)  # the point's charts zoom together
    page.locator("#trace-theta .u-over").hover()
    expect(page.locator("#trace-theta .u-legend .u-value").first).not_to_have_text("—")  # the cursor's values
    shot(page, artifacts, f"{size}-traces-uplot-zoomed")
    page.locator("#trace-theta .u-over").dblclick()
    assert x_range(page, "#trace-theta") == (t0, t1)

    # the capture: zooming picks the range the metrics and the export use
    page.click("#cap-run")
    expect(page.locator("#cap-out [data-metric=overshoot_pct] b")).to_contain_text("%")
    expect(page.locator("#cap-theta .uplot canvas")).to_have_count(1)
    c0, c1 = x_range(page, "#cap-theta")
    drag_zoom(page, "#cap-theta", 0.1, 0.5)
    z0, z1 = x_range(page, "#cap-theta")
    assert c0 < z0 < z1 < c1
    assert float(page.input_value("#cap-from")) == pytest.approx(z0, abs=1e-3)
    assert float(page.input_value("#cap-to")) == pytest.approx(z1, abs=1e-3)
    shot(page, artifacts, f"{size}-capture-uplot-zoomed")
    assert page.js_errors == []
    assert page.evaluate("() => window.__csp") == []
