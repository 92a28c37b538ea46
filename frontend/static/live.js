// The live levelling screen (issue 13, docs/ui.md "Level"): start a live job (feet typed or from a
// feet CSV, reference, tolerance, shim set), then a tile per foot with its shim and deviation, the plan
// view, Stop (records the measurement) and the soft-foot check. It follows the stream's
// {"type": "live", "job_id", ...LiveState} documents and falls back to polling GET /jobs/{id}/live.
import { api, schema, store, units } from "./api.js";
import { fill, h } from "./dom.js";
import { renderAges, renderPlan, renderTiles, staleAfterS } from "./liveview.js";

const $ = (sel) => document.querySelector(sel);
const FINAL = ["completed", "incomplete", "failed", "cancelled"];
const STREAM_QUIET_MS = 1500; // no live document for this long: poll GET /jobs/{id}/live
let ctx = null;               // {toast, state, go, guarded, setUnits, applyUnits}
const live = { job: null, doc: null, receivedAt: 0, streamAt: 0, stopArmed: null, feetEdited: false };
// a machine of 2 m x 1.2 m on four feet, in front of the served simulator's transmitter (-1500, -1500 mm)
const DEFAULT_FEET_MM = [[0, 0, "A"], [2000, 0, "B"], [2000, 1200, "C"], [0, 1200, "D"]];

// ---- the setup form ------------------------------------------------------------------------------
// feet from the text box: "x, y, label" a line, in the console's units
export function parseFeet(text) {
  const feet = [];
  text.split("\n").forEach((raw, i) => {
    const line = raw.trim();
    if (!line || line.startsWith("#")) return;
    const [x, y, ...rest] = line.split(/\s*[,;\t]\s*/);
    const label = rest.join(" ").trim() || String.fromCharCode(65 + feet.length);
    if (x === undefined || y === undefined || x === "" || y === "" || Number.isNaN(Number(x))
      || Number.isNaN(Number(y))) {
      throw new Error(`feet line ${i + 1}: expected "x, y, label", got "${line}"`);
    }
    feet.push({ x_mm: units.toMm(x), y_mm: units.toMm(y), label });
  });
  return feet;
}

// a feet CSV (laseralign shims' FEET.csv: header x_mm,y_mm[,height_mm][,label]) as text-box lines
export function feetCsvToLines(text) {
  const rows = text.split(/\r?\n/).map((l) => l.trim()).filter(Boolean);
  if (!rows.length) throw new Error("the feet CSV is empty");
  const head = rows[0].split(",").map((c) => c.trim().toLowerCase());
  const ix = head.indexOf("x_mm"), iy = head.indexOf("y_mm"), il = head.indexOf("label");
  if (ix < 0 || iy < 0) throw new Error(`the feet CSV needs the columns x_mm and y_mm, its header is "${rows[0]}"`);
  return rows.slice(1).map((r, k) => {
    const c = r.split(",").map((v) => v.trim());
    const x = Number(c[ix]), y = Number(c[iy]);
    if (c[ix] === "" || c[iy] === "" || Number.isNaN(x) || Number.isNaN(y)) {
      throw new Error(`feet CSV line ${k + 2}: x_mm/y_mm not a number in "${r}"`);
    }
    const label = il >= 0 && c[il] ? c[il] : String.fromCharCode(65 + k);
    const v = (mm) => String(Number(units.fromMm(mm).toFixed(units.inch ? 4 : 3)));
    return `${v(x)}, ${v(y)}, ${label}`;
  }).join("\n");
}

const field = (name) => $(`#live-form [name=${name}]`);
const lenOf = (name) => units.toMm(field(name).value);

export function liveSpec() {
  const spec = { kind: "live", feet: parseFeet(field("feet").value), reference: field("reference").value,
    transmitter_x_mm: lenOf("tx_x"), transmitter_y_mm: lenOf("tx_y"),
    transmitter_heading_rad: Number(field("tx_heading_deg").value) * Math.PI / 180,
    unattended: !!(ctx.state.config.simulated && field("unattended").checked) };
  const tol = field("tolerance").value;
  if (tol !== "") spec.tolerance_mm = units.toMm(tol);
  const set = field("shim_set").value.split(/[,;\s]+/).filter(Boolean).map(Number);
  if (set.length) {
    if (set.some((t) => !(t > 0))) throw new Error(`shim set: thicknesses must be positive mm, got "${field("shim_set").value}"`);
    spec.shim_set_mm = set;
  }
  const dur = field("duration").value;
  if (dur !== "") spec.duration_s = Number(dur);
  return spec;
}

function previewSetup() {
  try {
    const feet = parseFeet(field("feet").value);
    $("#live-setup-count").textContent = `${feet.length} feet`;
    renderPlan($("#live-setup-plan"), feet, { x_mm: lenOf("tx_x"), y_mm: lenOf("tx_y"),
      heading_rad: Number(field("tx_heading_deg").value) * Math.PI / 180 });
  } catch (e) {
    $("#live-setup-count").textContent = e.message;
    fill($("#live-setup-plan"));
  }
}

