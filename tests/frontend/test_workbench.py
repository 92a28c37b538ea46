"""The flatness workbench in a real browser (issue 14): tap points on the result screen to exclude
them and re-evaluate; an asset's flatness trend and the difference map of two of its jobs with a
disc of the simulated floor raised in between; copy the table for a spreadsheet; the PDF link.
Both tablet sizes; screenshots to test-artifacts/frontend/."""

from __future__ import annotations

import time

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.backend.poses import KNOWN_POSE

TIMEOUT_MS = 60_000
GRID = {"kind": "rectangular", "rows": 3, "columns": 3, "spacing_x_mm": 2000, "spacing_y_mm": 2000}
SIZES = [("landscape", "1280x800"), ("portrait", "800x1280")]


def api(server, method, path, **kw):
    r = httpx.request(method, f"{server.url}{path}", headers={"Authorization": f"Bearer {server.token}"}, **kw)
    assert r.status_code < 300, r.text
    return r.json()


def run_job(server, spec) -> int:
    job_id = api(server, "POST", "/api/v1/jobs", json=spec)["id"]
    for _ in range(3000):
        j = api(server, "GET", f"/api/v1/jobs/{job_id}")
        if j["state"] in ("completed", "failed", "cancelled"):
            assert j["state"] == "completed", j
            return job_id
        time.sleep(0.05)
    pytest.fail(f"job {job_id} did not finish")


def spec(**kw):
    """A job whose results the screens show; the rough-setup search is not their subject (KNOWN_POSE)."""
    return {"kind": "flatness_grid", "unattended": True, "tolerance_mm": 2.0, "transmitter_x_mm": -1500,
            "transmitter_y_mm": -1500, "operator": {"placement_error_mm": 2.0, "seed": 1}, **KNOWN_POSE, **kw}


@pytest.fixture(scope="module")
def labelled_job(server):
    pts = [{"x_mm": x, "y_mm": y, "label": lab} for (x, y), lab in
           zip([(0, 0), (3000, 0), (3000, 3000), (0, 3000), (1500, 1500)], ["A", "=SUM(A1)", "C", "D", "E"],
               strict=True)]
    return run_job(server, spec(grid={"kind": "free", "points": pts}))


@pytest.fixture(scope="module")
def asset_history(server):
    asset = api(server, "POST", "/api/v1/assets", json={"name": "Bed <i>3</i>", "description": "portal mill"})
    before = run_job(server, spec(grid=GRID, asset_id=asset["id"]))
    api(server, "POST", "/api/v1/sim/adjust", json={"x_mm": 2000, "y_mm": 2000, "radius_mm": 300, "delta_mm": 0.3})
    after = run_job(server, spec(grid=GRID, asset_id=asset["id"], operator={"placement_error_mm": 2.0, "seed": 2}))
    api(server, "POST", "/api/v1/sim/adjust", json={"x_mm": 2000, "y_mm": 2000, "radius_mm": 300, "delta_mm": -0.3})
    return asset, before, after


def open_console(page: Page, server, job_id: int) -> None:
    page.set_default_timeout(TIMEOUT_MS)
    page.add_init_script(f"localStorage.setItem('laseralign.units', 'mm');"
                         f"localStorage.setItem('laseralign.job', '{job_id}');")
    page.goto(server.login_url())  # the one-time login link opens the session
    expect(page.locator("#screen-run")).to_be_visible()


@pytest.mark.parametrize("browser_page, size", SIZES, indirect=["browser_page"], ids=[s for _, s in SIZES])
def test_tap_a_point_to_exclude_it_and_re_evaluate(browser_page: Page, server, artifacts, labelled_job, size):
    page = browser_page
    open_console(page, server, labelled_job)
    page.click("nav [data-screen=results]")
    row = page.locator("#points-table tbody tr[data-index='4']")
    expect(row).to_contain_text("E")
    row.tap()
    expect(row).to_have_class("excluded")
    expect(page.locator("#eval-count")).to_have_text("1 point(s) marked to exclude")
    page.select_option("#eval-reference", "least-squares")
    page.click("#eval-run")
    note = page.locator("#eval-note")
    expect(note).to_contain_text("Excluded: E")
    expect(note).to_contain_text("The job's own result is unchanged")
    evs = api(server, "GET", f"/api/v1/jobs/{labelled_job}/evaluations")["data"]
    ev = evs[-1]
    assert ev["exclude"] == [4] and ev["reference"] == "least-squares"
    expect(page.locator("#verdict")).to_contain_text("(least squares)")
    expect(page.locator("#flatness [data-ref=least-squares] .value")).to_have_text(f"{ev['flatness_mm']:.3f} mm")
    href = page.locator("#report-pdf").get_attribute("href")
    assert href == f"/api/v1/jobs/{labelled_job}/report.pdf?evaluation={ev['evaluation_id']}"
    page.screenshot(path=str(artifacts / f"{size}-10-results-exclusion.png"), full_page=True)
    # tapping the excluded point again takes it back; the original result is one tap away
    row.tap()
    expect(row).not_to_have_class("excluded")
    page.click("#eval-original")
    expect(note).to_be_hidden()
    assert page.js_errors == []


