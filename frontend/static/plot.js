// Canvas drawings of the console: the grid preview, the PSD target, the deviation heat map with
// its colour scale, the flatness trend. Plain canvas, no library (works offline). Trace charts:
// traceplot.js (uPlot).

function setup(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || canvas.width;
  const h = canvas.clientHeight || canvas.height;
  canvas.width = Math.round(w * dpr);
  canvas.height = Math.round(h * dpr);
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  ctx.font = "13px system-ui, sans-serif";
  return { ctx, w, h };
}

// a frame that maps floor coordinates (mm) into the canvas with equal scales, y up
function floorFrame(xs, ys, w, h, pad = 28) {
  let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  const span = Math.max(x1 - x0, y1 - y0, 1);
  x0 -= span * 0.05; x1 += span * 0.05; y0 -= span * 0.05; y1 += span * 0.05;
  const s = Math.min((w - 2 * pad) / Math.max(x1 - x0, 1e-9), (h - 2 * pad) / Math.max(y1 - y0, 1e-9));
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  return { s, cx, cy, X: (x) => w / 2 + (x - cx) * s, Y: (y) => h / 2 - (y - cy) * s, x0, x1, y0, y1 };
}

const STATE_COLOURS = { pending: "#9aa4b1", measuring: "#1f6feb", measured: "#1a7f37", failed: "#cf222e",
  skipped: "#bf8700" };

// points [{x_mm, y_mm, label, state?}], transmitter {x_mm, y_mm, heading_rad} or null
export function drawPoints(canvas, points, transmitter, current = null) {
  const { ctx, w, h } = setup(canvas);
  if (!points.length) return;
  const xs = points.map((p) => p.x_mm), ys = points.map((p) => p.y_mm);
  if (transmitter) { xs.push(transmitter.x_mm); ys.push(transmitter.y_mm); }
  const f = floorFrame(xs, ys, w, h);
  ctx.strokeStyle = "#c8cfd8";
  ctx.beginPath();
  points.forEach((p, i) => (i ? ctx.lineTo(f.X(p.x_mm), f.Y(p.y_mm)) : ctx.moveTo(f.X(p.x_mm), f.Y(p.y_mm))));
  ctx.stroke();
  const r = points.length > 60 ? 4 : 8;
  points.forEach((p, i) => {
    ctx.fillStyle = STATE_COLOURS[p.state || "pending"];
    ctx.beginPath();
    ctx.arc(f.X(p.x_mm), f.Y(p.y_mm), i === current ? r + 5 : r, 0, 2 * Math.PI);
    ctx.fill();
    if (i === current) { ctx.strokeStyle = "#111"; ctx.lineWidth = 3; ctx.stroke(); ctx.lineWidth = 1; }
    if (points.length <= 60) {
      ctx.fillStyle = "#222";
      ctx.fillText(p.label || String(i + 1), f.X(p.x_mm) + r + 2, f.Y(p.y_mm) - r - 2);
    }
  });
  if (transmitter) {
    const tx = f.X(transmitter.x_mm), ty = f.Y(transmitter.y_mm), a = transmitter.heading_rad || 0;
    ctx.fillStyle = "#8250df";
    ctx.beginPath();
    ctx.moveTo(tx + 14 * Math.cos(a), ty - 14 * Math.sin(a));
    ctx.lineTo(tx + 9 * Math.cos(a + 2.4), ty - 9 * Math.sin(a + 2.4));
    ctx.lineTo(tx + 9 * Math.cos(a - 2.4), ty - 9 * Math.sin(a - 2.4));
    ctx.fill();
    ctx.fillText("transmitter", tx + 12, ty + 16);
  }
}

