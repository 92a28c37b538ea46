"""The job's flatness report as a PDF (reportlab platypus): asset, date, operator, instrument and its
settings, pattern, method, reference, tolerance, verdict, flatness with its expanded uncertainty, the
deviation map with its colour scale, the point table, exclusions and evaluations, drift.

Every string from a client (asset name, labels, operator) goes in as text: Paragraph markup is
escaped, table cells are plain strings."""

from __future__ import annotations

import io
from xml.sax.saxutils import escape

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.platypus import Image, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

from backend.reports.figure import deviation_map_png

REF_NAMES = {"least-squares": "least squares", "minimum-zone": "minimum zone", "three-point": "three point"}
GRID = TableStyle([("FONT", (0, 0), (-1, -1), "Helvetica", 8), ("FONT", (0, 0), (-1, 0), "Helvetica-Bold", 8),
                   ("GRID", (0, 0), (-1, -1), 0.25, colors.grey), ("VALIGN", (0, 0), (-1, -1), "TOP"),
                   ("BACKGROUND", (0, 0), (-1, 0), colors.Color(0.92, 0.94, 0.97))])
KV = TableStyle([("FONT", (0, 0), (-1, -1), "Helvetica", 9), ("FONT", (0, 0), (0, -1), "Helvetica-Bold", 9),
                 ("VALIGN", (0, 0), (-1, -1), "TOP"), ("BOTTOMPADDING", (0, 0), (-1, -1), 1)])


def _mm(v, digits: int = 4, signed: bool = False) -> str:
    if v is None:
        return "-"
    return f"{v:+.{digits}f} mm" if signed else f"{v:.{digits}f} mm"


def pattern_text(spec) -> str:
    g = spec.grid
    if g is None:
        return f"single point ({spec.point.x_mm:.0f}, {spec.point.y_mm:.0f}) mm" if spec.point else "-"
    d = g.model_dump()
    kind = d.pop("kind")
    if kind == "free":
        return f"free list of {len(d['points'])} points"
    if kind == "union_jack":
        return (f"Union Jack (eight lines, ASME B89.3.7): {d['length_x_mm']:.0f} x {d['width_y_mm']:.0f} mm, "
                f"{d['segments']} steps per line")
    return f"{kind}: " + ", ".join(f"{k} {v}" for k, v in d.items() if not isinstance(v, list | dict)) + (
        f", radii_mm {d['radii_mm']}" if "radii_mm" in d else "") + (
        f", {len(d['cells_off'])} cells off (obstacles)" if d.get("cells_off") else "")


def _kv(rows) -> Table:
    style = getSampleStyleSheet()["BodyText"]
    style.fontSize, style.leading = 9, 11
    t = Table([[k, Paragraph(escape(str(v)), style)] for k, v in rows], colWidths=[45 * mm, 125 * mm])
    t.setStyle(KV)
    return t


