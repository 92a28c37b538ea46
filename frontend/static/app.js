// laseralign tablet console: screens, job creation, the run loop with operator prompts, results.
import { api, download, openStream, schema, store, units } from "./api.js";
import { assetOptions, initAssets, showAssets } from "./assets.js";
import { showDevice } from "./devices.js";
import { fill, h } from "./dom.js";
import { drawPoints, drawTarget } from "./plot.js";
import { initLive, onLiveDoc, pollLive, showLive } from "./live.js";
import { initResults, showResults } from "./results.js";
import { initTraces, showTraces } from "./traces.js";
import { initSessionUi, loadSession, wake } from "./session.js";

const $ = (sel) => document.querySelector(sel);
const $$ = (sel) => [...document.querySelectorAll(sel)];
export const state = { config: null, job: null, points: [], template: "rectangular", devices: {}, truth: null,
  doneTimes: [], lastPsd: null };

export function toast(msg, error = false) {
  const t = $("#toast");
  t.textContent = msg;
  t.className = `toast${error ? " error" : ""}`;
  t.hidden = false;
  clearTimeout(toast.timer);
  toast.timer = setTimeout(() => { t.hidden = true; }, error ? 6000 : 2500);
}

async function guarded(fn) {
  try { return await fn(); } catch (e) { toast(e.message, true); return undefined; }
}

// ---- screens ------------------------------------------------------------------------------
const SHOW = { device: () => showDevice({ state, toast, guarded }), new: showNew, run: refreshRun, live: showLive,
  results: () => showResults(state.job && state.job.id),
  traces: () => showTraces(state.job && state.job.id), reports: showReports, settings: showSettings,
  assets: () => showAssets(), view: showView };

export function go(name) {
  $$(".screen").forEach((s) => { s.hidden = s.id !== `screen-${name}`; });
  $$("#nav button").forEach((b) => b.classList.toggle("active", b.dataset.screen === name));
  document.body.dataset.screen = name;
  if (SHOW[name]) guarded(SHOW[name]);
}

function applyUnits() {
  $$(".u").forEach((e) => { e.textContent = `(${units.len()})`; });
  $$("input[data-len]").forEach((inp) => {
    if (inp.dataset.mm === undefined) inp.dataset.mm = inp.value;
    const v = units.fromMm(Number(inp.dataset.mm));
    inp.value = String(Number(v.toFixed(units.inch ? 4 : 3)));
  });
  $$("[data-units]").forEach((b) => b.classList.toggle("active", b.dataset.units === store.units));
}

// schema limits and defaults from /openapi.json onto the form inputs
function applySchema() {
  $$("input[data-schema]").forEach((inp) => {
    const [model, name] = inp.dataset.schema.split(".");
    const p = schema.prop(model, name);
    if (!p) return;
    if (p.minimum !== undefined) inp.min = p.minimum;
    if (p.maximum !== undefined) inp.max = p.maximum;
    if (p.default !== undefined && inp.value === "") inp.value = p.default;
    if (p.description) inp.title = p.description;
  });
  const kinds = schema.gridKinds();
  $$("#templates button").forEach((b) => { b.hidden = !kinds.includes(b.dataset.template); });
}

// ---- new job ------------------------------------------------------------------------------
function num(name) { return Number($(`#job-form [name=${name}]`).value); }
function len(name) { return units.toMm($(`#job-form [name=${name}]`).value); }

function gridFromForm() {
  const t = state.template;
  if (t === "rectangular") {
    const off = $("#job-form [name=cells_off]").value.match(/R\s*\d+\s*C\s*\d+/gi) || [];
    return { kind: "rectangular", rows: num("rows"), columns: num("columns"), spacing_x_mm: len("spacing_x"),
      spacing_y_mm: len("spacing_y"), origin_x_mm: len("origin_x"), origin_y_mm: len("origin_y"),
      cells_off: off.map((c) => c.toUpperCase().replace(/\s/g, "").slice(1).split("C").map(Number)) };
  }
  if (t === "union_jack") {
    return { kind: "union_jack", length_x_mm: len("uj_length"), width_y_mm: len("uj_width"), segments: num("uj_segments"),
      origin_x_mm: len("uj_origin_x"), origin_y_mm: len("uj_origin_y") };
  }
  if (t === "circular") {
    const radii = $("#job-form [name=radii]").value.split(/[,;\s]+/).filter(Boolean).map((v) => units.toMm(v));
    return { kind: "circular", radii_mm: radii, points_per_ring: num("points_per_ring"),
      centre_x_mm: len("centre_x"), centre_y_mm: len("centre_y"), start_angle_rad: num("start_angle_deg") * Math.PI / 180 };
  }
  const points = $("#job-form [name=free]").value.split("\n").map((l) => l.trim()).filter(Boolean).map((l) => {
    const [x, y, label] = l.split(/\s*[,;\t]\s*/);
    const p = { x_mm: units.toMm(x), y_mm: units.toMm(y) };
    if (label) p.label = label;
    return p;
  });
  return { kind: "free", points };
}