async function fillSetup() {
  const sel = field("reference");
  if (!sel.options.length) {
    const refs = schema.enumOf("JobCreate", "reference");
    const text = { "minimum-shim": "Minimum shim (least total)", "least-squares": "Least squares",
      "three-point": "Three point" };
    fill(sel, refs.map((r) => h("option", { value: r }, text[r] || r)));
  }
  if (!live.feetEdited) {  // the example feet in the console's units
    const v = (mm) => String(Number(units.fromMm(mm).toFixed(units.inch ? 4 : 3)));
    field("feet").value = DEFAULT_FEET_MM.map(([x, y, l]) => `${v(x)}, ${v(y)}, ${l}`).join("\n");
  }
  $("#live-unattended-row").hidden = !ctx.state.config.simulated;
  const devs = Object.values(ctx.state.devices || {});
  const n = devs.length ? (devs[0].detectors ? devs[0].detectors.length : 1) : null;
  $("#live-detectors").textContent = n == null ? "" : `The device has ${n} detector${n === 1 ? "" : "s"}: `
    + "one per foot.";
  if (ctx.state.config.simulated && !live.txFilled) {
    const t = ctx.state.truth || await api("GET", "/api/v1/sim/truth");
    ctx.state.truth = t;
    field("tx_x").dataset.mm = t.tx_x_mm;
    field("tx_y").dataset.mm = t.tx_y_mm;
    field("tx_heading_deg").value = (t.tx_heading_rad * 180 / Math.PI).toFixed(2);
    $("#live-tx-note").textContent = "Simulator: the transmitter's true position is filled in.";
    live.txFilled = true;
    ctx.applyUnits();
  }
  previewSetup();
}

async function startLive() {
  const job = await api("POST", "/api/v1/jobs", liveSpec());
  ctx.state.job = job;
  store.jobId = job.id;
  live.job = job;
  live.doc = null;
  ctx.toast(`Levelling job ${job.id} started`);
  showPanel();
  await pollLive(true);
}

// ---- the running job ------------------------------------------------------------------------------
function showPanel() {
  $("#live-setup").hidden = !!live.job;
  $("#live-run").hidden = !live.job;
}

const ageOf = (f) => {
  if (f.age_s == null) return null;
  const running = live.doc && !FINAL.includes(live.doc.state);
  return f.age_s + (running ? (performance.now() - live.receivedAt) / 1000 : 0);
};

function latestFoot(doc) {
  const read = doc.feet.filter((f) => f.updated_at_s != null);
  return read.length ? read.reduce((a, b) => (b.updated_at_s > a.updated_at_s ? b : a)) : null;
}

function summary(doc) {
  const read = doc.feet.filter((f) => f.in_tolerance != null);
  const off = read.filter((f) => !f.in_tolerance).length;
  const tol = `±${units.height(doc.tolerance_mm)}`;
  const head = !read.length ? "Waiting for the first readings…"
    : doc.all_in_tolerance ? `✓ Level: every foot within ${tol}`
      : `${off} of ${doc.feet.length} feet outside ${tol}`;
  const bits = [head, doc.total_shim_mm != null ? `total shim ${units.height(doc.total_shim_mm)}` : null,
    doc.cycle_s != null ? `cycle ${doc.cycle_s.toFixed(1)} s` : null, `${doc.cycles} cycle${doc.cycles === 1 ? "" : "s"}`];
  return bits.filter(Boolean).join(" · ");
}

function render() {
  const job = live.job;
  if (!job) return;
  const doc = live.doc;
  const st = doc ? doc.state : job.state;
  const final = FINAL.includes(st) || FINAL.includes(job.state);
  fill($("#live-title"), `Levelling · job ${job.id} `, h("span", { class: `state ${st}`, id: "live-state" }, st));
  $("#live-stop").disabled = final;
  $("#live-softfoot").disabled = final || !doc || !!doc.soft_foot;
  $("#live-results").hidden = !final;
  $("#live-again").hidden = !final;
  const feet = doc ? doc.feet : (job.spec.feet || []).map((f) => ({ ...f, state: "waiting", n_readings: 0 }));
  const shown = doc || { feet, cycle_s: null, cycles: 0, tolerance_mm: job.spec.tolerance_mm };
  $("#live-summary").textContent = doc ? summary(doc) : "Starting…";
  $("#live-summary").className = `big-text ${doc && doc.all_in_tolerance ? "level" : ""}`;
  renderTiles($("#live-tiles"), shown, ageOf);
  renderQuiet();
  renderPlan($("#live-plan"), feet, { x_mm: job.spec.transmitter_x_mm, y_mm: job.spec.transmitter_y_mm,
    heading_rad: job.spec.transmitter_heading_rad }, doc && !final ? latestFoot(doc) : null);
  // one prompt at a time: the soft-foot step, else the job's own (place the detector on foot X)
  const soft = doc && doc.soft_foot;
  const prompt = soft ? soft.text : (job.state === "waiting_for_operator" && job.prompt ? job.prompt.text : null);
  $("#live-soft").hidden = !prompt || final;
  if (prompt) {
    $("#live-soft-text").textContent = prompt;
    const waiting = job.state === "waiting_for_operator";  // else the step is a reading: nothing to confirm
    const auto = waiting && job.spec.unattended && ctx.state.config.simulated;
    $("#live-soft-confirm").disabled = !waiting || auto;
    $("#live-soft-confirm").textContent = !waiting ? "Reading…" : auto ? "Simulated operator…" : "Confirm";
  }
  if (final) $("#live-soft-pick").hidden = true;
}

