// HTTP and stream access to the laseralign API, the schema documents from /openapi.json,
// units. The console authenticates with its browser session (the login link's HttpOnly cookie);
// every write echoes the laseralign_csrf cookie in X-CSRF-Token. No token is kept in the page. No shape is copied by hand: limits, defaults and enums
// come from the api_schema models that /openapi.json exports.

localStorage.removeItem("laseralign.token"); // a token pasted by an older console: not kept in clear

export function cookie(name) {
  const m = document.cookie.split("; ").find((c) => c.startsWith(`${name}=`));
  return m ? decodeURIComponent(m.slice(name.length + 1)) : "";
}

export const store = {
  get units() { return localStorage.getItem("laseralign.units") || ""; },
  set units(v) { localStorage.setItem("laseralign.units", v); },
  get jobId() { const v = localStorage.getItem("laseralign.job"); return v ? Number(v) : null; },
  set jobId(v) { localStorage.setItem("laseralign.job", String(v)); },
};

export class ApiError extends Error {
  constructor(status, detail) {
    super(typeof detail === "string" ? detail : formatDetail(detail));
    this.status = status;
  }
}

function formatDetail(detail) {
  if (Array.isArray(detail)) {
    return detail.map((d) => `${(d.loc || []).slice(1).join(".")}: ${d.msg}`).join("; ");
  }
  return JSON.stringify(detail);
}

export async function api(method, path, body) {
  const headers = {};
  if (method !== "GET") headers["X-CSRF-Token"] = cookie("laseralign_csrf");
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const r = await fetch(path, { method, headers, credentials: "same-origin",
    body: body === undefined ? undefined : JSON.stringify(body) });
  if (!r.ok) {
    let detail = r.statusText;
    try { detail = (await r.json()).detail; } catch (_) { /* not JSON */ }
    if (r.status === 401) detail = `${detail}. Sign in with the login link that laseralign serve printed.`;
    throw new ApiError(r.status, detail);
  }
  const type = r.headers.get("content-type") || "";
  return type.includes("json") ? r.json() : r.text();
}

// ---- /openapi.json: the exported api_schema models ------------------------------------------
export const schema = {
  doc: null,
  async load() { this.doc = await api("GET", "/openapi.json"); return this.doc; },
  model(name) { return this.doc.components.schemas[name]; },
  resolve(s) {
    if (s && s.$ref) return this.model(s.$ref.split("/").pop());
    return s;
  },
  // a property of a model, with anyOf [X, null] unwrapped
  prop(model, name) {
    let p = this.model(model).properties[name];
    if (p && p.anyOf) p = { ...p, ...p.anyOf.find((x) => x.type !== "null") };
    return this.resolve(p);
  },
  hasPath(path, method = "post") { return !!(this.doc.paths[path] && this.doc.paths[path][method]); },
  requestSchema(path, method = "post") {
    const op = this.doc.paths[path][method];
    const c = op.requestBody && op.requestBody.content["application/json"];
    return c ? this.resolve(c.schema) : null;
  },
  enumOf(model, name) { const p = this.prop(model, name); return p.enum || (p.const ? [p.const] : []); },
  gridKinds() {
    const g = this.prop("JobCreate", "grid");
    const one = g.oneOf || (g.anyOf && g.anyOf.find((x) => x.oneOf).oneOf) || [];
    return one.map((r) => this.resolve(r).properties.kind.const);
  },
};

// ---- units: chosen once (Settings), mm or inch; slopes in um/m or mils per foot ---------------
const MM_PER_IN = 25.4;
export const units = {
  get inch() { return store.units === "in"; },
  len() { return this.inch ? "in" : "mm"; },
  // coordinates and spacings
  fromMm(mm) { return this.inch ? mm / MM_PER_IN : mm; },
  toMm(v) { return this.inch ? Number(v) * MM_PER_IN : Number(v); },
  coord(mm) { return mm == null ? "—" : `${this.fromMm(mm).toFixed(this.inch ? 2 : 0)} ${this.len()}`; },
  // heights, deviations, flatness
  height(mm, signed = false) {
    if (mm == null || Number.isNaN(mm)) return "—";
    const v = this.fromMm(mm);
    const s = v.toFixed(this.inch ? 5 : 3);
    return `${signed && v > 0 ? "+" : ""}${s} ${this.len()}`;
  },
  heightValue(mm) { return this.fromMm(mm); },
  // a slope given in mm per m: um/m (1 mm/m = 1000 um/m) or mils per foot (1 mm/m = 12 mil/ft)
  slope(mmPerM) {
    if (mmPerM == null) return "—";
    return this.inch ? `${(mmPerM * 12).toFixed(3)} mil/ft` : `${(mmPerM * 1000).toFixed(1)} µm/m`;
  },
};

// ---- live documents ---------------------------------------------------------------------------
export function openStream(onDoc) {
  let ws = null;
  let closed = false;
  const connect = () => {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    ws = new WebSocket(`${proto}://${location.host}/api/v1/stream`);
    ws.onmessage = (ev) => { try { onDoc(JSON.parse(ev.data)); } catch (_) { /* ignore */ } };
    ws.onclose = () => { if (!closed) setTimeout(connect, 1000); };
  };
  connect();
  return { close() { closed = true; if (ws) ws.close(); } };
}

export function download(name, text, type = "text/csv") {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type }));
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}
