"""The console's live levelling screen (issue 13, item 6) in a real browser (Debian's chromium via
Playwright) against the served simulator with four detectors (lockstep sim): four tiles, a foot
lowered with POST /sim/adjust changes that tile's shim within a few cycles, the tiles show what
GET /jobs/{id}/live says, nothing overflows at 1280x800 and 800x1280, touch targets >= 44 px,
Stop records the feet; the soft-foot check's guided prompts; the polling fallback without the stream."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, expect

from tests.frontend.conftest import ServerThread, free_port

TIMEOUT_MS = 60_000  # generous upper bounds only: nothing here asserts on timing
FEET = [("A", 0, 0), ("B", 2000, 0), ("C", 2000, 1200), ("D", 0, 1200)]  # the screen's default feet
MM_PER_IN = 25.4
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    from backend.app import create_app
    from backend.settings import Settings

    db = tmp_path_factory.mktemp("live-ui") / "live.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False, viser_port=free_port(), sim_detectors=4)
    with ServerThread(create_app(settings), free_port()) as srv:
        srv.token = srv.app.state.service.repo.create_token("live-browser-tests", "admin")
        srv.login_url = lambda: f"{srv.url}/?login={srv.app.state.auth.new_login_link()}"
        srv.http = httpx.Client(base_url=srv.url, headers={"Authorization": f"Bearer {srv.token}"}, timeout=30)
        yield srv
        for j in srv.http.get("/api/v1/jobs", params={"limit": 500}).json()["data"]:  # nothing left running
            if j["state"] not in ("completed", "incomplete", "failed", "cancelled"):
                srv.http.post(f"/api/v1/jobs/{j['id']}/cancel")
        srv.http.close()


def live_of(srv, job_id: int) -> dict:
    r = srv.http.get(f"/api/v1/jobs/{job_id}/live")
    assert r.status_code == 200, r.text
    return r.json()


def adjust(srv, job_id: int, label: str, delta_mm: float) -> None:
    """POST /api/v1/sim/adjust, the foot form: a jack screw turned on the simulated machine."""
    r = srv.http.post("/api/v1/sim/adjust", json={"job_id": job_id, "label": label, "delta_mm": delta_mm})
    assert r.status_code == 200, r.text


def follow_foot(page: Page, srv, job_id: int, label: str, delta_mm: float, shown_ok, unit: str) -> int:
    """Move a foot (POST /sim/adjust) and wait until its tile's shim satisfies ``shown_ok`` (mm); the
    number of complete cycles between the adjustment and the document that tile shows."""
    cycles_before = live_of(srv, job_id)["cycles"]
    adjust(srv, job_id, label, delta_mm)
    for _ in range(600):
        shown = page.evaluate("""(label) => [document.querySelector(`#live-tiles .tile[data-label=${label}]
            [data-field=shim]`).textContent, document.querySelector('#live-summary').textContent]""", label)
        shim_mm = float(shown[0].split()[0]) * (MM_PER_IN if unit == "in" else 1.0)
        if shown_ok(shim_mm):
            return int(re.search(r"(\d+) cycles?\b", shown[1]).group(1)) - cycles_before
        time.sleep(0.05)
    pytest.fail(f"tile {label} never showed the moved foot: {shown}")


def fmt(mm: float | None, unit: str, signed: bool = False) -> str:
    """What the console prints for a height (api.js units.height)."""
    if mm is None:
        return "—"
    v = mm / MM_PER_IN if unit == "in" else mm
    s = f"{v:.5f}" if unit == "in" else f"{v:.3f}"
    if float(s) == 0:  # no sign on what rounds to zero
        return f"{abs(float(s)):.{len(s.split('.')[1])}f} {unit}"
    return f"{'+' if signed and v > 0 else ''}{s} {unit}"


def tile_values(page: Page) -> dict:
    return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('#live-tiles .tile')].map((t) =>
        [t.dataset.label, { shim: t.querySelector('[data-field=shim]').textContent,
          deviation: t.querySelector('[data-field=deviation]').textContent, verdict: t.dataset.verdict }]))""")


def expected_tiles(doc: dict, unit: str) -> dict:
    def verdict(f):
        if f["state"] == "lost":
            return "lost"
        if f["deviation_mm"] is None or f["in_tolerance"] is None:
            return "waiting"
        if f["in_tolerance"]:
            return "ok"
        return "up" if f["deviation_mm"] < 0 or (f["shim_mm"] or 0) > 0 else "down"
    return {f["label"]: {"shim": fmt(f["shim_mm"], unit), "deviation": fmt(f["deviation_mm"], unit, True),
                         "verdict": verdict(f)} for f in doc["feet"]}


