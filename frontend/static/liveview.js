// Drawing the live levelling state (api_schema.live.LiveState): one tile per foot and the plan view of
// the feet with the transmitter (SVG). Pure rendering from a document: every label is a text node.
import { units } from "./api.js";
import { fill, h, svg } from "./dom.js";

// a value older than this many cycles (and at least STALE_MIN_S) is marked stale
export const STALE_CYCLES = 3;
export const STALE_MIN_S = 5;

export function staleAfterS(doc) {
  return Math.max(STALE_CYCLES * (doc.cycle_s || 0), STALE_MIN_S);
}

// which way the foot must go: "ok" inside the tolerance, "up" (shim it / raise it), "down" (lower it)
export function verdictOf(foot) {
  if (foot.state === "lost") return "lost";
  if (foot.deviation_mm == null || foot.in_tolerance == null) return "waiting";
  if (foot.in_tolerance) return "ok";
  return foot.deviation_mm < 0 || (foot.shim_mm || 0) > 0 ? "up" : "down";
}

const VERDICT = {
  ok: { icon: "✓", text: "in tolerance" },
  up: { icon: "▲", text: "raise: add shim" },
  down: { icon: "▼", text: "lower" },
  waiting: { icon: "…", text: "waiting for a reading" },
  lost: { icon: "✗", text: "no beam" },
};

// a height as the console prints it, with no sign on a value that rounds to zero ("-0.000 mm")
export function heightText(mm, signed = false) {
  if (mm == null || Number.isNaN(mm)) return "—";
  const digits = units.inch ? 5 : 3;
  return Number(units.fromMm(mm).toFixed(digits)) === 0 ? `${(0).toFixed(digits)} ${units.len()}`
    : units.height(mm, signed);
}

export function ageText(ageS, staleS) {
  if (ageS == null) return { text: "no reading yet", stale: false };
  const a = Math.max(ageS, 0);
  const t = a < 10 ? `${a.toFixed(1)} s ago` : a < 120 ? `${a.toFixed(0)} s ago` : `${(a / 60).toFixed(0)} min ago`;
  return a > staleS ? { text: `⚠ stale · ${t}`, stale: true } : { text: t, stale: false };
}

function tile(foot, staleS, ageS) {
  const v = verdictOf(foot);
  const age = ageText(ageS, staleS);
  const cls = ["tile", v, age.stale ? "stale" : ""].filter(Boolean).join(" ");
  return h("div", { class: cls, dataset: { label: foot.label, verdict: v, stale: age.stale ? "yes" : "no" } },
    h("div", { class: "tile-head" },
      h("span", { class: "tile-label" }, foot.label),
      h("span", { class: "tile-verdict", role: "img", "aria-label": VERDICT[v].text },
        h("span", { class: "arrow", "aria-hidden": "true" }, VERDICT[v].icon),
        h("span", { class: "verdict-text" }, VERDICT[v].text))),
    h("div", { class: "tile-shim" }, h("span", { class: "k" }, "Shim"),
      h("b", { "data-field": "shim" }, heightText(foot.shim_mm))),
    h("div", { class: "tile-dev" }, h("span", { class: "k" }, "Deviation"),
      h("b", { "data-field": "deviation" }, heightText(foot.deviation_mm, true))),
    h("div", { class: "tile-foot" },
      h("span", { "data-field": "age", class: age.stale ? "stale-text" : "" }, age.text),
      foot.soft_foot_mm != null ? h("span", { "data-field": "soft-foot" },
        `soft foot ${heightText(foot.soft_foot_mm, true)}`) : null));
}

// tiles of every foot; ageOf(foot) gives the age now (the document's age_s plus the time since it came)
export function renderTiles(box, doc, ageOf) {
  const staleS = staleAfterS(doc);
  box.classList.toggle("many", doc.feet.length > 4);
  fill(box, doc.feet.map((f) => tile(f, staleS, ageOf(f))));
}

// refresh only the ages (once a second between documents)
export function renderAges(box, doc, ageOf) {
  const staleS = staleAfterS(doc);
  doc.feet.forEach((f) => {
    const el = [...box.querySelectorAll(".tile")].find((t) => t.dataset.label === f.label);
    if (!el) return;
    const age = ageText(ageOf(f), staleS);
    const span = el.querySelector("[data-field=age]");
    span.textContent = age.text;
    span.className = age.stale ? "stale-text" : "";
    el.classList.toggle("stale", age.stale);
    el.dataset.stale = age.stale ? "yes" : "no";
  });
}