def test_copy_table_gives_spreadsheet_text_with_formulas_neutralised(browser_page: Page, server, labelled_job):
    page = browser_page
    page.context.grant_permissions(["clipboard-read", "clipboard-write"], origin=server.url)
    open_console(page, server, labelled_job)
    page.click("nav [data-screen=results]")
    expect(page.locator("#points-table tbody tr")).to_have_count(5)
    page.click("#copy-table")
    expect(page.locator("#toast")).to_contain_text("Table copied")
    text = page.evaluate("() => navigator.clipboard.readText()")
    rows = [r.split("\t") for r in text.strip().split("\n")]
    assert rows[0][:3] == ["Point", "x (mm)", "y (mm)"] and len(rows) == 6
    assert rows[2][0] == "'=SUM(A1)"  # a label that would be a formula stays text
    assert rows[2][1] == "3000" and rows[1][4].startswith(("+", "-", "0"))  # numbers stay numbers


@pytest.mark.parametrize("browser_page, size", SIZES, indirect=["browser_page"], ids=[s for _, s in SIZES])
def test_asset_trend_and_difference_map(browser_page: Page, server, artifacts, asset_history, size):
    asset, before, after = asset_history
    page = browser_page
    open_console(page, server, after)
    page.click("nav [data-screen=assets]")
    page.select_option("#asset-pick", str(asset["id"]))
    expect(page.locator("#asset-title")).to_have_text("Bed <i>3</i>")  # the name is text
    expect(page.locator("#asset-jobs tbody tr")).to_have_count(2)
    page.select_option("#compare-from", str(before))
    page.select_option("#compare-to", str(after))
    page.select_option("#compare-align", "none")
    page.click("#asset-compare")
    expect(page.locator("#compare-summary")).to_contain_text("9 points matched by label, align none")
    cmp = api(server, "GET", f"/api/v1/assets/{asset['id']}/compare",
              params={"from_job": before, "to_job": after, "align": "none"})
    centre = next(p for p in cmp["points"] if p["label"] == "R2C2")
    assert centre["difference_mm"] == pytest.approx(0.3, abs=0.03)
    row = page.locator("#compare-table tbody tr", has_text="R2C2")
    expect(row.locator("td").nth(3)).to_have_text(f"{centre['difference_mm']:+.3f} mm")
    # the map and the trend are drawn: canvases with non-blank pixels
    for canvas in ("#compare-map", "#asset-trend"):
        inked = page.evaluate("""(sel) => { const c = document.querySelector(sel);
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }""", canvas)
        assert inked > 1000, canvas
    page.screenshot(path=str(artifacts / f"{size}-11-asset-compare.png"), full_page=True)
    assert page.js_errors == []


def test_new_job_form_names_the_asset_and_operator(browser_page: Page, server, asset_history):
    asset, _, after = asset_history
    page = browser_page
    open_console(page, server, after)
    page.click("nav [data-screen=new]")
    page.select_option("#job-form [name=asset_id]", str(asset["id"]))
    page.fill("#job-form [name=operator_name]", "A. Fitter")
    spec = page.evaluate("() => import('/ui/app.js').then((m) => m.jobSpec({kind: 'free', points: []}))")
    assert spec["asset_id"] == asset["id"] and spec["operator_name"] == "A. Fitter"


@pytest.mark.parametrize("browser_page, size", SIZES, indirect=["browser_page"], ids=[s for _, s in SIZES])
def test_union_jack_and_obstacle_templates_preview_their_points(browser_page: Page, server, artifacts, size):
    page = browser_page
    open_console(page, server, 1)
    page.click("nav [data-screen=new]")
    page.click("#templates [data-template=rectangular]")
    page.fill("#job-form [name=rows]", "3")
    page.fill("#job-form [name=columns]", "3")
    page.fill("#job-form [name=cells_off]", "R2C2, r3c1")
    expect(page.locator("#preview-count")).to_have_text("7 points")
    page.click("#templates [data-template=union_jack]")
    page.fill("#job-form [name=uj_segments]", "4")
    expect(page.locator("#preview-count")).to_have_text("25 points")
    page.screenshot(path=str(artifacts / f"{size}-12-union-jack-preview.png"), full_page=True)
    page.fill("#job-form [name=uj_segments]", "3")
    expect(page.locator("#preview-count")).to_contain_text("multiple of 2")
    expect(page.locator("#start-job")).to_be_disabled()
    assert page.js_errors == []