def tiles_match_api(page: Page, srv, job_id: int, unit: str, tries: int = 200) -> dict:
    """The tiles equal GET /jobs/{id}/live, exactly as printed, once the job has ended (read again until
    the last document has landed); while it runs every foot update changes the last digits, so the
    tiles must agree with the route within 0.02 mm and the same verdict."""
    for _ in range(tries):
        doc = live_of(srv, job_id)
        shown, want = tile_values(page), expected_tiles(doc, unit)
        if doc["state"] in ("completed", "incomplete", "failed", "cancelled"):
            if shown == want:
                return doc
        elif shown.keys() == want.keys() and all(
                shown[k]["verdict"] == want[k]["verdict"] and all(
                    abs(float(shown[k][q].split()[0]) - float(want[k][q].split()[0])) * (MM_PER_IN if unit == "in"
                                                                                        else 1) <= 0.02
                    for q in ("shim", "deviation")) for k in want):
            return doc
        time.sleep(0.1)
    pytest.fail(f"tiles {shown} never matched GET /live {want}")


def assert_fits(page: Page) -> None:
    """Nothing wider than the viewport; every visible button and input a touch target (>= 44 px)."""
    over = page.evaluate("""() => { const w = window.innerWidth;
        const wide = [...document.querySelectorAll('#screen-live *')].filter((e) => e.getClientRects().length
          && e.getBoundingClientRect().right > w + 0.5).map((e) => e.id || e.className || e.tagName);
        return { scroll: document.documentElement.scrollWidth, w, wide: wide.slice(0, 5) }; }""")
    assert over["scroll"] <= over["w"] and not over["wide"], over
    small = page.evaluate("""() => [...document.querySelectorAll(['button', 'input', 'select', 'textarea']
        .map((t) => `#screen-live ${t}`).join(','))].filter((e) => e.getClientRects().length).map((e) => {
          // a checkbox is tapped through its label (the whole row)
          const r = (e.type === 'checkbox' ? e.closest('label') : e).getBoundingClientRect();
          return [e.id || e.name || e.textContent.trim(), r.width, r.height]; })
        .filter(([, w, h]) => w < 44 || h < 44)""")
    assert small == [], small


def open_console(page: Page, srv, unit: str) -> None:
    page.add_init_script(f"localStorage.setItem('laseralign.units', '{unit}');")
    page.goto(srv.login_url())
    expect(page.locator("#screen-device")).to_be_visible()


@pytest.mark.parametrize("browser_page, unit", [("landscape", "mm"), ("portrait", "in")],
                         indirect=["browser_page"], ids=["1280x800-mm", "800x1280-inch"])
