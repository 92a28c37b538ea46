"""The tablet console in a real browser (Debian's chromium via Playwright): a whole simulated job
clicked through at 1280x800 and 800x1280, prompts, pause/resume/cancel, results, traces, export.
Screenshots of every main screen go to test-artifacts/frontend/."""

from __future__ import annotations

import csv
import io

import pytest
from playwright.sync_api import Page, expect

TIMEOUT_MS = 60_000  # generous upper bounds only: nothing here asserts on timing


def shot(page: Page, artifacts, name: str) -> None:
    page.screenshot(path=str(artifacts / f"{name}.png"), full_page=True)


def setup_console(page: Page, server, unit: str) -> None:
    page.goto(server.login_url())  # the one-time login link opens the session (no token in the page)
    expect(page.locator("#screen-setup")).to_be_visible()
    expect(page.locator("#setup-session")).to_contain_text("Signed in as admin")
    assert "login=" not in page.url  # the link is not left in the address bar or history
    assert server.token not in page.content()
    page.click(f"#setup-units [data-units={unit}]")
    page.click("#setup-save")
    expect(page.locator("#device-list")).to_contain_text("Simulator")


def new_rect_job(page: Page, rows: int, cols: int, spacing: str, tolerance: str) -> None:
    page.click("nav [data-screen=new]")
    page.click("#templates [data-template=rectangular]")
    page.fill("#job-form [name=rows]", str(rows))
    page.fill("#job-form [name=columns]", str(cols))
    page.fill("#job-form [name=spacing_x]", spacing)
    page.fill("#job-form [name=spacing_y]", spacing)
    page.fill("#job-form [name=tolerance]", tolerance)
    expect(page.locator("#preview-count")).to_have_text(f"{rows * cols} points")


@pytest.mark.parametrize("browser_page, unit", [("landscape", "mm"), ("portrait", "in")],
                         indirect=["browser_page"], ids=["1280x800-mm", "800x1280-inch"])
def test_operator_runs_a_whole_sim_job_and_reads_the_results(browser_page: Page, server, artifacts, unit):
    page, size = browser_page, "1280x800" if unit == "mm" else "800x1280"
    page.set_default_timeout(TIMEOUT_MS)
    setup_console(page, server, unit)
    shot(page, artifacts, f"{size}-1-device")
    # the service has POST /api/v1/devices/connect: the console offers sim or a serial URL
    expect(page.locator("#connect")).to_contain_text("serial URL")

    spacing = "3000" if unit == "mm" else "118.11"  # 3 m either way
    tolerance = "1" if unit == "mm" else "0.04"
    new_rect_job(page, 2, 2, spacing, tolerance)
    expect(page.locator("#job-form")).to_contain_text(f"({unit})")
    shot(page, artifacts, f"{size}-2-new-job-preview")
    page.click("#start-job")

    # step by step: one prompt per point (and the plan's drift-check revisits), each confirmed with the big button
    seen = []
    while True:
        # predicates as functions: the console's CSP forbids evaluating strings (no 'unsafe-eval')
        page.wait_for_function("() => !document.querySelector('#prompt').hidden"
                               " || !document.querySelector('#to-results').hidden")
        if page.locator("#to-results").is_visible():
            break
        text = page.locator("#prompt-text").inner_text()
        assert "Place the detector" in text or "place the detector" in text, text
        if len(seen) < 4:
            expect(page.locator("#progress-text")).to_contain_text(f"Point {len(seen) + 1} of 4")
        seen.append(text)
        if len(seen) == 2:
            shot(page, artifacts, f"{size}-3-run-prompt")
        assert page.locator("#confirm").bounding_box()["height"] >= 100  # a large touch target
        page.locator("#confirm").tap()
        page.wait_for_function("t => document.querySelector('#prompt').hidden"
                               " || document.querySelector('#prompt-text').textContent !== t", arg=text)
        assert len(seen) < 20
    labels = [t.split()[4] for t in seen[:4]]
    assert labels == ["R1C1", "R1C2", "R2C2", "R2C1"], seen  # serpentine order of the grid plan
    expect(page.locator("#job-state")).to_have_text("Completed")
    expect(page.locator("#progress-text")).to_have_text("All 4 points done")
    expect(page.locator("#psd-label")).to_contain_text("last reading")
    shot(page, artifacts, f"{size}-4-run-completed")

    page.click("#to-results")
    expect(page.locator("#flatness .flat")).to_have_count(3)
    for ref in ("least-squares", "minimum-zone", "three-point"):
        card = page.locator(f"#flatness [data-ref={ref}]")
        expect(card).to_contain_text(unit)
        expect(card).to_contain_text("PASS")  # the simulated 3 m grid is flat to ~0.05 mm
    expect(page.locator("#verdict")).to_contain_text("PASS")
    expect(page.locator("#points-table tbody tr")).to_have_count(4)
    expect(page.locator("#points-table")).to_contain_text("measured")
    slope = "µm/m" if unit == "mm" else "mil/ft"
    expect(page.locator("#flatness")).to_contain_text(slope)
    shot(page, artifacts, f"{size}-5-results")

    # a tighter tolerance turns the verdict to FAIL
    page.fill("#results-tol", "0.00001" if unit == "mm" else "0.0000004")
    page.click("#results-apply")
    expect(page.locator("#verdict")).to_contain_text("FAIL")

    with page.expect_download() as dl:
        page.click("#export-csv")
    rows = list(csv.DictReader(io.StringIO(open(dl.value.path()).read())))
    assert len(rows) == 4 and all(r["state"] == "measured" for r in rows)

    page.emulate_media(media="print")
    shot(page, artifacts, f"{size}-6-printed-report")
    expect(page.locator("header.top")).to_be_hidden()
    page.emulate_media(media="screen")
    if unit == "mm":
        page.pdf(path=str(artifacts / "report.pdf"))

    page.click("nav [data-screen=traces]")
    expect(page.locator("#trace-point option")).to_have_count(4)
    expect(page.locator("#trace-metrics [data-metric=rise_s] b")).to_contain_text("ms")
    page.click("#cap-run")
    expect(page.locator("#cap-out [data-metric=overshoot_pct] b")).to_contain_text("%")
    with page.expect_download() as dl:
        page.click("#cap-export")
    assert open(dl.value.path()).readline().startswith("t_s,theta_rad")
    shot(page, artifacts, f"{size}-7-traces")
    assert page.js_errors == []


