// Results screen: flatness for each reference method, pass/fail against a tolerance, the deviation
// heat map with its colour scale, the point table, CSV/JSON export and the printable report.
import { api, store, units } from "./api.js";
import { fill, h } from "./dom.js";
import { drawHeatMap } from "./plot.js";

const $ = (sel) => document.querySelector(sel);
const REF_NAMES = { "least-squares": "Least squares", "minimum-zone": "Minimum zone", "three-point": "Three point" };
let ctx = null;
let current = null; // {job, points, results}

export function initResults(c) {
  ctx = c;
  $("#results-job").onchange = () => load(Number($("#results-job").value)).catch((e) => ctx.toast(e.message, true));
  $("#results-apply").onclick = () => load(current && current.job.id, true).catch((e) => ctx.toast(e.message, true));
  $("#print").onclick = () => window.print();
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

async function load(id, keepTol = false) {
  if (!id) return;
  const job = await api("GET", `/api/v1/jobs/${id}`);
  const tolInput = $("#results-tol");
  if (!keepTol) tolInput.value = job.spec.tolerance_mm ? Number(units.fromMm(job.spec.tolerance_mm).toFixed(5)) : "";
  const tolMm = tolInput.value !== "" && Number(tolInput.value) > 0 ? units.toMm(tolInput.value) : null;
  const [points, results] = await Promise.all([
    api("GET", `/api/v1/jobs/${id}/points`),
    api("GET", `/api/v1/jobs/${id}/results${tolMm ? `?tolerance_mm=${tolMm}` : ""}`),
  ]);
  current = { job, points, results };
  render();
}

function badge(r) {
  if (r.passed == null) return null;
  if (r.near_limit) return h("span", { class: "badge marginal" }, `${r.passed ? "PASS" : "FAIL"} (marginal)`);
  return h("span", { class: `badge ${r.passed ? "pass" : "fail"}` }, r.passed ? "PASS" : "FAIL");
}

function render() {
  const { job, points, results } = current;
  const u = units.len();
  $$u().forEach((e) => { e.textContent = `(${u})`; });
  fill($("#results-title"), `Flatness report · job ${job.id} `, h("span", { class: `state ${job.state}` }, job.state));
  const measured = points.filter((p) => p.state === "measured").length;
  $("#results-meta").textContent = `${new Date(job.created_at).toLocaleString()} · device ${job.device} · `
    + `${measured} of ${points.length} points measured · tolerance `
    + `${results.tolerance_mm ? units.height(results.tolerance_mm) : "none"}`;
  const refs = results.references || {};
  const ls = refs["least-squares"];
  const v = $("#verdict");
  if (!ls) {
    v.className = "verdict"; v.textContent = results.note || "No results yet";
  } else if (ls.passed == null) {
    v.className = "verdict"; v.textContent = `Flatness ${units.height(refs["minimum-zone"]?.flatness_mm ?? ls.flatness_mm)}`;
  } else {
    const mz = refs["minimum-zone"] || ls;
    v.className = `verdict ${mz.passed ? "pass" : "fail"}`;
    v.textContent = `${mz.passed ? "PASS" : "FAIL"}: flatness ${units.height(mz.flatness_mm)} against `
      + `${units.height(results.tolerance_mm)} (minimum zone)${mz.near_limit ? " — marginal, within the uncertainty" : ""}`;
  }
  fill($("#flatness"), Object.entries(refs).map(([k, r]) => h("div", { class: "card flat", dataset: { ref: k } },
    h("h3", {}, `${REF_NAMES[k] || k} `, badge(r)),
    h("div", { class: "value" }, units.height(r.flatness_mm)),
    h("div", { class: "muted" }, `u = ${units.height(r.u_flatness_mm)} · slope x ${units.slope(r.plane.slope_x_mm_per_m)}, `
      + `y ${units.slope(r.plane.slope_y_mm_per_m)}`))));
  // deviations from the least-squares plane, by point index
  const dev = {};
  if (ls) ls.point_rows.forEach((row, i) => { dev[row] = ls.deviations_mm[i]; });
  const pts = points.filter((p) => dev[p.index] !== undefined)
    .map((p) => ({ x_mm: p.x_mm, y_mm: p.y_mm, dev_mm: dev[p.index], label: p.label || String(p.index + 1) }));
  const fmt = (mm) => { const v = units.heightValue(mm); return `${v > 0 ? "+" : ""}${v.toFixed(units.inch ? 5 : 3)}`; };
  fmt.unit = units.len();
  drawHeatMap($("#heatmap"), pts, fmt);
  fill($("#points-table"), h("thead", {}, h("tr", {}, ["Point", `x (${u})`, `y (${u})`, "Height", "Deviation", "Spread",
    "Attempts", "State"].map((t) => h("th", {}, t)))),
  h("tbody", {}, points.map((p) => h("tr", { dataset: { index: p.index } },
    h("td", {}, p.label || String(p.index + 1)), h("td", {}, units.fromMm(p.x_mm).toFixed(units.inch ? 2 : 0)),
    h("td", {}, units.fromMm(p.y_mm).toFixed(units.inch ? 2 : 0)), h("td", {}, units.height(p.height_mm)),
    h("td", {}, dev[p.index] !== undefined ? units.height(dev[p.index], true) : "—"), h("td", {}, units.height(p.spread_mm)),
    h("td", {}, String(p.attempts)), h("td", {}, h("span", { class: `state ${p.state}` }, p.state))))));
  $("#export-csv").href = `/api/v1/jobs/${job.id}/export?format=csv`;
  $("#export-csv").setAttribute("download", `job-${job.id}.csv`);
  $("#export-json").href = `/api/v1/jobs/${job.id}/export?format=json`;
  $("#export-json").setAttribute("download", `job-${job.id}.json`);
}

function $$u() { return [...document.querySelectorAll("#screen-results .u")]; }