// no document (stream or poll) for longer than a stale value: the tablet has lost the service
function renderQuiet() {
  const quietS = (performance.now() - live.receivedAt) / 1000;
  const lost = live.doc && !FINAL.includes(live.doc.state) && quietS > staleAfterS(live.doc);
  $("#live-quiet").hidden = !lost;
  if (lost) $("#live-quiet").textContent = `⚠ No update from the service for ${quietS.toFixed(0)} s: the values `
    + "below are old. Check the tablet's network.";
}

export function onLiveDoc(doc) {
  if (!live.job || doc.job_id !== live.job.id) return;
  live.doc = doc;
  live.receivedAt = performance.now();
  live.streamAt = live.receivedAt;
  if (document.body.dataset.screen === "live") render();
}

// called by the console's poll loop (700 ms) while this screen shows
export async function pollLive(force = false) {
  if (!live.job) return;
  const id = live.job.id;
  live.job = await api("GET", `/api/v1/jobs/${id}`);
  ctx.state.job = live.job;
  const final = FINAL.includes(live.job.state);
  const quiet = performance.now() - live.streamAt > STREAM_QUIET_MS;
  if (force || quiet || final || !live.doc) {
    try {
      live.doc = await api("GET", `/api/v1/jobs/${id}/live`);
      live.receivedAt = performance.now();
    } catch (e) {
      if (e.status !== 404 && e.status !== 409) throw e; // not started yet: keep the job's own view
    }
  }
  render();
}

export async function showLive() {
  const id = store.jobId;
  if (!live.job && id) {
    const job = await api("GET", `/api/v1/jobs/${id}`).catch(() => null);
    if (job && job.kind === "live") live.job = job;
  }
  showPanel();
  if (live.job) await pollLive(true);
  else await fillSetup();
}

async function stopLive() {
  if (!live.stopArmed) {
    $("#live-stop").textContent = "Tap again to stop and record";
    live.stopArmed = setTimeout(() => { live.stopArmed = null; $("#live-stop").textContent = "Stop and record"; }, 4000);
    return;
  }
  clearTimeout(live.stopArmed);
  live.stopArmed = null;
  $("#live-stop").textContent = "Stop and record";
  live.job = await api("POST", `/api/v1/jobs/${live.job.id}/stop`);
  ctx.toast("Stopped: the feet are recorded as a measurement");
  await pollLive(true);
}

function pickSoftFoot() {
  const feet = live.doc ? live.doc.feet : [];
  fill($("#live-soft-feet"), feet.map((f) => {
    const b = h("button", { class: "big", dataset: { label: f.label } }, `Foot ${f.label}`);
    b.addEventListener("click", () => ctx.guarded(async () => {
      await api("POST", `/api/v1/jobs/${live.job.id}/soft-foot`, { label: f.label });
      $("#live-soft-pick").hidden = true;
      await pollLive(true);
    }));
    return b;
  }));
  $("#live-soft-pick").hidden = false;
}

async function confirmPrompt() {
  $("#live-soft-confirm").disabled = true;
  await api("POST", `/api/v1/jobs/${live.job.id}/confirm`);
  await pollLive(true);
}

export function initLive(c) {
  ctx = c;
  const form = $("#live-form");
  form.addEventListener("submit", (ev) => ev.preventDefault());
  form.addEventListener("input", (ev) => {
    if (ev.target.dataset.len !== undefined) ev.target.dataset.mm = units.toMm(ev.target.value);
    if (ev.target.name === "feet") live.feetEdited = true;
    previewSetup();
  });
  field("feet_csv").addEventListener("change", () => ctx.guarded(async () => {
    const f = field("feet_csv").files[0];
    if (!f) return;
    field("feet").value = feetCsvToLines(await f.text());
    live.feetEdited = true;
    previewSetup();
  }));
  $("#live-start").onclick = () => ctx.guarded(startLive);
  $("#live-stop").onclick = () => ctx.guarded(stopLive);
  $("#live-softfoot").onclick = pickSoftFoot;
  $("#live-soft-cancel").onclick = () => { $("#live-soft-pick").hidden = true; };
  $("#live-soft-confirm").onclick = () => ctx.guarded(confirmPrompt);
  $("#live-results").onclick = () => ctx.go("results");
  $("#live-again").onclick = () => { live.job = null; live.doc = null; showPanel(); ctx.guarded(fillSetup); };
  document.querySelectorAll("#live-units button").forEach((b) => {
    b.onclick = () => { ctx.setUnits(b.dataset.units); if (live.job) render(); else previewSetup(); };
  });
  setInterval(() => {  // the age of each value, between documents
    if (live.doc && document.body.dataset.screen === "live") {
      renderAges($("#live-tiles"), live.doc, ageOf);
      renderQuiet();
    }
  }, 1000);
}