// the PSD face (thesis detector: 10 mm x 10 mm) with a crosshair and the spot at (h, v) in mm
export function drawTarget(canvas, spot, halfMm = 5) {
  const { ctx, w, h } = setup(canvas);
  const s = Math.min(w, h) / 2 - 10, cx = w / 2, cy = h / 2;
  ctx.fillStyle = "#101820";
  ctx.fillRect(cx - s, cy - s, 2 * s, 2 * s);
  ctx.strokeStyle = "#3c5a73";
  for (const k of [0.25, 0.5, 0.75, 1]) {
    ctx.beginPath(); ctx.arc(cx, cy, s * k, 0, 2 * Math.PI); ctx.stroke();
  }
  ctx.beginPath(); ctx.moveTo(cx - s, cy); ctx.lineTo(cx + s, cy); ctx.moveTo(cx, cy - s); ctx.lineTo(cx, cy + s);
  ctx.stroke();
  ctx.fillStyle = "#9fb3c8";
  ctx.fillText(`±${halfMm} mm`, cx - s + 6, cy - s + 16);
  if (spot && spot.h_mm != null && spot.v_mm != null) {
    const x = cx + Math.max(-1, Math.min(1, spot.h_mm / halfMm)) * s;
    const y = cy - Math.max(-1, Math.min(1, spot.v_mm / halfMm)) * s;
    const g = ctx.createRadialGradient(x, y, 0, x, y, 16);
    g.addColorStop(0, "rgba(255,60,40,1)"); g.addColorStop(1, "rgba(255,60,40,0)");
    ctx.fillStyle = g;
    ctx.beginPath(); ctx.arc(x, y, 16, 0, 2 * Math.PI); ctx.fill();
  } else {
    ctx.fillStyle = "#9fb3c8";
    ctx.fillText("no spot", cx + 8, cy + 18);
  }
}

