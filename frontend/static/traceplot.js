// Trace charts of the console (alignment traces, step capture) on uPlot, vendored in
// /ui/vendor/uPlot.iife.min.js and loaded as its own script file before the modules (no CDN, no
// inline script, so it runs under a strict Content-Security-Policy). Drag across a chart to zoom
// into a time range, double-click to zoom back out; the legend shows the values under the cursor.
// The chart's current x range is mirrored on its host element as data-x-min / data-x-max (s).

const charts = new WeakMap(); // host element -> uPlot
const groups = new Map(); // group name -> Set of uPlot sharing cursor and zoom (the three charts of a point)

function uPlotLib() {
  if (!window.uPlot) throw new Error("the trace plotter (vendor/uPlot.iife.min.js) did not load");
  return window.uPlot;
}

// dashed vertical marker (the setpoint step) and a shaded band (the captured range), drawn on
// uPlot's own canvas after the series
function overlays(u) {
  const o = u.laseralign || {};
  const { ctx, bbox } = u;
  ctx.save();
  if (o.band) {
    const a = Math.max(bbox.left, u.valToPos(o.band[0], "x", true));
    const b = Math.min(bbox.left + bbox.width, u.valToPos(o.band[1], "x", true));
    if (b > a) { ctx.fillStyle = "rgba(31,111,235,0.10)"; ctx.fillRect(a, bbox.top, b - a, bbox.height); }
  }
  if (o.marker != null) {
    const x = u.valToPos(o.marker, "x", true);
    if (x >= bbox.left && x <= bbox.left + bbox.width) {
      ctx.strokeStyle = "#bf8700"; ctx.setLineDash([4, 3]); ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(x, bbox.top); ctx.lineTo(x, bbox.top + bbox.height); ctx.stroke();
    }
  }
  ctx.restore();
}

const fmt = (v, digits) => (v == null || !isFinite(v) ? "—" : v.toFixed(digits));

// host: an empty element; x: times (s, ascending); series: [{y[], label, colour}] sharing x.
// options: ylabel, marker (s), band [t0, t1] (s), onZoom(t0, t1) after each zoom or reset, group:
// charts of one group move their cursor together and zoom together.
export function linePlot(host, x, series, { ylabel = "", marker = null, band = null, onZoom = null, group = null } = {}) {
  const old = charts.get(host);
  if (old) { old.destroy(); charts.delete(host); groups.forEach((g) => g.delete(old)); }
  host.replaceChildren();
  if (!x.length || !series.length) {
    const p = document.createElement("p");
    p.className = "muted no-data";
    p.textContent = "no data";
    host.append(p);
    delete host.dataset.xMin; delete host.dataset.xMax;
    return null;
  }
  const width = () => Math.max(280, host.clientWidth || 600);
  const opts = {
    width: width(),
    height: 190,
    scales: { x: { time: false } },
    cursor: { drag: { x: true, y: false, setScale: true }, ...(group ? { sync: { key: group } } : {}) },
    axes: [{ label: "t (s)", size: 44 }, { label: ylabel, size: 60 }],
    series: [{ label: "t (s)", value: (u, v) => fmt(v, 3) },
      ...series.map((s) => ({ label: s.label, stroke: s.colour, width: 1.6, value: (u, v) => fmt(v, 4) }))],
    hooks: {
      draw: [overlays],
      setScale: [(u, key) => {
        if (key !== "x") return;
        const { min, max } = u.scales.x;
        host.dataset.xMin = String(min);
        host.dataset.xMax = String(max);
        if (!u.laseralign || !u.laseralign.ready) return;
        if (onZoom) onZoom(min, max);
        if (group) {
          for (const other of groups.get(group) || []) {
            const o = other.scales.x;
            if (other !== u && (o.min !== min || o.max !== max)) other.setScale("x", { min, max });
          }
        }
      }],
    },
  };
  const u = new (uPlotLib())(opts, [x, ...series.map((s) => s.y.map((v) => (v == null || !isFinite(v) ? null : v)))],
    host);
  u.laseralign = { marker, band, ready: true };
  charts.set(host, u);
  if (group) { if (!groups.has(group)) groups.set(group, new Set()); groups.get(group).add(u); }
  if (!host.dataset.resizeWatched && window.ResizeObserver) {
    host.dataset.resizeWatched = "1";
    new ResizeObserver(() => {
      const c = charts.get(host);
      if (c && host.clientWidth && Math.abs(c.width - host.clientWidth) > 2) c.setSize({ width: width(), height: 190 });
    }).observe(host);
  }
  return u;
}

// move the shaded band of the chart in host (no new chart, the zoom is kept)
export function setBand(host, band) {
  const u = charts.get(host);
  if (!u) return;
  u.laseralign.band = band;
  u.redraw(false);
}
