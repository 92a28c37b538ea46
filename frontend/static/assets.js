// Assets screen: the machine beds, plates and floors being measured, each with its jobs over time
// (flatness trend against the tolerance) and the point-by-point difference of two of its jobs
// (GET /api/v1/assets/{id}/compare) as a map with its colour scale. Names are text, never HTML.
import { api, units } from "./api.js";
import { fill, h } from "./dom.js";
import { drawHeatMap, drawTrend } from "./plot.js";

const $ = (sel) => document.querySelector(sel);
let ctx = null;
let asset = null;

export function initAssets(c) {
  ctx = c;
  const err = (e) => ctx.toast(e.message, true);
  $("#asset-create").onclick = () => create().catch(err);
  $("#asset-pick").onchange = () => pick(Number($("#asset-pick").value)).catch(err);
  $("#asset-compare").onclick = () => compare().catch(err);
}

async function create() {
  const name = $("#asset-name").value.trim();
  if (!name) { ctx.toast("Give the asset a name", true); return; }
  const a = await api("POST", "/api/v1/assets", { name, description: $("#asset-description").value });
  $("#asset-name").value = ""; $("#asset-description").value = "";
  ctx.toast(`Asset ${a.id} created`);
  await showAssets(a.id);
}

export async function assetOptions(select, chosen = null) {
  const list = await api("GET", "/api/v1/assets?limit=500");
  fill(select, h("option", { value: "" }, "none"),
    list.data.map((a) => h("option", { value: a.id, selected: a.id === chosen }, `${a.name} (#${a.id})`)));
  return list;
}

export async function showAssets(id = null) {
  const list = await api("GET", "/api/v1/assets?limit=500");
  const sel = $("#asset-pick");
  fill(sel, list.data.map((a) => h("option", { value: a.id }, `${a.name} (#${a.id})`)));
  $("#asset-detail").hidden = !list.data.length;
  if (!list.data.length) return;
  const chosen = id || (asset && asset.id) || list.data[list.data.length - 1].id;
  sel.value = String(chosen);
  await pick(chosen);
}

const fmtH = (mm) => { const v = units.heightValue(mm); return `${v.toFixed(units.inch ? 5 : 3)}`; };

async function pick(id) {
  asset = await api("GET", `/api/v1/assets/${id}`);
  $("#asset-title").textContent = asset.name;
  $("#asset-desc").textContent = asset.description || "";
  const jobs = asset.jobs;
  const tol = jobs.map((j) => j.tolerance_mm).filter((t) => t != null).pop() || null;
  const f = (mm) => fmtH(mm); f.unit = units.len();
  drawTrend($("#asset-trend"), jobs.map((j) => ({ label: `#${j.id}`, value_mm: j.flatness_mm, passed: j.passed })), f, tol);
  fill($("#asset-jobs"), h("thead", {}, h("tr", {}, ["Job", "Date", "State", "Points", "Flatness (MZ)", "Verdict"]
    .map((t) => h("th", {}, t)))), h("tbody", {}, jobs.map((j) => h("tr", {},
    h("td", {}, `#${j.id}`), h("td", {}, new Date(j.created_at).toLocaleString()), h("td", {}, j.state),
    h("td", {}, String(j.n_measured)), h("td", {}, units.height(j.flatness_mm)),
    h("td", {}, j.passed == null ? "—" : j.passed ? "PASS" : "FAIL")))));
  const measured = jobs.filter((j) => j.n_measured > 0);
  const opts = (sel) => fill(sel, measured.map((j) => h("option", { value: j.id },
    `#${j.id} · ${new Date(j.created_at).toLocaleDateString()} · ${units.height(j.flatness_mm)}`)));
  opts($("#compare-from")); opts($("#compare-to"));
  if (measured.length >= 2) {
    $("#compare-from").value = String(measured[measured.length - 2].id);
    $("#compare-to").value = String(measured[measured.length - 1].id);
  }
  $("#compare-box").hidden = measured.length < 2;
  $("#compare-out").hidden = true;
}

async function compare() {
  const q = new URLSearchParams({ from_job: $("#compare-from").value, to_job: $("#compare-to").value,
    align: $("#compare-align").value });
  const c = await api("GET", `/api/v1/assets/${asset.id}/compare?${q}`);
  $("#compare-out").hidden = false;
  $("#compare-summary").textContent = `Job #${c.to_job} minus job #${c.from_job}, ${c.points.length} points matched by `
    + `${c.matched_by}, align ${c.align}: flatness ${units.height(c.flatness_from_mm)} → ${units.height(c.flatness_to_mm)} `
    + `(change ${units.height(c.flatness_change_mm, true)}); difference peak to valley ${units.height(c.difference_pv_mm)}, `
    + `rms ${units.height(c.difference_rms_mm)}`;
  const fmt = (mm) => { const v = units.heightValue(mm); return `${v > 0 ? "+" : ""}${v.toFixed(units.inch ? 5 : 3)}`; };
  fmt.unit = units.len();
  drawHeatMap($("#compare-map"), c.points.map((p) => ({ x_mm: p.x_mm, y_mm: p.y_mm, dev_mm: p.difference_mm,
    label: p.label || String(p.from_index + 1) })), fmt);
  fill($("#compare-table"), h("thead", {}, h("tr", {}, ["Point", "Before", "After", "Difference"].map((t) => h("th", {}, t)))),
    h("tbody", {}, c.points.map((p) => h("tr", {}, h("td", {}, p.label || String(p.from_index + 1)),
      h("td", {}, units.height(p.from_height_mm)), h("td", {}, units.height(p.to_height_mm)),
      h("td", {}, units.height(p.difference_mm, true))))));
}
