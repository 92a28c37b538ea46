// Traces for tuning: the full-rate alignment trace of each point with rise, overshoot and settling
// of its final setpoint step; and a trigger-style capture (step a setpoint on the simulated
// reference rig, capture, show the metrics, export the captured range).
import { api, download, store } from "./api.js";
import { fill, h } from "./dom.js";
import { linePlot, setBand } from "./traceplot.js";

const $ = (sel) => document.querySelector(sel);
let ctx = null;
let capture = null; // the captured step response
let jobId = null;

const METRICS = [
  ["rise_s", "Rise 10–90 %", (v) => `${(v * 1000).toFixed(1)} ms`],
  ["overshoot_pct", "Overshoot", (v) => `${v.toFixed(2)} %`],
  ["settling_s", "Settling (2 %)", (v) => `${(v * 1000).toFixed(0)} ms`],
  ["settling_50urad_s", "Settling (±50 µrad)", (v) => `${(v * 1000).toFixed(0)} ms`],
  ["sse_mm_per_m", "Steady-state error", (v) => `${v.toFixed(4)} mm/m`],
  ["peak_voltage_v", "Peak voltage", (v) => `${v.toFixed(2)} V`],
  ["itae", "ITAE", (v) => v.toExponential(3)],
];

function metricsNodes(m) {
  if (!m) return [h("div", {}, "No setpoint step to evaluate in this trace.")];
  return METRICS.map(([k, label, f]) => h("div", { dataset: { metric: k } }, label, h("b", {}, m[k] == null ? "—" : f(m[k]))));
}

export function initTraces(c) {
  ctx = c;
  $("#trace-load").onclick = () => showPoint().catch((e) => ctx.toast(e.message, true));
  $("#cap-run").onclick = () => runCapture().catch((e) => ctx.toast(e.message, true));
  $("#cap-metrics").onclick = () => rangeMetrics().catch((e) => ctx.toast(e.message, true));
  $("#cap-export").onclick = exportRange;
}

export async function showTraces(id) {
  jobId = id || store.jobId;
  const sel = $("#trace-point");
  if (!jobId) { fill(sel, h("option", {}, "no job")); return; }
  const pts = await api("GET", `/api/v1/jobs/${jobId}/points`);
  fill(sel, pts.filter((p) => p.state !== "pending")
    .map((p) => h("option", { value: p.index }, `${p.label || p.index + 1} (${p.state})`)));
  if (sel.options.length) await showPoint();
}

const mrad = (a) => a.map((v) => (v == null ? null : v * 1000));

async function showPoint() {
  const k = Number($("#trace-point").value);
  const a = await api("GET", `/api/v1/ui/jobs/${jobId}/alignment?point=${k}`);
  const t = a.telemetry.t_s;
  const mark = a.step ? a.step.t_step_s : null;
  linePlot($("#trace-theta"), t, [
    { y: mrad(a.telemetry.theta_rad), label: "θ (mrad)", colour: "#0b5cad" },
    { y: mrad(a.telemetry.theta_ref_rad), label: "θ_ref (mrad)", colour: "#bf8700" }],
  { ylabel: "mrad", marker: mark, group: "point" });
  linePlot($("#trace-drive"), t, [
    { y: a.telemetry.voltage_v, label: "voltage (V)", colour: "#8250df" },
    { y: a.telemetry.current_a, label: "current (A)", colour: "#1a7f37" }], { ylabel: "V, A", marker: mark, group: "point" });
  linePlot($("#trace-psd"), a.psd ? a.psd.t_arrival_s : [],
    a.psd ? [{ y: a.psd.h_mm, label: "PSD h (mm)", colour: "#cf222e" }] : [], { ylabel: "mm", marker: mark, group: "point" });
  fill($("#trace-metrics"), metricsNodes(a.metrics));
}

async function runCapture() {
  const step = Number($("#cap-step").value) / 1000;
  const dur = Number($("#cap-dur").value);
  capture = await api("GET", `/api/v1/sim/step-response?step_rad=${step}&duration_s=${dur}`);
  $("#cap-from").value = 0;
  $("#cap-to").value = capture.t_s[capture.t_s.length - 1].toFixed(3);
  // zooming the chart (drag across it) picks the range; double-click goes back to the whole capture
  linePlot($("#cap-theta"), capture.t_s, [
    { y: mrad(capture.theta_rad), label: "θ (mrad)", colour: "#0b5cad" },
    { y: capture.t_s.map(() => capture.step_rad * 1000), label: "θ_ref (mrad)", colour: "#bf8700" }],
  { ylabel: "mrad", band: [0, capture.t_s[capture.t_s.length - 1]], onZoom: (t0, t1) => {
    $("#cap-from").value = t0.toFixed(3);
    $("#cap-to").value = t1.toFixed(3);
    setBand($("#cap-theta"), [t0, t1]);
  } });
  await rangeMetrics();
}

function rangeIdx() {
  const t0 = Number($("#cap-from").value), t1 = Number($("#cap-to").value);
  const idx = capture.t_s.map((t, i) => [t, i]).filter(([t]) => t >= t0 - 1e-9 && t <= t1 + 1e-9).map(([, i]) => i);
  return { t0, t1, idx };
}

async function rangeMetrics() {
  if (!capture) { ctx.toast("Capture a step first", true); return; }
  const { t0, t1, idx } = rangeIdx();
  setBand($("#cap-theta"), [t0, t1]);
  const pick = (a) => idx.map((i) => a[i]);
  const m = await api("POST", "/api/v1/ui/step-metrics", { t_s: pick(capture.t_s), theta_rad: pick(capture.theta_rad),
    theta_ref_final_rad: capture.step_rad, theta0_rad: 0, voltage_v: pick(capture.voltage_v), t_step_s: 0 });
  fill($("#cap-out"), metricsNodes(m));
}

function exportRange() {
  if (!capture) { ctx.toast("Capture a step first", true); return; }
  const { idx } = rangeIdx();
  const rows = ["t_s,theta_rad,theta_ref_rad,voltage_v,current_a"].concat(idx.map((i) =>
    [capture.t_s[i], capture.theta_rad[i], capture.step_rad, capture.voltage_v[i], capture.current_a[i]].join(",")));
  download(`capture-step-${capture.step_rad}rad.csv`, rows.join("\n") + "\n");
}