def test_fitter_levels_four_feet_live(browser_page: Page, live_server, artifacts, unit, tmp_path):
    page, srv = browser_page, live_server
    size = "1280x800" if unit == "mm" else "800x1280"
    page.set_default_timeout(TIMEOUT_MS)
    live_frames = []
    page.on("websocket", lambda ws: ws.on("framereceived", lambda f: live_frames.append(1)
                                          if '"type": "live"' in str(f) or '"type":"live"' in str(f) else None))
    open_console(page, srv, unit)
    # the device card lists each of the four detectors
    expect(page.locator("#device-list .detector")).to_have_count(4)
    expect(page.locator("#device-list")).to_contain_text("4 detectors")

    page.click("nav [data-screen=live]")
    expect(page.locator("#live-setup-count")).to_have_text("4 feet")
    if unit == "in":  # the feet from a feet CSV (laseralign shims' FEET.csv; height_mm is not needed)
        csv = tmp_path / "feet.csv"
        csv.write_text("x_mm,y_mm,height_mm,label\n" + "".join(f"{x},{y},0,{lab}\n" for lab, x, y in FEET))
        page.fill("#live-form [name=feet]", "1, 2, X\n3, 4, Y\n5, 6, Z")
        expect(page.locator("#live-setup-count")).to_have_text("3 feet")
        page.set_input_files("#live-form [name=feet_csv]", str(csv))
        expect(page.locator("#live-form [name=feet]")).to_have_value("0, 0, A\n78.7402, 0, B\n78.7402, 47.2441, C\n"
                                                                     "0, 47.2441, D")
        page.fill("#live-form [name=tolerance]", "0.002")
    else:
        page.fill("#live-form [name=tolerance]", "0.05")
    expect(page.locator("#live-setup-plan svg g.foot")).to_have_count(4)
    assert_fits(page)
    page.screenshot(path=str(artifacts / f"{size}-live-1-setup.png"), full_page=True)
    page.click("#live-start")

    expect(page.locator("#live-tiles .tile")).to_have_count(4)
    expect(page.locator("#live-plan svg g.foot")).to_have_count(4)
    expect(page.locator("#live-plan svg g.transmitter")).to_have_count(1)
    # every foot read: no tile waiting any more
    page.wait_for_function("() => [...document.querySelectorAll('#live-tiles .tile')].every((t) =>"
                           " t.dataset.verdict !== 'waiting')")
    job_id = int(page.locator("#live-title").inner_text().split("job ")[1].split()[0])
    doc = tiles_match_api(page, srv, job_id, unit)
    assert doc["reference"] == "minimum-shim" and len(doc["feet"]) == 4
    for f in doc["feet"]:  # green inside the tolerance, and said in words and an icon too
        t = page.locator(f"#live-tiles .tile[data-label={f['label']}]")
        if f["in_tolerance"]:
            expect(t.locator(".verdict-text")).to_have_text("in tolerance")
            expect(t.locator(".arrow")).to_have_text("✓")
        else:
            expect(t.locator(".arrow")).to_have_text({"up": "▲", "down": "▼"}[expected_tiles(doc, unit)[f["label"]]
                                                                              ["verdict"]])
        expect(t.locator("[data-field=age]")).to_contain_text("ago")
    assert_fits(page)
    page.screenshot(path=str(artifacts / f"{size}-live-2-tiles.png"), full_page=True)

    # the foot that needs the most shim sinks 0.4 mm (a jack screw turned down): as it stands below the
    # reference plane the plane stays, so its shim grows by 0.4 mm within a few cycles ...
    x = max(doc["feet"], key=lambda f: f["shim_mm"])
    assert x["shim_mm"] > 0.01, doc  # the simulated floor under the feet is not flat
    grown = follow_foot(page, srv, job_id, x["label"], -0.4, lambda shim_mm: shim_mm > x["shim_mm"] + 0.3, unit)
    doc = tiles_match_api(page, srv, job_id, unit)
    after = next(f for f in doc["feet"] if f["label"] == x["label"])
    assert 0.35 < after["shim_mm"] - x["shim_mm"] < 0.45, (x, after)
    assert page.locator(f"#live-tiles .tile[data-label={x['label']}]").get_attribute("data-verdict") == "up"
    assert grown <= 3, f"the tile followed the foot after {grown} cycles"
    # ... and the fitter adds the shim the tile asks for: the foot turns green (in tolerance)
    raised = follow_foot(page, srv, job_id, x["label"], after["shim_mm"], lambda shim_mm: shim_mm < 0.05, unit)
    expect(page.locator(f"#live-tiles .tile[data-label={x['label']}] .verdict-text")).to_have_text("in tolerance")
    assert raised <= 3, f"the tile followed the foot after {raised} cycles"
    doc = tiles_match_api(page, srv, job_id, unit)

    # the other unit, on the screen itself
    other = "mm" if unit == "in" else "in"
    page.click(f"#live-units [data-units={other}]")
    tiles_match_api(page, srv, job_id, other)
    page.click(f"#live-units [data-units={unit}]")
    assert_fits(page)
    page.screenshot(path=str(artifacts / f"{size}-live-3-foot-lowered.png"), full_page=True)

    # Stop (tap twice) records the feet as a measurement; the tiles keep the final state
    page.click("#live-stop")
    expect(page.locator("#live-stop")).to_have_text("Tap again to stop and record")
    page.click("#live-stop")
    expect(page.locator("#live-state")).to_have_text("completed")
    expect(page.locator("#live-results")).to_be_visible()
    final = tiles_match_api(page, srv, job_id, unit)
    points = srv.http.get(f"/api/v1/jobs/{job_id}/points").json()
    assert sorted(p["label"] for p in points) == ["A", "B", "C", "D"]
    assert all(p["state"] == "measured" for p in points)
    assert final["state"] == "completed"
    assert live_frames, "the stream pushed no live documents"
    if unit == "mm":  # the shims shown are the ones `laseralign shims` gives for the recorded heights
        feet_csv = tmp_path / "final.csv"
        feet_csv.write_text("x_mm,y_mm,height_mm,label\n" + "".join(
            f"{f['x_mm']},{f['y_mm']},{f['height_mm']!r},{f['label']}\n" for f in final["feet"]))
        out = subprocess.run([sys.executable, "-m", "backend.cli", "shims", str(feet_csv), "--json"], cwd=ROOT,
                             capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert out.returncode == 0, out.stderr
        cli = json.loads(out.stdout)
        shown = tile_values(page)
        assert [shown[lab]["shim"] for lab in cli["labels"]] == [fmt(v, "mm") for v in cli["shims_mm"]], (cli, shown)
    page.screenshot(path=str(artifacts / f"{size}-live-4-stopped.png"), full_page=True)
    assert page.js_errors == []


def test_soft_foot_check_is_guided_with_confirm(browser_page: Page, live_server, artifacts):
    page, srv = browser_page, live_server
    page.set_default_timeout(TIMEOUT_MS)
    open_console(page, srv, "mm")
    page.click("nav [data-screen=live]")
    page.uncheck("#live-form [name=unattended]")  # the fitter places each detector and confirms
    page.click("#live-start")
    for lab, *_ in FEET:  # one placement prompt per foot, on the Level screen
        expect(page.locator("#live-soft-text")).to_contain_text(f"foot {lab}")
        expect(page.locator("#live-soft-confirm")).to_be_enabled()
        page.click("#live-soft-confirm")
    page.wait_for_function("() => [...document.querySelectorAll('#live-tiles .tile')].every((t) =>"
                           " t.dataset.verdict !== 'waiting')")
    job_id = int(page.locator("#live-title").inner_text().split("job ")[1].split()[0])
    page.click("#live-softfoot")
    page.click("#live-soft-feet [data-label=B]")
    expect(page.locator("#live-soft-text")).to_contain_text("loosen")
    expect(page.locator("#live-soft-confirm")).to_be_enabled()
    page.screenshot(path=str(artifacts / "1280x800-live-5-soft-foot.png"), full_page=True)
    # on the simulator, raising the foot while its bolt is loose stands in for the soft foot
    adjust(srv, job_id, "B", 0.3)
    page.click("#live-soft-confirm")
    expect(page.locator("#live-soft-text")).to_contain_text("tighten")
    adjust(srv, job_id, "B", -0.3)
    expect(page.locator("#live-soft-confirm")).to_be_enabled()
    page.click("#live-soft-confirm")
    soft = page.locator("#live-tiles .tile[data-label=B] [data-field=soft-foot]")
    expect(soft).to_contain_text("soft foot")
    doc = live_of(srv, job_id)
    b = next(f for f in doc["feet"] if f["label"] == "B")
    assert b["soft_foot_mm"] is not None and abs(b["soft_foot_mm"] - 0.3) < 0.1, b
    expect(soft).to_have_text(f"soft foot {fmt(b['soft_foot_mm'], 'mm', True)}")
    page.click("#live-stop")
    page.click("#live-stop")
    expect(page.locator("#live-state")).to_have_text("completed")
    assert page.js_errors == []


def test_without_the_stream_the_screen_polls_and_marks_stale_values(browser_page: Page, live_server, artifacts):
    page, srv = browser_page, live_server
    page.set_default_timeout(TIMEOUT_MS)
    page.route_web_socket("**/api/v1/stream", lambda ws: ws.close())  # no stream documents at all
    spec = {"kind": "live", "unattended": True, "tolerance_mm": 0.05, "transmitter_x_mm": -1500,
            "transmitter_y_mm": -1500, "feet": [{"label": lab, "x_mm": x, "y_mm": y} for lab, x, y in FEET]}
    r = srv.http.post("/api/v1/jobs", json=spec)
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    page.add_init_script(f"localStorage.setItem('laseralign.job', '{job_id}');")
    open_console_at_job(page, srv)
    expect(page.locator("#screen-live")).to_be_visible()  # a live job opens on the Level screen
    page.wait_for_function("() => [...document.querySelectorAll('#live-tiles .tile')].every((t) =>"
                           " t.dataset.verdict !== 'waiting')")
    first = live_of(srv, job_id)["cycles"]
    page.wait_for_function("n => Number((document.querySelector('#live-summary').textContent"
                           ".match(/(\\d+) cycles?\\b/) || [0, 0])[1]) > n", arg=first)
    expect(page.locator("#live-tiles .tile[data-stale=yes]")).to_have_count(0)
    # the tablet loses the service altogether: the values age on screen and are marked stale
    page.route("**/api/v1/**", lambda route: route.abort())
    # every tile that shows a value is marked stale (a foot the last document had no value for says so)
    page.wait_for_function("() => { const t = [...document.querySelectorAll('#live-tiles .tile')]"
                           ".filter((e) => e.dataset.verdict !== 'waiting'); return t.length >= 3"
                           " && t.every((e) => e.dataset.stale === 'yes'); }")
    expect(page.locator("#live-tiles .tile[data-stale=yes] [data-field=age]").first).to_contain_text("⚠ stale")
    expect(page.locator("#live-quiet")).to_contain_text("No update from the service")
    page.screenshot(path=str(artifacts / "1280x800-live-6-stale.png"), full_page=True)
    page.unroute("**/api/v1/**")
    expect(page.locator("#live-quiet")).to_be_hidden()
    expect(page.locator("#live-tiles .tile[data-stale=yes]")).to_have_count(0)
    srv.http.post(f"/api/v1/jobs/{job_id}/stop")
    expect(page.locator("#live-state")).to_have_text("completed")
    tiles_match_api(page, srv, job_id, "mm")
    assert page.js_errors == []


def open_console_at_job(page: Page, srv) -> None:
    page.add_init_script("localStorage.setItem('laseralign.units', 'mm');")
    page.goto(srv.login_url())
