"""The job report PDF (issue 14, item 4): rendered by the server, read back with pypdf: the text has
every section and the asset, labels and operator as text; the deviation map is an image in it."""

import io
import time

import pytest
from fastapi.testclient import TestClient
from pypdf import PdfReader

from backend.app import create_app
from backend.settings import Settings

ASSET = "Bed <b>7</b> & plate"
LABELS = ["<img src=x onerror=alert(1)>", "B", "C", "D", "E"]


def pdf_text(data: bytes) -> tuple[str, PdfReader]:
    reader = PdfReader(io.BytesIO(data))
    return "\n".join(p.extract_text() for p in reader.pages), reader


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    db = tmp_path_factory.mktemp("pdf") / "pdf.sqlite"
    settings = Settings(db_url=f"sqlite:///{db}", sim_realtime=False)
    with TestClient(create_app(settings)) as c:
        c.headers["Authorization"] = f"Bearer {c.app.state.service.repo.create_token('test')}"
        asset = c.post("/api/v1/assets", json={"name": ASSET, "description": "granite"}).json()
        pts = [{"x_mm": x, "y_mm": y, "label": lab} for (x, y), lab in
               zip([(0, 0), (3000, 0), (3000, 3000), (0, 3000), (1500, 1500)], LABELS, strict=True)]
        spec = {"kind": "flatness_grid", "unattended": True, "tolerance_mm": 0.8, "asset_id": asset["id"],
                "operator_name": "A. Fitter", "grid": {"kind": "free", "points": pts},
                "transmitter_x_mm": settings.sim_tx_x_mm, "transmitter_y_mm": settings.sim_tx_y_mm}
        job_id = c.post("/api/v1/jobs", json=spec).json()["id"]
        for _ in range(6000):
            if c.get(f"/api/v1/jobs/{job_id}").json()["state"] in ("completed", "failed"):
                break
            time.sleep(0.05)
        assert c.get(f"/api/v1/jobs/{job_id}").json()["state"] == "completed"
        ev = c.post(f"/api/v1/jobs/{job_id}/evaluate", json={"exclude": [4], "reference": "least-squares"}).json()
        yield c, job_id, ev


def test_report_has_every_section_and_the_figures(job):
    c, job_id, ev = job
    r = c.get(f"/api/v1/jobs/{job_id}/report.pdf")
    assert r.status_code == 200 and r.headers["content-type"] == "application/pdf"
    assert r.content.startswith(b"%PDF")
    text, reader = pdf_text(r.content)
    flat = " ".join(text.split())
    for words in ("Flatness report - job", "Asset", ASSET, "granite", "Operator", "A. Fitter",
                  "Instrument and settings",
                  "Quality gate", "Pattern", "free list of 5 points", "Method", "Reference", "minimum zone",
                  "Tolerance", "0.800 mm", "Verdict", "expanded uncertainty", "(k = 2)", "Deviation map",
                  "Points", "Exclusions and evaluations", "Drift", "Laser drift"):
        assert words in flat, words
    res = c.get(f"/api/v1/jobs/{job_id}/results").json()["references"]["minimum-zone"]
    assert f"{res['flatness_mm']:.4f} mm (minimum zone)" in flat
    assert f"U = {res['expanded_uncertainty_mm']:.4f} mm" in flat
    assert LABELS[0] in flat  # the label is text in the table
    assert f"{ev['evaluation_id']} " in flat and "least squares" in flat  # the evaluation is listed
    images = [img for page in reader.pages for img in page.images]
    assert images, "the deviation map is missing"
    assert max(img.image.size[0] for img in images) >= 600  # the matplotlib figure, not an icon


def test_report_of_an_evaluation_shows_its_exclusions(job):
    c, job_id, ev = job
    r = c.get(f"/api/v1/jobs/{job_id}/report.pdf", params={"evaluation": ev["evaluation_id"]})
    flat = " ".join(pdf_text(r.content)[0].split())
    assert f"evaluation {ev['evaluation_id']} (re-evaluated from the stored readings)" in flat
    assert f"{ev['flatness_mm']:.4f} mm (least squares)" in flat
    assert "Excluded E" in flat and "measured (excluded)" in flat


def test_report_errors(job):
    c, job_id, _ = job
    assert c.get("/api/v1/jobs/999/report.pdf").status_code == 404
    assert c.get(f"/api/v1/jobs/{job_id}/report.pdf", params={"evaluation": 999}).status_code == 404
    assert c.get(f"/api/v1/jobs/{job_id}/report.pdf", params={"reference": "best"}).status_code == 422