function transmitterFromForm() {
  return { x_mm: len("tx_x"), y_mm: len("tx_y"), heading_rad: num("tx_heading_deg") * Math.PI / 180 };
}

export function jobSpec(grid) {
  const tx = transmitterFromForm();
  const spec = { kind: "flatness_grid", grid, transmitter_x_mm: tx.x_mm, transmitter_y_mm: tx.y_mm,
    transmitter_heading_rad: tx.heading_rad, unattended: state.config.simulated && $("#job-form [name=unattended]").checked,
    quality: { max_spread_mm: num("max_spread_mm"), max_centring_residual_mm: num("max_centring_residual_mm"),
      max_attempts: num("max_attempts") } };
  const tol = $("#job-form [name=tolerance]").value;
  if (tol !== "" && Number(tol) > 0) spec.tolerance_mm = units.toMm(tol);
  const asset = $("#job-form [name=asset_id]").value;
  if (asset) spec.asset_id = Number(asset);
  const who = $("#job-form [name=operator_name]").value.trim();
  if (who) spec.operator_name = who;
  return spec;
}

async function preview() {
  const grid = gridFromForm();
  try {
    const pts = await api("POST", "/api/v1/ui/grid-preview", { grid });
    $("#preview-count").textContent = `${pts.length} points`;
    drawPoints($("#preview"), pts, transmitterFromForm());
    $("#start-job").disabled = false;
  } catch (e) {
    $("#preview-count").textContent = e.message;
    drawPoints($("#preview"), [], null);
    $("#start-job").disabled = true;
  }
}

let previewTimer = null;
function schedulePreview() { clearTimeout(previewTimer); previewTimer = setTimeout(preview, 200); }

async function showNew() {
  $("#unattended-row").hidden = !state.config.simulated;
  const sel = $("#job-form [name=asset_id]");
  await assetOptions(sel, sel.value ? Number(sel.value) : null);
  if (state.config.simulated && !state.truth) {
    state.truth = await api("GET", "/api/v1/sim/truth");
    // the operator measures the transmitter's position on the floor; on the simulator the truth is known
    const set = (name, mm) => { const i = $(`#job-form [name=${name}]`); i.dataset.mm = mm; };
    set("tx_x", state.truth.tx_x_mm);
    set("tx_y", state.truth.tx_y_mm);
    $("#job-form [name=tx_heading_deg]").value = (state.truth.tx_heading_rad * 180 / Math.PI).toFixed(2);
    $("#tx-note").textContent = "Simulator: the transmitter's true position is filled in.";
    applyUnits();
  }
  selectTemplate(state.template);
}

function selectTemplate(t) {
  state.template = t;
  $$("#templates button").forEach((b) => b.classList.toggle("active", b.dataset.template === t));
  $$("#job-form fieldset[data-template]").forEach((f) => { f.hidden = f.dataset.template !== t; });
  schedulePreview();
}

export async function startJob(spec) {
  const job = await api("POST", "/api/v1/jobs", spec);
  state.job = job;
  state.points = [];
  state.pointsSig = "";
  state.doneTimes = [{ t: Date.now(), done: 0 }];
  state.lastPsd = null;
  store.jobId = job.id;
  toast(`Job ${job.id} started`);
  go("run");
  return job;
}

// ---- run ------------------------------------------------------------------------------------
const STATE_TEXT = { queued: "Queued", running: "Measuring", waiting_for_operator: "Waiting for you", paused: "Paused",
  waiting_for_device: "Waiting for the device", completed: "Completed", incomplete: "Incomplete", failed: "Failed",
  cancelled: "Cancelled" };

function timeLeft(job) {
  const d = state.doneTimes;
  if (job.points_done < 1 || d.length < 2) return "";
  const first = d[0], last = d[d.length - 1];
  const perPoint = (last.t - first.t) / Math.max(last.done - first.done, 1);
  const s = Math.round((perPoint * (job.points_total - job.points_done)) / 1000);
  return s >= 60 ? ` · about ${Math.round(s / 60)} min left` : ` · about ${s} s left`;
}