// diverging colour map: blue (low) - white - red (high), t in [0, 1]
export function colour(t) {
  t = Math.max(0, Math.min(1, t));
  const lo = [33, 102, 172], mid = [247, 247, 247], hi = [178, 24, 43];
  const [a, b, u] = t < 0.5 ? [lo, mid, t * 2] : [mid, hi, (t - 0.5) * 2];
  const c = a.map((v, i) => Math.round(v + (b[i] - v) * u));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

// heat map of deviations (inverse-distance interpolation between measured points) and a colour
// scale labelled with fmt(value in mm). ``marks``: points drawn as crosses (excluded, no value).
// Returns hit(px, py): the index in pts or marks ({kind, i}) of the point nearest a tap, or null.
export function drawHeatMap(canvas, pts, fmt, marks = []) {  // fmt(mm) -> label, fmt.unit: its unit
  const { ctx, w, h } = setup(canvas);
  if (pts.length < 1) return () => null;
  const barW = 96;
  const all = pts.concat(marks);
  const f = floorFrame(all.map((p) => p.x_mm), all.map((p) => p.y_mm), w - barW, h);
  const vals = pts.map((p) => p.dev_mm);
  const lim = Math.max(...vals.map(Math.abs), 1e-9);
  const cell = 6;
  for (let py = 0; py < h; py += cell) {
    for (let px = 0; px < w - barW; px += cell) {
      const x = f.cx + (px + cell / 2 - (w - barW) / 2) / f.s;
      const y = f.cy - (py + cell / 2 - h / 2) / f.s;
      if (x < f.x0 || x > f.x1 || y < f.y0 || y > f.y1) continue;
      let num = 0, den = 0, exact = null;
      for (const p of pts) {
        const d2 = (p.x_mm - x) ** 2 + (p.y_mm - y) ** 2;
        if (d2 < 1e-6) { exact = p.dev_mm; break; }
        const wgt = 1 / (d2 * d2);
        num += wgt * p.dev_mm; den += wgt;
      }
      const v = exact != null ? exact : num / den;
      ctx.fillStyle = colour(0.5 + v / (2 * lim));
      ctx.fillRect(px, py, cell, cell);
    }
  }
  for (const p of pts) {
    ctx.fillStyle = "#111";
    ctx.beginPath(); ctx.arc(f.X(p.x_mm), f.Y(p.y_mm), 4, 0, 2 * Math.PI); ctx.fill();
    if (all.length <= 40) ctx.fillText(p.label, f.X(p.x_mm) + 6, f.Y(p.y_mm) - 6);
  }
  ctx.strokeStyle = "#111"; ctx.lineWidth = 2.5;
  for (const p of marks) {
    const X = f.X(p.x_mm), Y = f.Y(p.y_mm);
    ctx.beginPath(); ctx.moveTo(X - 7, Y - 7); ctx.lineTo(X + 7, Y + 7); ctx.moveTo(X + 7, Y - 7); ctx.lineTo(X - 7, Y + 7);
    ctx.stroke();
    if (all.length <= 40) { ctx.fillStyle = "#555"; ctx.fillText(p.label, X + 9, Y - 7); }
  }
  ctx.lineWidth = 1;
  // colour scale
  const bx = w - barW + 14, by = 20, bh = h - 40;
  for (let i = 0; i < bh; i++) {
    ctx.fillStyle = colour(1 - i / bh);
    ctx.fillRect(bx, by + i, 18, 1);
  }
  ctx.strokeStyle = "#333"; ctx.strokeRect(bx, by, 18, bh);
  ctx.fillStyle = "#111";
  ctx.fillText(fmt.unit, bx, by - 6);
  for (const k of [1, 0.5, 0, -0.5, -1]) {
    const y = by + (1 - (k + 1) / 2) * bh;
    ctx.fillText(fmt(k * lim), bx + 22, y + 4);
  }
  return (px, py) => {
    let best = null, bestD = 40 * 40;  // a fingertip: within 40 px
    all.forEach((p, i) => {
      const d2 = (f.X(p.x_mm) - px) ** 2 + (f.Y(p.y_mm) - py) ** 2;
      if (d2 < bestD) { bestD = d2; best = i < pts.length ? { kind: "pt", i } : { kind: "mark", i: i - pts.length }; }
    });
    return best;
  };
}

// flatness over time: one marker per job, [{label, value_mm, passed}], tolerance line, fmt(mm) labels
export function drawTrend(canvas, items, fmt, tolerance_mm = null) {
  const { ctx, w, h } = setup(canvas);
  const L = 78, R = 14, T = 16, B = 34;
  const vals = items.map((it) => it.value_mm).filter((v) => v != null);
  if (!vals.length) { ctx.fillText("no measured jobs yet", w / 2 - 60, h / 2); return; }
  let y1 = Math.max(...vals, tolerance_mm || 0) * 1.15 || 1;
  const y0 = 0;
  const X = (i) => L + (items.length === 1 ? 0.5 : i / (items.length - 1)) * (w - L - R);
  const Y = (v) => T + (1 - (v - y0) / (y1 - y0)) * (h - T - B);
  ctx.strokeStyle = "#d0d7de"; ctx.fillStyle = "#555";
  for (let k = 0; k <= 4; k++) {
    const v = y0 + (y1 - y0) * k / 4;
    ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(w - R, Y(v)); ctx.stroke();
    ctx.fillText(fmt(v), 4, Y(v) + 4);
  }
  if (tolerance_mm) {
    ctx.strokeStyle = "#cf222e"; ctx.setLineDash([6, 4]);
    ctx.beginPath(); ctx.moveTo(L, Y(tolerance_mm)); ctx.lineTo(w - R, Y(tolerance_mm)); ctx.stroke();
    ctx.setLineDash([]); ctx.fillStyle = "#cf222e"; ctx.fillText("tolerance", w - R - 64, Y(tolerance_mm) - 5);
  }
  ctx.strokeStyle = "#0b5cad"; ctx.lineWidth = 2; ctx.beginPath();
  let pen = false;
  items.forEach((it, i) => {
    if (it.value_mm == null) { pen = false; return; }
    if (pen) ctx.lineTo(X(i), Y(it.value_mm)); else ctx.moveTo(X(i), Y(it.value_mm));
    pen = true;
  });
  ctx.stroke(); ctx.lineWidth = 1;
  items.forEach((it, i) => {
    ctx.fillStyle = "#555";
    ctx.fillText(it.label, Math.min(Math.max(X(i) - 20, 0), w - 60), h - 10);
    if (it.value_mm == null) return;
    ctx.fillStyle = it.passed === false ? "#cf222e" : it.passed ? "#1a7f37" : "#0b5cad";
    ctx.beginPath(); ctx.arc(X(i), Y(it.value_mm), 6, 0, 2 * Math.PI); ctx.fill();
  });
}
