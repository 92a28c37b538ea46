"""Untrusted text stays text (issue 14, item 6), in a real browser: a point labelled with markup
that would run script renders inert and visible in the results table, the quality-gate box and the
trace picker; the console runs under its Content-Security-Policy without a single violation, and the
policy itself blocks an inline handler even if markup got into the page."""

from __future__ import annotations

import time

import httpx
import pytest
from playwright.sync_api import Page, expect

TIMEOUT_MS = 60_000
EVIL = "<img src=x onerror=window.__xss=1>"
EVIL_B = "<b onmouseover=window.__xss=2>B</b>"


def run_job(server, spec: dict, expect_state: str = "completed") -> int:
    h = {"Authorization": f"Bearer {server.token}"}
    r = httpx.post(f"{server.url}/api/v1/jobs", json=spec, headers=h)
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    for _ in range(3000):
        j = httpx.get(f"{server.url}/api/v1/jobs/{job_id}").json()
        if j["state"] in ("completed", "incomplete", "failed", "cancelled"):
            assert j["state"] == expect_state, j
            return job_id
        time.sleep(0.05)
    pytest.fail(f"job {job_id} did not finish")


def free_job(labels, **extra) -> dict:
    pts = [{"x_mm": x, "y_mm": y, "label": lab} for (x, y), lab in zip([(0, 0), (3000, 0), (3000, 3000)], labels,
                                                                      strict=True)]
    return {"kind": "flatness_grid", "unattended": True, "drift_check": False, "transmitter_x_mm": -1500,
            "transmitter_y_mm": -1500, "grid": {"kind": "free", "points": pts}, **extra}


def open_console(page: Page, server, job_id: int) -> None:
    page.add_init_script("window.__csp = []; document.addEventListener('securitypolicyviolation', "
                         "(e) => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI));"
                         f"localStorage.setItem('laseralign.units', 'mm');"
                         f"localStorage.setItem('laseralign.job', '{job_id}');")
    page.goto(server.login_url())  # the one-time login link opens the session
    expect(page.locator("#screen-run")).to_be_visible()  # the console has started (it opens the stored job)


def test_markup_in_labels_renders_as_visible_inert_text(browser_page: Page, server, artifacts):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    job_id = run_job(server, free_job([EVIL, EVIL_B, "C"]))
    open_console(page, server, job_id)
    page.click("nav [data-screen=results]")
    table = page.locator("#points-table")
    expect(table.locator("tbody tr").first.locator("td").first).to_have_text(EVIL)
    expect(table).to_contain_text(EVIL_B)
    assert table.locator("img").count() == 0 and table.locator("tbody b").count() == 0
    page.locator("#points-table tbody tr").nth(1).hover()
    page.screenshot(path=str(artifacts / "1280x800-untrusted-labels-results.png"), full_page=True)
    page.click("nav [data-screen=traces]")
    expect(page.locator("#trace-point option").first).to_have_text(f"{EVIL} (measured)")
    assert page.evaluate("() => window.__xss") is None
    assert page.evaluate("() => window.__csp") == []
    assert page.js_errors == []


def test_failed_points_with_markup_labels_stay_text_in_the_quality_gate(browser_page: Page, server, artifacts):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    job_id = run_job(server, free_job([EVIL, EVIL_B, "C"], quality={"max_spread_mm": 0.001, "max_attempts": 1}),
                     expect_state="failed")  # every point fails the gate: an honest "failed"
    open_console(page, server, job_id)
    page.click("nav [data-screen=run]")
    box = page.locator("#warnings")
    expect(box).to_contain_text(f"{EVIL} failed after 1 attempt(s)")
    expect(box.locator("li").nth(1).locator("b")).to_have_text(EVIL_B)
    assert box.locator("img").count() == 0
    page.screenshot(path=str(artifacts / "1280x800-untrusted-labels-quality-gate.png"), full_page=True)
    assert page.evaluate("() => window.__xss") is None
    assert page.evaluate("() => window.__csp") == []


def test_the_console_policy_blocks_inline_handlers_even_if_markup_got_in(browser_page: Page, server):
    page = browser_page
    page.set_default_timeout(TIMEOUT_MS)
    open_console(page, server, 1)
    expect(page.locator("#nav")).to_be_visible()
    page.evaluate("""() => { const d = document.createElement('div'); d.id = 'planted';
        d.innerHTML = '<img src="data:," onload="window.__xss=3" onerror="window.__xss=3">';
        document.body.append(d); }""")
    page.wait_for_function("() => window.__csp.length > 0")  # a function: a string predicate needs eval
    assert page.evaluate("() => window.__xss") is None
    assert any(v.startswith("script-src-attr") and "inline" in v for v in page.evaluate("() => window.__csp"))
