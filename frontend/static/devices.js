// The Device screen: one card per device pair (transmitter + its detectors), from GET /api/v1/devices
// and the link states of GET /api/v1/health. A pair lists every detector ("detectors": [...], issue 13);
// a service that still reports one "detector" shows that one.
import { api, schema } from "./api.js";
import { fill, h } from "./dom.js";

const $ = (sel) => document.querySelector(sel);
const LINK_TEXT = { connected: "connected", connecting: "connecting", reconnecting: "reconnecting", stalled: "stalled",
  disconnected: "not connected" };

const kv = (k, v) => h("div", { class: "kv" }, h("span", {}, k), h("b", {}, v));

// the detectors of one pair, each with its link health (same order: detector 0 first)
export function detectorsOf(status, health) {
  const list = Array.isArray(status.detectors) && status.detectors.length ? status.detectors
    : (status.detector ? [status.detector] : []);
  const links = health && Array.isArray(health.detectors) && health.detectors.length ? health.detectors
    : (health && health.detector ? [health.detector] : []);
  return list.map((d, i) => ({ ...d, index: d.index ?? i, name: d.name || (i === 0 ? "det" : `det${i}`),
    link: links[i] || null }));
}

function detectorRow(d) {
  const link = d.link ? d.link.state : (d.connected ? "connected" : "disconnected");
  const ok = link === "connected";
  const bits = [d.placed ? "placed" : "not placed",
    d.battery_pct != null ? `battery ${d.battery_pct.toFixed(0)} %` : null, d.fault ? `fault: ${d.fault}` : null]
    .filter(Boolean).join(" · ");
  return h("li", { class: "detector", dataset: { detector: String(d.index) } },
    h("b", {}, `Detector ${d.index + 1} `), h("span", { class: "muted" }, `(${d.name}) `),
    h("span", { class: `state ${ok ? "completed" : "failed"}` }, `${ok ? "✓" : "✗"} ${LINK_TEXT[link] || link}`),
    h("div", { class: "note" }, bits),
    d.link && !ok && d.link.reason ? h("div", { class: "note" }, d.link.reason) : null);
}

export async function showDevice({ state, toast, guarded }) {
  const [d, health] = await Promise.all([api("GET", "/api/v1/devices"),
    api("GET", "/api/v1/health").catch(() => null)]);
  state.devices = d.devices;
  fill($("#device-list"), Object.entries(d.devices).map(([name, s]) => {
    const dets = detectorsOf(s, health && health.devices ? health.devices[name] : null);
    return h("div", { class: "card device", dataset: { device: name } },
      h("h3", {}, `${name} `, h("span", { class: `state ${s.connected ? "completed" : "failed"}` },
        s.connected ? "connected" : "not connected")),
      kv("Kind", s.kind === "sim" ? "Simulator" : (s.kind || "?")), kv("Laser", s.laser_on ? "ON" : "off"),
      kv("Motor", s.mode ?? "—"), kv("Battery", s.battery_pct != null ? `${s.battery_pct.toFixed(0)} %` : "—"),
      kv("Fault", s.fault || "none"),
      h("h4", {}, `${dets.length} detector${dets.length === 1 ? "" : "s"}`),
      h("ul", { class: "detectors" }, dets.map(detectorRow)));
  }));
  const c = $("#connect");
  const path = "/api/v1/devices/connect";
  if (schema.hasPath(path)) {
    const req = schema.requestSchema(path);
    const fields = Object.entries((req && req.properties) || { url: { type: "string" } })
      .filter(([, p]) => (p.type || (p.anyOf && p.anyOf[0].type)) === "string");
    fill(c, h("h3", {}, "Connect a device"),
      h("p", { class: "note" }, '"sim" or a serial URL (for example /dev/ttyUSB0 or socket://host:port).'),
      fields.map(([k, p]) => h("label", { class: "field" }, p.title || k,
        h("input", { name: k, placeholder: p.default ?? "sim" }))),
      h("button", { id: "connect-go", class: "big primary" }, "Connect"));
    $("#connect-go").onclick = () => guarded(async () => {
      const body = {};
      fields.forEach(([k]) => { const v = c.querySelector(`[name=${k}]`).value; if (v) body[k] = v; });
      await api("POST", path, body);
      toast("Connected");
      await showDevice({ state, toast, guarded });
    });
  } else {
    fill(c, h("h3", {}, "Connect a device"), h("p", {}, "The service is using ", h("b", {}, state.config.device),
      ". To connect a transmitter on a serial URL, restart the service with ",
      h("code", {}, "laseralign serve --device URL"), " (for example ", h("code", {}, "--device /dev/ttyUSB0"), ")."));
  }
}