def job_report_pdf(d: dict) -> bytes:
    """``d``: job (JobPublic), asset (dict or None), points (PointPublic), result (the evaluation or
    the job's result document), reference, evaluation_id (or None), evaluations (list), instrument
    (dict of the service's device settings), generated_at."""
    ss = getSampleStyleSheet()
    h1, h2, body = ss["Title"], ss["Heading2"], ss["BodyText"]
    job, spec, res = d["job"], d["job"].spec, d["result"]
    ref = d["reference"]
    chosen = res.get("references", {}).get(ref)
    story = [Paragraph(escape(f"Flatness report - job {job.id}"), h1)]
    asset = d.get("asset")
    story.append(_kv([
        ("Asset", f"{asset['name']} (asset {asset['id']})" if asset else "-"),
        ("Asset description", asset["description"] if asset and asset["description"] else "-"),
        ("Date", f"measured {job.created_at} - {job.updated_at} (UTC); report {d['generated_at']}"),
        ("Operator", spec.operator_name or "-"),
        ("Job state", job.state),
    ]))
    story += [Paragraph("Instrument and settings", h2), _kv([
        ("Instrument", f"laser transmitter and PSD detector, device '{job.device}' ({d['instrument']['device']})"),
        ("Transmitter", f"at ({spec.transmitter_x_mm:.0f}, {spec.transmitter_y_mm:.0f}) mm, heading "
         + ("unknown" if spec.transmitter_heading_rad is None else f"{spec.transmitter_heading_rad:.4f} rad")),
        ("Quality gate", f"spread <= {spec.quality.max_spread_mm} mm, centring residual <= "
         f"{spec.quality.max_centring_residual_mm} mm, reading window {spec.quality.window_s} s, "
         f"at most {spec.quality.max_attempts} attempts"),
        ("Drift check", ("revisit of the first point at the end" if spec.drift_check else "off")
         + (f", every {spec.drift_check_every} points" if spec.drift_check_every else "")
         + ("; drift subtracted" if spec.drift_correct else "")),
    ])]
    story += [Paragraph("Measurement", h2), _kv([
        ("Pattern", pattern_text(spec)),
        ("Method", "height of each point = mean PSD vertical reading over the window, beam centred on the "
         f"detector; {res.get('n_measured', 0)} of {len(d['points'])} points evaluated"),
        ("Reference", REF_NAMES.get(ref, ref) + (f" through points {res['ref_points']}"
                                                 if ref == "three-point" and res.get("ref_points") else "")),
        ("Tolerance", _mm(res.get("tolerance_mm"), 3) if res.get("tolerance_mm") else "none"),
        ("Evaluation", f"evaluation {d['evaluation_id']} (re-evaluated from the stored readings)"
         if d.get("evaluation_id") else "the job's own result"),
    ])]
    story.append(Paragraph("Result", h2))
    if chosen is None:
        story.append(Paragraph(escape(res.get("note") or "no result: fewer than 3 measured points"), body))
    else:
        verdict = ("no tolerance given" if chosen.get("passed") is None else
                   ("PASS" if chosen["passed"] else "FAIL") + (" (marginal: within the uncertainty)"
                                                               if chosen.get("near_limit") else ""))
        story.append(_kv([
            ("Verdict", verdict),
            ("Flatness", f"{_mm(chosen['flatness_mm'])} ({REF_NAMES.get(ref, ref)}), expanded uncertainty "
             f"U = {_mm(chosen.get('expanded_uncertainty_mm'))} (k = 2)"),
        ]))
        rows = [["reference", "flatness", "U (k=2)", "slope x (mm/m)", "slope y (mm/m)", "verdict"]]
        for k, r in res["references"].items():
            rows.append([REF_NAMES.get(k, k), _mm(r["flatness_mm"]), _mm(r.get("expanded_uncertainty_mm")),
                         f"{r['plane']['slope_x_mm_per_m']:.4f}", f"{r['plane']['slope_y_mm_per_m']:.4f}",
                         "-" if r.get("passed") is None else ("PASS" if r["passed"] else "FAIL")])
        t = Table(rows)
        t.setStyle(GRID)
        story += [Spacer(1, 3 * mm), t]
    dev = {}
    if chosen is not None:
        dev = dict(zip(chosen["point_rows"], chosen["deviations_mm"], strict=True))
    excluded = set(res.get("exclude") or [])
    outliers = {o["index"] for o in res.get("outliers") or []}
    pts = d["points"]
    label = {p.index: p.label or str(p.index + 1) for p in pts}
    if dev:
        used = [p for p in pts if p.index in dev]
        png = deviation_map_png([p.x_mm for p in used], [p.y_mm for p in used], [dev[p.index] for p in used],
                                [label[p.index] for p in used],
                                [(p.x_mm, p.y_mm) for p in pts if p.index in excluded | outliers])
        story += [Paragraph("Deviation map", h2), Image(io.BytesIO(png), width=160 * mm, height=110 * mm),
                  Paragraph("Colour: deviation from the reference plane in mm (scale on the right); "
                            "x: excluded or outlying points.", body)]
    story.append(Paragraph("Points", h2))
    rows = [["point", "x (mm)", "y (mm)", "height (mm)", "deviation (mm)", "spread (mm)", "readings", "state"]]
    for p in pts:
        note = p.state + (" (excluded)" if p.index in excluded else " (outlier)" if p.index in outliers else "")
        rows.append([label[p.index], f"{p.x_mm:.0f}", f"{p.y_mm:.0f}",
                     "-" if p.height_mm is None else f"{p.height_mm:.4f}",
                     f"{dev[p.index]:+.4f}" if p.index in dev else "-",
                     "-" if p.spread_mm is None else f"{p.spread_mm:.4f}", str(p.n_readings), note])
    t = Table(rows, repeatRows=1)
    t.setStyle(GRID)
    story.append(t)
    story.append(Paragraph("Exclusions and evaluations", h2))
    ex_text = (", ".join(label.get(i, str(i)) for i in sorted(excluded)) or "none")
    out_text = ", ".join(f"{label.get(o['index'], o['index'])} ({o['deviation_mm']:+.4f} mm, z {o['z']:.1f})"
                         for o in res.get("outliers") or []) or "none"
    story.append(_kv([("Excluded", ex_text), ("Outliers (sigma rule)", out_text + (
        f" at {res['outlier_sigma']} sigma" if res.get("outlier_sigma") else ""))]))
    evs = d.get("evaluations") or []
    if evs:
        rows = [["evaluation", "created (UTC)", "reference", "excluded", "outliers", "flatness"]]
        for e in evs:
            rows.append([str(e["evaluation_id"]), e["created_at"], REF_NAMES.get(e["reference"], e["reference"]),
                         ", ".join(label.get(i, str(i)) for i in e.get("exclude", [])) or "-",
                         ", ".join(label.get(o["index"], str(o["index"])) for o in e.get("outliers", [])) or "-",
                         _mm(e.get("flatness_mm"))])
        t = Table(rows, repeatRows=1)
        t.setStyle(GRID)
        story.append(t)
    else:
        story.append(Paragraph("No re-evaluations of this job.", body))
    story.append(Paragraph("Drift", h2))
    drift = res.get("drift")
    if drift:
        story.append(_kv([("Laser drift", f"{_mm(drift['drift_mm'], signed=True)} over the job "
                           f"({drift['rate_mm_per_point']:+.5f} mm per point, {len(drift['revisits'])} revisit(s) "
                           f"of the first point); {'subtracted' if drift.get('corrected') else 'not subtracted'}")]))
    else:
        story.append(Paragraph("No drift check in this job.", body))
    buf = io.BytesIO()
    doc = SimpleDocTemplate(buf, pagesize=A4, leftMargin=18 * mm, rightMargin=18 * mm, topMargin=16 * mm,
                            bottomMargin=16 * mm, title=f"Flatness report - job {job.id}", author="laseralign")
    doc.build(story)
    return buf.getvalue()