async function refreshRun() {
  if (!state.job) {
    const id = store.jobId;
    if (id) state.job = await guarded(() => api("GET", `/api/v1/jobs/${id}`));
    if (!state.job) { $("#run-title").textContent = "No job running"; return; }
  }
  const prev = state.job;
  const job = await api("GET", `/api/v1/jobs/${state.job.id}`);
  state.job = job;
  if (job.kind === "live") { go("live"); return; }  // a live levelling job has its own screen
  const sig = `${job.state}/${job.points_done}/${job.current_point}`;
  if (sig !== state.pointsSig || !state.points.length) {
    state.points = await api("GET", `/api/v1/jobs/${job.id}/points`);
    state.pointsSig = sig;
    if (job.points_done !== prev.points_done) state.doneTimes.push({ t: Date.now(), done: job.points_done });
    await updatePsd();
  }
  renderRun();
}

async function updatePsd() {
  const last = [...state.points].reverse().find((p) => p.state === "measured" || p.state === "failed");
  if (!last) return;
  const tr = await api("GET", `/api/v1/jobs/${state.job.id}/traces?point=${last.index}`);
  const psd = tr.documents.find((d) => d.kind === "event" && d.stream === "psd");
  if (!psd) return;
  let k = psd.h_mm.length - 1;
  while (k >= 0 && (psd.h_mm[k] == null || psd.v_mm[k] == null)) k--;
  state.lastPsd = k >= 0 ? { h_mm: psd.h_mm[k], v_mm: psd.v_mm[k], label: last.label || String(last.index + 1) } : null;
}

function renderRun() {
  const job = state.job;
  const title = $("#run-title");
  fill(title, `Job ${job.id} `, h("span", { class: `state ${job.state}`, id: "job-state" }, STATE_TEXT[job.state] || job.state));
  const frac = job.points_total ? job.points_done / job.points_total : 0;
  $("#progress-bar").style.width = `${(frac * 100).toFixed(1)}%`;
  const ended = ["completed", "incomplete", "failed"].includes(job.state);
  const k = Math.min(job.points_done + (ended ? 0 : 1), job.points_total);
  const failed = state.points.filter((p) => p.state === "failed").length;
  $("#progress-text").textContent = ended
    ? (failed ? `${state.points.filter((p) => p.state === "measured").length} of ${job.points_total} points measured, ${failed} failed`
      : `All ${job.points_total} points done`)
    : job.points_done >= job.points_total ? `All ${job.points_total} points measured · final check`
      : `Point ${k} of ${job.points_total}${timeLeft(job)}`;
  const waiting = job.state === "waiting_for_operator" && job.prompt;
  $("#prompt").hidden = !waiting;
  if (waiting) {
    $("#prompt-text").textContent = `${job.prompt.text.replace(/\s*\(x .*\)$/, "")} (${units.coord(job.prompt.x_mm)},
      ${units.coord(job.prompt.y_mm)})`.replace(/\s+/g, " ");
    $("#confirm").disabled = job.spec.unattended;
    $("#confirm").textContent = job.spec.unattended ? "Simulated operator placing…" : "Confirm";
  }
  const final = ["completed", "incomplete", "failed", "cancelled"].includes(job.state);
  const msg = { queued: "Waiting for the device…", running: "Measuring: keep clear of the beam.",
    paused: "Paused. Resume to go on from where the job stopped.", completed: "The job is complete.",
    incomplete: `The job is incomplete: ${job.error || ""}`,
    failed: `The job failed: ${job.error || ""}`, cancelled: "The job was cancelled. The laser is off." };
  // a lost link: the prompt says which device and since when
  const linkLost = job.state === "waiting_for_device" && job.prompt ? job.prompt.text : null;
  $("#run-message").textContent = linkLost || (waiting ? "Place the detector on the marked point, level it, then tap Confirm."
    : (msg[job.state] || ""));
  $("#pause").disabled = final || job.state === "paused";
  $("#resume").disabled = job.state !== "paused";
  $("#cancel").disabled = final;
  $("#to-results").hidden = !final;
  drawPoints($("#run-map"), state.points.map((p) => ({ ...p, state: p.index === job.current_point && !final
    && p.state === "pending" ? "measuring" : p.state })), transmitterOf(job), final ? null : job.current_point);
  drawTarget($("#psd"), state.lastPsd);
  $("#psd-label").textContent = state.lastPsd ? `(last reading, ${state.lastPsd.label})` : "";
  renderWarnings();
}

function transmitterOf(job) {
  return { x_mm: job.spec.transmitter_x_mm, y_mm: job.spec.transmitter_y_mm, heading_rad: job.spec.transmitter_heading_rad };
}