const COLOUR = { ok: "#1a7f37", up: "#cf222e", down: "#cf222e", waiting: "#9aa4b1", lost: "#9a6700" };

// convex hull of floor points (Andrew's monotone chain), counter-clockwise
function hull(points) {
  const p = [...points].sort((a, b) => a.x_mm - b.x_mm || a.y_mm - b.y_mm);
  const cross = (o, a, b) => (a.x_mm - o.x_mm) * (b.y_mm - o.y_mm) - (a.y_mm - o.y_mm) * (b.x_mm - o.x_mm);
  const half = (list) => list.reduce((acc, q) => {
    while (acc.length >= 2 && cross(acc[acc.length - 2], acc[acc.length - 1], q) <= 0) acc.pop();
    acc.push(q);
    return acc;
  }, []);
  const lower = half(p), upper = half(p.reverse());
  return lower.slice(0, -1).concat(upper.slice(0, -1));
}

// plan view: feet [{x_mm, y_mm, label, ...LiveFootState}], transmitter {x_mm, y_mm, heading_rad} or null;
// the foot read last gets the beam line
export function renderPlan(box, feet, transmitter, latest = null) {
  const pts = feet.map((f) => [f.x_mm, f.y_mm]);
  if (transmitter) pts.push([transmitter.x_mm, transmitter.y_mm]);
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 1);
  const pad = span * 0.18;
  const x0 = Math.min(...xs) - pad, y1 = Math.max(...ys) + pad;
  const w = Math.max(...xs) - Math.min(...xs) + 2 * pad, hgt = Math.max(...ys) - Math.min(...ys) + 2 * pad;
  const X = (x) => x - x0, Y = (y) => y1 - y; // y up on the floor, down in SVG
  const r = span * 0.035, font = span * 0.06;
  const items = [];
  if (transmitter && latest) {
    items.push(svg("line", { class: "beam", x1: X(transmitter.x_mm), y1: Y(transmitter.y_mm), x2: X(latest.x_mm),
      y2: Y(latest.y_mm), stroke: "#cf222e", "stroke-width": r * 0.25, "stroke-dasharray": `${r} ${r * 0.6}` }));
  }
  if (feet.length > 2) {  // the machine's outline: the convex hull of its feet
    items.push(svg("polygon", { points: hull(feet).map((f) => `${X(f.x_mm)},${Y(f.y_mm)}`).join(" "), fill: "#eef1f4",
      stroke: "#c8cfd8", "stroke-width": r * 0.15 }));
  }
  feet.forEach((f) => {
    const v = verdictOf(f);
    items.push(svg("g", { class: `foot ${v}`, dataset: { label: f.label } },
      svg("circle", { cx: X(f.x_mm), cy: Y(f.y_mm), r, fill: COLOUR[v] }),
      svg("text", { x: X(f.x_mm), y: Y(f.y_mm) - r * 1.4, "font-size": font, "text-anchor": "middle" },
        v === "waiting" ? f.label : `${f.label} ${VERDICT[v].icon}`)));
  });
  if (transmitter) {
    const a = transmitter.heading_rad || 0, tx = X(transmitter.x_mm), ty = Y(transmitter.y_mm), s = r * 1.6;
    const p = (k, ang) => `${tx + k * Math.cos(ang)},${ty - k * Math.sin(ang)}`;
    items.push(svg("g", { class: "transmitter" },
      svg("polygon", { points: [p(s, a), p(s * 0.7, a + 2.4), p(s * 0.7, a - 2.4)].join(" "), fill: "#8250df" }),
      svg("text", { x: tx, y: ty + s * 1.9, "font-size": font * 0.8, "text-anchor": "middle", fill: "#8250df" },
        "transmitter")));
  }
  fill(box, svg("svg", { viewBox: `0 0 ${w} ${hgt}`, class: "plan-svg", role: "img",
    "aria-label": `plan of ${feet.length} feet` }, svg("title", {}, "Plan view of the feet"), items));
}
