// Results screen: flatness for each reference method, pass/fail against a tolerance, the deviation
// heat map with its colour scale, the point table, CSV/JSON export, the server's PDF report and a
// copy of the table for spreadsheets. Re-evaluation: tap a point (table row or map) to exclude it,
// choose a reference and an outlier rule, Re-evaluate: POST /jobs/{id}/evaluate, kept with the job.
import { api, store, units } from "./api.js";
import { fill, h } from "./dom.js";
import { drawHeatMap } from "./plot.js";

const $ = (sel) => document.querySelector(sel);
const REF_NAMES = { "least-squares": "Least squares", "minimum-zone": "Minimum zone", "three-point": "Three point" };
let ctx = null;
let current = null; // {job, points, results, evaluations, evaluation, excluded: Set, hit}

export function initResults(c) {
  ctx = c;
  const err = (e) => ctx.toast(e.message, true);
  $("#results-job").onchange = () => load(Number($("#results-job").value)).catch(err);
  $("#results-apply").onclick = () => load(current && current.job.id, true).catch(err);
  $("#print").onclick = () => window.print();
  $("#eval-run").onclick = () => reevaluate().catch(err);
  $("#eval-original").onclick = () => { if (current) { current.evaluation = null; render(); } };
  $("#eval-list").onchange = () => {
    const id = Number($("#eval-list").value);
    current.evaluation = current.evaluations.find((e) => e.evaluation_id === id) || null;
    render();
  };
  $("#copy-table").onclick = () => copyTable().catch(err);
  $("#points-table").addEventListener("click", (ev) => {
    const tr = ev.target.closest("tbody tr");
    if (tr) toggle(Number(tr.dataset.index));
  });
  $("#heatmap").addEventListener("click", (ev) => {
    if (!current || !current.hit) return;
    const r = ev.currentTarget.getBoundingClientRect();
    const found = current.hit(ev.clientX - r.left, ev.clientY - r.top);
    if (found) toggle(found.index);
  });
}

function toggle(index) {
  if (!current) return;
  const p = current.points.find((q) => q.index === index);
  if (!p || p.state !== "measured") return;
  if (current.excluded.has(index)) current.excluded.delete(index); else current.excluded.add(index);
  render();
}

export async function showResults(jobId) {
  const jobs = await api("GET", "/api/v1/jobs?limit=100");
  const sel = $("#results-job");
  fill(sel, jobs.data.map((j) => h("option", { value: j.id },
    `Job ${j.id} · ${j.kind} · ${j.state} · ${j.points_done}/${j.points_total}`)));
  const id = jobId || store.jobId || (jobs.data[0] && jobs.data[0].id);
  if (!id) { $("#results-title").textContent = "No jobs yet"; return; }
  sel.value = String(id);
  await load(id);
}

function tolerance() {
  const v = $("#results-tol").value;
  return v !== "" && Number(v) > 0 ? units.toMm(v) : null;
}

async function load(id, keepTol = false) {
  if (!id) return;
  const job = await api("GET", `/api/v1/jobs/${id}`);
  if (!keepTol) $("#results-tol").value = job.spec.tolerance_mm ? Number(units.fromMm(job.spec.tolerance_mm).toFixed(5)) : "";
  const tolMm = tolerance();
  const [points, results, evals] = await Promise.all([
    api("GET", `/api/v1/jobs/${id}/points`),
    api("GET", `/api/v1/jobs/${id}/results${tolMm ? `?tolerance_mm=${tolMm}` : ""}`),
    api("GET", `/api/v1/jobs/${id}/evaluations`),
  ]);
  const same = current && current.job.id === id;
  current = { job, points, results, evaluations: evals.data, evaluation: same ? current.evaluation : null,
    excluded: same ? current.excluded : new Set(), hit: null };
  render();
}

async function reevaluate() {
  if (!current) return;
  const body = { exclude: [...current.excluded].sort((a, b) => a - b), reference: $("#eval-reference").value };
  const sigma = $("#eval-sigma").value;
  if (sigma !== "" && Number(sigma) > 0) body.outlier_sigma = Number(sigma);
  const tol = tolerance();
  if (tol) body.tolerance_mm = tol;
  const ev = await api("POST", `/api/v1/jobs/${current.job.id}/evaluate`, body);
  current.evaluations.push(ev);
  current.evaluation = ev;
  ctx.toast(`Evaluation ${ev.evaluation_id}: flatness ${units.height(ev.flatness_mm)}`);
  render();
}

function badge(r) {
  if (r.passed == null) return null;
  if (r.near_limit) return h("span", { class: "badge marginal" }, `${r.passed ? "PASS" : "FAIL"} (marginal)`);
  return h("span", { class: `badge ${r.passed ? "pass" : "fail"}` }, r.passed ? "PASS" : "FAIL");
}

function label(p) { return p.label || String(p.index + 1); }