function renderWarnings() {
  const q = state.job.spec.quality;
  const bad = state.points.filter((p) => p.state === "failed");
  const retried = state.points.filter((p) => p.state === "measured" && p.attempts > 1);
  const box = $("#warnings");
  box.hidden = !bad.length && !retried.length;
  if (box.hidden) return;
  const why = (p) => {
    if (p.spread_mm != null && p.spread_mm > q.max_spread_mm) {
      return `spread ${units.height(p.spread_mm)} over the gate ${units.height(q.max_spread_mm)}`;
    }
    if (p.centring_residual_mm != null && p.centring_residual_mm > q.max_centring_residual_mm) {
      return `centring residual ${units.height(p.centring_residual_mm)} over ${units.height(q.max_centring_residual_mm)}`;
    }
    return p.distance_m == null ? "the beam did not find the detector" : "quality gate not met";
  };
  fill(box, h("h3", {}, "Quality gate"), h("ul", {},
    bad.map((p) => h("li", {}, h("b", {}, p.label || String(p.index + 1)),
      ` failed after ${p.attempts} attempt(s): ${why(p)}.`)),
    retried.map((p) => h("li", {}, `${p.label || p.index + 1} needed ${p.attempts} attempts (re-measured automatically).`))),
  bad.length && ["completed", "incomplete", "failed", "cancelled"].includes(state.job.state)
    ? h("button", { id: "remeasure", class: "big primary" }, `Re-measure ${bad.length} failed point(s)`) : null);
  const rb = $("#remeasure");
  if (rb) {
    rb.onclick = () => guarded(() => {
      const spec = { ...state.job.spec, grid: { kind: "free", points: bad.map((p) => ({ x_mm: p.x_mm, y_mm: p.y_mm,
        label: p.label || `P${p.index + 1}` })) } };
      delete spec.point;
      return startJob(spec);
    });
  }
}

async function command(name) {
  if (!state.job) return;
  await guarded(async () => {
    state.job = await api("POST", `/api/v1/jobs/${state.job.id}/${name}`);
    renderRun();
  });
}

async function confirmPoint() {
  const job = state.job;
  if (!job || job.state !== "waiting_for_operator") return;
  $("#confirm").disabled = true;
  await guarded(async () => {
    // on the simulator the service's simulated operator places the detector on confirm
    await api("POST", `/api/v1/jobs/${job.id}/confirm`);
  });
  await guarded(refreshRun);
}

function renderLive() {
  const s = state.devices.default || Object.values(state.devices)[0];
  if (!s) return;
  $("#live-laser").textContent = s.laser_on ? "ON" : "off";
  $("#live-laser").className = s.laser_on ? "on" : "off";
  $("#live-mode").textContent = s.mode ?? "—";
  $("#live-theta").textContent = s.theta_rad != null ? `${(s.theta_rad * 180 / Math.PI).toFixed(3)}°` : "—";
  $("#live-battery").textContent = s.battery_pct != null ? `${s.battery_pct.toFixed(0)} %` : "—";
  $("#live-fault").textContent = s.fault || "none";
  const pill = $("#status-pill");
  const link = state.health && state.health.status === "degraded" ? " · link degraded" : "";
  pill.textContent = `${s.kind === "sim" ? "Simulator" : s.kind} · laser ${s.laser_on ? "ON" : "off"}${link}`;
  pill.title = state.health && state.health.reason ? state.health.reason : "";
  pill.className = `pill ${s.fault || link ? "bad" : "ok"}`;
}

async function poll() {
  try {
    state.devices = (await api("GET", "/api/v1/devices")).devices;
    state.health = await api("GET", "/api/v1/health");  // link state: ok, or degraded with the reason
    renderLive();
    if (document.body.dataset.screen === "run" && state.job) await refreshRun();
    if (document.body.dataset.screen === "live") await pollLive();
    await wake.update(state.job);
  } catch (_) { /* the service is restarting; keep trying */ }
}

function onDoc(doc) {
  if (doc.type === "live") onLiveDoc(doc);
  else if (doc.type === "job" && state.job && doc.job_id === state.job.id && document.body.dataset.screen === "run") {
    if (doc.state !== state.job.state || doc.points_done !== state.job.points_done) guarded(refreshRun);
  } else if (doc.type === "telemetry" && doc.theta_rad && doc.theta_rad.length) {
    const th = doc.theta_rad[doc.theta_rad.length - 1];
    $("#live-theta").textContent = `${(th * 180 / Math.PI).toFixed(3)}°`;
  } else if (doc.type === "psd" && doc.h_mm && doc.h_mm.length) {
    // live PSD readings (100 Hz): the newest one with the beam on the PSD moves the target
    let k = doc.h_mm.length - 1;
    while (k >= 0 && (doc.h_mm[k] == null || doc.v_mm[k] == null)) k--;
    if (k >= 0 && document.body.dataset.screen === "run") {
      state.lastPsd = { h_mm: doc.h_mm[k], v_mm: doc.v_mm[k], label: "live" };
      drawTarget($("#psd"), state.lastPsd);
      $("#psd-label").textContent = "(live)";
    }
  }
}