def test_operator_pauses_resumes_and_cancels_a_job(browser_page: Page, server, artifacts):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    setup_console(page, server, "mm")
    new_rect_job(page, 2, 3, "2000", "1")
    page.click("#start-job")
    expect(page.locator("#prompt")).to_be_visible()
    expect(page.locator("body")).to_have_attribute("data-awake", "on")  # a Screen Wake Lock is held
    expect(page.locator("#wake-note")).to_be_hidden()
    page.click("#pause")  # taken at the next checkpoint: right after the placement is confirmed
    page.click("#confirm")
    expect(page.locator("#job-state")).to_have_text("Paused")
    expect(page.locator("#resume")).to_be_enabled()
    shot(page, artifacts, "1280x800-8-paused")
    page.click("#resume")
    expect(page.locator("#progress-text")).to_contain_text("Point 2 of 6")
    expect(page.locator("#prompt")).to_be_visible()
    page.click("#cancel")
    expect(page.locator("#cancel")).to_have_text("Tap again to cancel")
    page.click("#cancel")
    expect(page.locator("#job-state")).to_have_text("Cancelled")
    expect(page.locator("#run-message")).to_contain_text("laser is off")
    expect(page.locator("#pause")).to_be_disabled()
    expect(page.locator("body")).to_have_attribute("data-awake", "off")  # released once the job ended
    assert page.js_errors == []


def test_wake_lock_fallback_note_where_unsupported(browser_page: Page, server):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    page.add_init_script("delete Navigator.prototype.wakeLock;")  # a browser without the Wake Lock API
    setup_console(page, server, "mm")
    new_rect_job(page, 1, 2, "2000", "1")
    page.click("#start-job")
    expect(page.locator("#prompt")).to_be_visible()
    expect(page.locator("#wake-note")).to_contain_text("cannot keep the screen on")
    page.click("#cancel")
    page.click("#cancel")
    expect(page.locator("#job-state")).to_have_text("Cancelled")
    expect(page.locator("#wake-note")).to_be_hidden()
    assert page.js_errors == []


def test_quality_gate_failures_are_shown_and_re_measured(browser_page: Page, server, artifacts):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    setup_console(page, server, "mm")
    page.click("nav [data-screen=new]")
    page.click("#templates [data-template=free]")
    page.fill("#job-form [name=free]", "0, 0, A\n3000, 0, B\n3000, 3000, C")
    expect(page.locator("#preview-count")).to_have_text("3 points")
    page.check("#job-form [name=unattended]")
    page.click("details summary")
    page.fill("#job-form [name=max_spread_mm]", "0.001")  # far below the PSD's noise: every point fails
    page.fill("#job-form [name=max_attempts]", "1")
    page.click("#start-job")
    expect(page.locator("#job-state")).to_have_text("Failed")  # no point measured: an honest "failed"
    expect(page.locator("#warnings")).to_contain_text("over the gate 0.001 mm")
    expect(page.locator("#progress-text")).to_have_text("0 of 3 points measured, 3 failed")
    expect(page.locator("#remeasure")).to_have_text("Re-measure 3 failed point(s)")
    shot(page, artifacts, "1280x800-9-quality-warnings")
    first = page.locator("#run-title").inner_text()
    page.click("#remeasure")
    expect(page.locator("#run-title")).not_to_have_text(first)
    expect(page.locator("#job-state")).to_have_text("Failed")  # the gate is still far below the noise
    assert page.js_errors == []