function renderVerdict(res, refName) {
  const refs = res.references || {};
  const r = refs[refName] || refs["least-squares"];
  const v = $("#verdict");
  if (!r) { v.className = "verdict"; v.textContent = res.note || "No results yet"; return; }
  const name = (REF_NAMES[r.reference] || r.reference).toLowerCase();
  if (r.passed == null) {
    v.className = "verdict"; v.textContent = `Flatness ${units.height(r.flatness_mm)} (${name})`;
    return;
  }
  v.className = `verdict ${r.passed ? "pass" : "fail"}`;
  v.textContent = `${r.passed ? "PASS" : "FAIL"}: flatness ${units.height(r.flatness_mm)} against `
    + `${units.height(res.tolerance_mm)} (${name})${r.near_limit ? " — marginal: the tolerance lies inside the coverage interval" : ""}`;
}

function render() {
  const { job, points, evaluation } = current;
  const res = evaluation || current.results;
  const u = units.len();
  [...document.querySelectorAll("#screen-results .u")].forEach((e) => { e.textContent = `(${u})`; });
  fill($("#results-title"), `Flatness report · job ${job.id} `, h("span", { class: `state ${job.state}` }, job.state));
  const measured = points.filter((p) => p.state === "measured").length;
  $("#results-meta").textContent = `${new Date(job.created_at).toLocaleString()} · device ${job.device} · `
    + `${measured} of ${points.length} points measured · tolerance `
    + `${res.tolerance_mm ? units.height(res.tolerance_mm) : "none"}`;
  renderVerdict(res, evaluation ? evaluation.reference : "minimum-zone");
  const refs = res.references || {};
  fill($("#flatness"), Object.entries(refs).map(([k, r]) => h("div", { class: "card flat", dataset: { ref: k } },
    h("h3", {}, `${REF_NAMES[k] || k} `, badge(r)),
    h("div", { class: "value" }, units.height(r.flatness_mm)),
    h("div", { class: "muted" }, `U = ${units.height(r.expanded_uncertainty_mm)} (k = 2) · slope x `
      + `${units.slope(r.plane.slope_x_mm_per_m)}, y ${units.slope(r.plane.slope_y_mm_per_m)}`))));
  renderEvaluationNote();
  renderBudget(job, refs["minimum-zone"]);
  // deviations from the least-squares plane, by point index
  const ls = refs["least-squares"];
  const dev = {};
  if (ls) ls.point_rows.forEach((row, i) => { dev[row] = ls.deviations_mm[i]; });
  const used = points.filter((p) => dev[p.index] !== undefined);
  const pts = used.map((p) => ({ x_mm: p.x_mm, y_mm: p.y_mm, dev_mm: dev[p.index], label: label(p), index: p.index }));
  const left = evaluation ? new Set([...(evaluation.exclude || []), ...(evaluation.outliers || []).map((o) => o.index)])
    : new Set();
  const marks = points.filter((p) => p.state === "measured" && dev[p.index] === undefined
    && (current.excluded.has(p.index) || left.has(p.index)))
    .map((p) => ({ x_mm: p.x_mm, y_mm: p.y_mm, label: label(p), index: p.index }));
  const fmt = (mm) => { const v = units.heightValue(mm); return `${v > 0 ? "+" : ""}${v.toFixed(units.inch ? 5 : 3)}`; };
  fmt.unit = units.len();
  const hit = drawHeatMap($("#heatmap"), pts, fmt, marks);
  current.hit = (px, py) => { const f = hit(px, py); return f && (f.kind === "pt" ? pts[f.i] : marks[f.i]); };
  const outl = new Set((evaluation && evaluation.outliers || []).map((o) => o.index));
  fill($("#points-table"), h("thead", {}, h("tr", {}, ["Point", `x (${u})`, `y (${u})`, "Height", "Deviation", "Spread",
    "Attempts", "State"].map((t) => h("th", {}, t)))),
  h("tbody", {}, points.map((p) => h("tr", { dataset: { index: p.index },
    class: current.excluded.has(p.index) ? "excluded" : outl.has(p.index) ? "outlier" : null },
  h("td", {}, label(p)), h("td", {}, units.fromMm(p.x_mm).toFixed(units.inch ? 2 : 0)),
  h("td", {}, units.fromMm(p.y_mm).toFixed(units.inch ? 2 : 0)), h("td", {}, units.height(p.height_mm)),
  h("td", {}, dev[p.index] !== undefined ? units.height(dev[p.index], true) : "—"), h("td", {}, units.height(p.spread_mm)),
  h("td", {}, String(p.attempts)), h("td", {}, h("span", { class: `state ${p.state}` }, p.state))))));
  $("#eval-count").textContent = current.excluded.size ? `${current.excluded.size} point(s) marked to exclude` : "";
  fill($("#eval-list"), h("option", { value: "" }, current.evaluations.length ? "Evaluations…" : "no evaluations yet"),
    current.evaluations.map((e) => h("option", { value: e.evaluation_id, selected: evaluation
      && e.evaluation_id === evaluation.evaluation_id }, `#${e.evaluation_id} · ${REF_NAMES[e.reference] || e.reference}`
      + ` · ${units.height(e.flatness_mm)} · ${e.exclude.length} excluded`)));
  $("#eval-original").disabled = !evaluation;
  $("#export-csv").href = `/api/v1/jobs/${job.id}/export?format=csv`;
  $("#export-csv").setAttribute("download", `job-${job.id}.csv`);
  $("#export-json").href = `/api/v1/jobs/${job.id}/export?format=json`;
  $("#export-json").setAttribute("download", `job-${job.id}.json`);
  $("#report-pdf").href = `/api/v1/jobs/${job.id}/report.pdf${evaluation ? `?evaluation=${evaluation.evaluation_id}` : ""}`;
}