// ---- reports and settings --------------------------------------------------------------------
async function showReports() {
  const r = await api("GET", "/api/v1/ui/reports");
  const box = $("#reports");
  if (!r.reports.length) {
    fill(box, h("div", { class: "card" }, h("p", {}, "No reports on this machine yet."), h("p", { class: "note" },
      "Diagnosis: ", h("code", {}, "laseralign diagnose LOG.csv --model MODEL.json --out var/reports/diagnosis-NAME"),
      ". Localization feasibility maps appear here once they are written to docs/img/.")));
    return;
  }
  fill(box, r.reports.map((x) => h("div", { class: "card" },
    h("h3", {}, `${x.name} `, h("span", { class: "muted" }, `(${x.kind})`)),
    x.format === "json" ? h("a", { class: "button", href: x.url, target: "_blank" }, "Open report")
      : h("a", { href: x.url, target: "_blank" }, h("img", { class: "report-img", src: x.url, alt: x.name })))));
}

function showSettings() {
  loadSession().then((sess) => initSessionUi(sess, toast)).catch(() => {});
  $("#about").textContent = `Service ${state.config.version} · device ${state.config.device} · 3D view on this origin at ${state.config.viser_url}`;
}

function showView() {
  const f = $("#viser-frame"); // loaded on first visit only (the view's page is large)
  if (f.src === "about:blank" || !f.src.includes(state.config.viser_url)) f.src = state.config.viser_url;
}

function setUnits(u) {
  store.units = u;
  applyUnits();
  schedulePreview();
}

// ---- start ---------------------------------------------------------------------------------
async function main() {
  state.session = await loadSession();
  initSessionUi(state.session, toast);
  if (!state.session.role && state.session.beyond_loopback) {  // nothing can be read before signing in
    $$(".screen").forEach((s) => { s.hidden = s.id !== "screen-setup"; });
    return;
  }
  await schema.load();
  state.config = await api("GET", "/api/v1/ui/config");
  applySchema();
  $$("#nav button").forEach((b) => { b.onclick = () => go(b.dataset.screen); });
  $$("#templates button").forEach((b) => { b.onclick = () => selectTemplate(b.dataset.template); });
  $("#job-form").addEventListener("submit", (ev) => ev.preventDefault());
  $("#job-form").addEventListener("input", (ev) => {
    if (ev.target.dataset.len !== undefined) ev.target.dataset.mm = units.toMm(ev.target.value);
    schedulePreview();
  });
  $("#start-job").onclick = () => guarded(() => startJob(jobSpec(gridFromForm())));
  $("#confirm").onclick = confirmPoint;
  $("#pause").onclick = () => command("pause");
  $("#resume").onclick = () => command("resume");
  let armed = null;
  $("#cancel").onclick = () => {
    if (!armed) {
      $("#cancel").textContent = "Tap again to cancel";
      armed = setTimeout(() => { armed = null; $("#cancel").textContent = "Cancel job"; }, 4000);
      return;
    }
    clearTimeout(armed); armed = null; $("#cancel").textContent = "Cancel job";
    command("cancel");
  };
  $("#to-results").onclick = () => go("results");
  $$("#settings-units button").forEach((b) => { b.onclick = () => setUnits(b.dataset.units); });
  initResults({ go, toast, state });
  initTraces({ toast, state });
  initAssets({ toast, state });
  initLive({ toast, state, go, guarded, setUnits, applyUnits });
  // first run: choose the units once
  $$("#setup-units button").forEach((b) => { b.onclick = () => setUnits(b.dataset.units); });
  $("#setup-save").onclick = () => {
    if (!store.units) { toast("Choose the units first", true); return; }
    go("device");
  };
  applyUnits();
  openStream(onDoc);
  setInterval(poll, 700);
  poll();
  if (!store.units || !state.session.role) {
    $$(".screen").forEach((s) => { s.hidden = s.id !== "screen-setup"; });
  } else {
    go(store.jobId ? "run" : "device");
  }
}

main().catch((e) => toast(`Could not start the console: ${e.message}`, true));
export { download };