function renderEvaluationNote() {
  const e = current.evaluation;
  const box = $("#eval-note");
  box.hidden = !e;
  if (!e) return;
  const byIndex = Object.fromEntries(current.points.map((p) => [p.index, label(p)]));
  fill(box, h("b", {}, `Evaluation ${e.evaluation_id}`), ` (${REF_NAMES[e.reference] || e.reference}, from the stored readings): `,
    `flatness ${units.height(e.flatness_mm)}. Excluded: `, e.exclude.length ? e.exclude.map((i) => byIndex[i]).join(", ") : "none",
    ". Outliers", e.outlier_sigma ? ` (${e.outlier_sigma} σ)` : "", ": ",
    e.outliers.length ? e.outliers.map((o) => `${byIndex[o.index]} (${units.height(o.deviation_mm, true)})`).join(", ")
      : "none", ". The job's own result is unchanged.");
}

// the table as tab-separated text for a spreadsheet; cells that would be formulas are neutralised
// (OWASP CSV injection: a leading = + - @ tab or CR gets a quote), numbers stay numbers
export function tableText(table) {
  const number = /^[-+]?\d+(\.\d+)?( ?(mm|in|%))?$/;
  const safe = (t) => (/^[=+\-@\t\r]/.test(t) && !number.test(t) ? `'${t}` : t);
  return [...table.querySelectorAll("tr")].map((tr) => [...tr.children]
    .map((c) => safe(c.textContent.trim().replace(/[\t\n]+/g, " "))).join("\t")).join("\n") + "\n";
}

async function copyTable() {
  const text = tableText($("#points-table"));
  try {
    await navigator.clipboard.writeText(text);
  } catch (_) {  // no clipboard API (plain http beyond loopback): the selection fallback
    const ta = h("textarea", { class: "offscreen" });
    ta.value = text;
    document.body.append(ta);
    ta.select();
    document.execCommand("copy");
    ta.remove();
  }
  ctx.toast("Table copied: paste it into a spreadsheet");
}

// Uncertainty budget of the minimum-zone flatness (largest contributor first), its coverage
// interval and the laser's warm-up "ready" state; DOM nodes with textContent only.
const TERM_NAMES = { repeatability: "Repeatability (n_eff)", drift: "Laser drift", placement: "Placement × slope",
  psd_linearity: "PSD linearity", psd_scale: "PSD scale", detector_tilt: "Detector tilt" };
function renderBudget(job, mz) {
  let box = document.getElementById("budget");
  if (!box) {
    box = document.createElement("div");
    box.id = "budget";
    box.className = "card";
    $("#verdict").after(box);
  }
  box.replaceChildren();
  const ready = job.result ? job.result.ready : undefined;
  const readyLine = document.createElement("p");
  readyLine.className = `ready ${ready === true ? "pass" : ready === false ? "fail" : ""}`;
  readyLine.textContent = ready === true ? "Laser ready: warm-up complete"
    : ready === false ? "Laser NOT ready: still warming up when measuring" : "Laser warm-up: not checked";
  box.append(readyLine);
  if (!mz || !mz.budget) return;
  const head = document.createElement("h3");
  const ci = mz.coverage_interval_mm;
  head.textContent = `Uncertainty (minimum zone): U = ${units.height(mz.expanded_uncertainty_mm)}`
    + (ci ? ` · 95 % interval ${units.height(ci[0])} – ${units.height(ci[1])}` : "")
    + (mz.bias_mm != null ? ` · bias ${units.height(mz.bias_mm, true)}` : "");
  const table = document.createElement("table");
  for (const row of mz.budget) {
    const tr = document.createElement("tr");
    const name = document.createElement("td");
    name.textContent = TERM_NAMES[row.term] || row.term;
    const val = document.createElement("td");
    val.textContent = units.height(row.u_mm);
    tr.append(name, val);
    table.append(tr);
  }
  box.append(head, table);
}

