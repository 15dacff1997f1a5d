// strongarm designer page: the two canvases, the root locus with its draggable poles and the
// two-delay map with its draggable point (loaded before app.js, whose state S and helpers they use;
// plain JS, no build step).  Each draws its heavy answer into an offscreen canvas once per reply and
// the current point (poles, (d1, d2)) on top of it at every slider event.
"use strict";

// ------------------------------------------------------------------ root locus (canvas, draggable poles)
function requestLocus() {
  const key = $("locus-key").value;
  if (!key) return;
  const t = tun(key);
  S.heavyFor.locus = heavyInputs("locus");
  S.inflight.locus = send("locus", { key, lo: t.min, hi: t.max, points: 200, scale: t.scale });
}

function view(canvas, xs, ys, pad = 36) {
  let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  if (!(x1 > x0)) { x0 -= 1; x1 += 1; } if (!(y1 > y0)) { y0 -= 1; y1 += 1; }
  const mx = 0.06 * (x1 - x0), my = 0.06 * (y1 - y0); x0 -= mx; x1 += mx; y0 -= my; y1 += my;
  const W = canvas.width, H = canvas.height;
  return {
    x0, x1, y0, y1, pad,
    px: (x) => pad + (W - pad - 8) * (x - x0) / (x1 - x0),
    py: (y) => H - pad + (pad + 8 - H) * (y - y0) / (y1 - y0),
    ix: (p) => x0 + (p - pad) * (x1 - x0) / (W - pad - 8),
    iy: (q) => y0 + (q - H + pad) * (y1 - y0) / (pad + 8 - H),
  };
}

function axes(ctx, v, xl, yl) {
  const c = ctx.canvas; ctx.strokeStyle = "#999"; ctx.fillStyle = "#444"; ctx.font = "10px sans-serif"; ctx.lineWidth = 1;
  ctx.strokeRect(v.pad, 8, c.width - v.pad - 8, c.height - v.pad - 8);
  for (let i = 0; i <= 4; i++) {
    const x = v.x0 + (v.x1 - v.x0) * i / 4, y = v.y0 + (v.y1 - v.y0) * i / 4;
    ctx.fillText(fmt(x, 3), v.px(x) - 12, c.height - v.pad + 12);
    ctx.fillText(fmt(y, 3), 2, v.py(y) + 3);
  }
  ctx.fillText(xl, c.width / 2 - 20, c.height - 4);
  ctx.save(); ctx.translate(10, c.height / 2); ctx.rotate(-Math.PI / 2); ctx.fillText(yl, -20, 0); ctx.restore();
}

function drawLocus() {  // the locus into an offscreen canvas (again only when its view changes); the poles on top
  const cv = $("locus"), ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height);
  const L = S.locus; if (!L) { S.locusBg = null; return; }
  const pts = []; for (const r of L.roots) for (const z of r) pts.push(z);
  const ca = curAnalysis(), cur = (ca && ca.poles) || [];
  const note = ca && ca.delay && Object.values(ca.delay.configured_delays_s || {}).some(v => v > 0)
    ? "the configured delays are non-zero: infinitely many poles, no root locus (see the delay map)"
    : "Drag a red pole along the locus to set the gain.";
  setLine("note-locus", note);
  const all = pts.concat(cur);
  // clip the view to where the poles are: the locus may run off to large |s|
  const re = all.map(z => z[0]), im = all.map(z => z[1]);
  const q = (a, f) => { const s = [...a].sort((x, y) => x - y); return s[Math.min(s.length - 1, Math.max(0, Math.round(f * (s.length - 1))))]; };
  const v = view(cv, [q(re, 0.02), q(re, 0.98), 0, ...cur.map(z => z[0])], [q(im, 0.02), q(im, 0.98), ...cur.map(z => z[1])]);
  const old = S.locusBg;
  if (!(old && old.L === L && old.v.x0 === v.x0 && old.v.x1 === v.x1 && old.v.y0 === v.y0 && old.v.y1 === v.y1)) {
    const bg = document.createElement("canvas"); bg.width = cv.width; bg.height = cv.height;
    const b = bg.getContext("2d");
    axes(b, v, "Re s (1/s)", "Im s (rad/s)");
    b.strokeStyle = "#e0e0e0"; b.beginPath(); b.moveTo(v.px(0), 8); b.lineTo(v.px(0), cv.height - v.pad); b.stroke();
    const n = L.roots.length;
    L.roots.forEach((r, i) => {
      b.fillStyle = `hsl(${220 - 200 * i / Math.max(1, n - 1)}, 60%, 55%)`;
      for (const z of r) { const x = v.px(z[0]), y = v.py(z[1]); if (x > v.pad && x < cv.width && y > 0 && y < cv.height - v.pad) b.fillRect(x - 1, y - 1, 2, 2); }
    });
    S.locusBg = { L, v, canvas: bg };
  }
  S.locusView = S.locusBg.v;
  ctx.drawImage(S.locusBg.canvas, 0, 0);
  drawPoles(ctx, S.locusView, cur);
  S.locusAt = locusKey();
}
// what the locus canvas and the delay map show, so that a slider event redraws them only when it changes
function locusKey() { const ca = curAnalysis(); return [S.locus, JSON.stringify(ca && ca.poles)]; }
function mapPointKey() { const [k1, k2] = delayKeys(); return [S.mapBg, S.values[k1], S.values[k2]]; }
const sameKey = (a, b) => !!a && !!b && a.length === b.length && a.every((x, i) => x === b[i]);

function drawPoles(ctx, v, cur) {
  ctx.strokeStyle = "#d50000"; ctx.lineWidth = 2;
  for (const z of cur) {
    const x = v.px(z[0]), y = v.py(z[1]);
    ctx.beginPath(); ctx.moveTo(x - 5, y - 5); ctx.lineTo(x + 5, y + 5); ctx.moveTo(x + 5, y - 5); ctx.lineTo(x - 5, y + 5); ctx.stroke();
  }
  ctx.lineWidth = 1;
}

function nearestLocusValue(mx, my) {
  const v = S.locusView, L = S.locus; let best = null, bd = Infinity;
  L.roots.forEach((r, i) => { for (const z of r) { const dx = v.px(z[0]) - mx, dy = v.py(z[1]) - my, d = dx * dx + dy * dy; if (d < bd) { bd = d; best = i; } } });
  return best === null ? null : L.values[best];
}

function setupLocusDrag() {
  const cv = $("locus");
  const at = (e) => { const r = cv.getBoundingClientRect(); return [(e.clientX - r.left) * cv.width / r.width, (e.clientY - r.top) * cv.height / r.height]; };
  cv.addEventListener("mousedown", (e) => {
    const ca = curAnalysis();
    if (!S.locus || !S.locusView || !ca) return;
    const [mx, my] = at(e), v = S.locusView;
    const near = (ca.poles || []).some(z => Math.hypot(v.px(z[0]) - mx, v.py(z[1]) - my) < 12);
    if (!near) return;
    S.drag = "locus"; e.preventDefault();
  });
  window.addEventListener("mousemove", (e) => {
    if (S.drag !== "locus") return;
    const [mx, my] = at(e); const val = nearestLocusValue(mx, my);
    if (val !== null && val !== S.values[S.locus.key]) setValue(S.locus.key, round(val), "drag");
  });
  window.addEventListener("mouseup", () => { if (S.drag === "locus") { S.drag = null; release(); } });
}

// ------------------------------------------------------------------ two-delay map (canvas, draggable point)
function delayKeys() {
  const names = (S.map && S.map.names) || [];
  return names.map(n => (S.init.tunables.find(t => t.delay && t.key.split(".").pop() === n) || {}).key);
}

function requestMap() {  // the id of the request, or null when there is no map to ask for
  const hasTwo = S.init.tunables.filter(t => t.delay).length >= 2;
  if (!hasTwo) { setLine("note-map", "this config has fewer than two reflex delays: no two-delay map"); return null; }
  S.heavyFor.map = heavyInputs("map");
  const d = S.mapBox || {};
  return (S.inflight.map = send("map", { d1_max: d.d1_max || null, d2_max: d.d2_max || null, points: 40, curve_points: 200 }));
}

function drawMap() {  // the map into an offscreen canvas (once per reply); the point on top of it
  const cv = $("map"), M = S.map;
  cv.getContext("2d").clearRect(0, 0, cv.width, cv.height);
  if (!M) return;
  S.mapBox = S.mapBox || { d1_max: M.d1_max, d2_max: M.d2_max };
  const bg = document.createElement("canvas"); bg.width = cv.width; bg.height = cv.height;
  const ctx = bg.getContext("2d");
  const v = view(cv, [0, M.d1_max], [0, M.d2_max], 36);
  v.x0 = 0; v.x1 = M.d1_max; v.y0 = 0; v.y1 = M.d2_max;
  const W = cv.width, H = cv.height;
  v.px = (x) => v.pad + (W - v.pad - 8) * x / M.d1_max; v.py = (y) => H - v.pad - (H - v.pad - 8) * y / M.d2_max;
  v.ix = (p) => (p - v.pad) * M.d1_max / (W - v.pad - 8); v.iy = (q) => (H - v.pad - q) * M.d2_max / (H - v.pad - 8);
  S.mapView = v;
  const g = M.grid, R = M.region;
  let shading;
  if (R) {  // the stable set of the root counts: exact in d2, one column of width w per d1
    ctx.fillStyle = "#ffcdd2"; ctx.fillRect(v.px(0), v.py(M.d2_max), v.px(M.d1_max) - v.px(0), v.py(0) - v.py(M.d2_max));
    ctx.fillStyle = "#c8e6c9";
    const w = R.width_s;
    for (const [x, lo, hi] of R.stable) ctx.fillRect(v.px(x - w / 2), v.py(hi), v.px(x + w / 2) - v.px(x - w / 2) + 0.5, v.py(lo) - v.py(hi));
    shading = `shading: the stable set of the root counts (exact in ${M.names[1]}, ${R.d1_s.length} columns of ${M.names[0]})${R.consistent ? "" : " — the counts are INCONSISTENT: do not trust the shading"}`;
  } else if (g) {
    const n1 = g.d1_s.length, n2 = g.d2_s.length, cw = (W - v.pad - 8) / (n1 - 1), ch = (H - v.pad - 8) / (n2 - 1);
    for (let i = 0; i < n1; i++) for (let j = 0; j < n2; j++) {
      ctx.fillStyle = g.stable[i][j] ? "#c8e6c9" : "#ffcdd2";
      ctx.fillRect(v.px(g.d1_s[i]) - cw / 2, v.py(g.d2_s[j]) - ch / 2, cw + 0.5, ch + 0.5);
    }
    shading = `shading: rightmost-root verdict on a ${n1} x ${n2} grid`;
  } else shading = "no stable set computed yet";
  ctx.strokeStyle = "#212121"; ctx.lineWidth = 1.2;
  for (const c of M.curves) {
    ctx.beginPath();
    c.d1.forEach((x, k) => { const X = v.px(x), Y = v.py(c.d2[k]); if (k) ctx.lineTo(X, Y); else ctx.moveTo(X, Y); });
    ctx.stroke();
  }
  let check = "; spectral check of the grid: computing…";
  if (g && R) {
    const diff = g.differs || [];
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1;
    for (const [i, j] of diff) { const X = v.px(g.d1_s[i]), Y = v.py(g.d2_s[j]); ctx.beginPath(); ctx.moveTo(X - 3, Y - 3); ctx.lineTo(X + 3, Y + 3); ctx.moveTo(X + 3, Y - 3); ctx.lineTo(X - 3, Y + 3); ctx.stroke(); }
    check = `; rightmost roots on a ${g.d1_s.length} x ${g.d2_s.length} grid: ${diff.length ? `${diff.length} points differ (x)` : "all agree"}`;
  } else if (g) check = "";
  ctx.clearRect(0, H - v.pad + 1, W, v.pad); ctx.clearRect(0, 0, v.pad - 1, H);
  axes(ctx, v, `${M.names[0]} (s)`, `${M.names[1]} (s)`);
  S.mapBg = bg;
  drawMapPoint();
  setLine("note-map", `${shading} (green stable)${check}; lines: exact crossing curves. Drag the blue point to set (${M.names.join(", ")}).`);
}

function drawMapPoint() {
  const M = S.map, v = S.mapView; if (!M || !v || !S.mapBg) return;
  const cv = $("map"), ctx = cv.getContext("2d");
  ctx.clearRect(0, 0, cv.width, cv.height); ctx.drawImage(S.mapBg, 0, 0);
  const [k1, k2] = delayKeys();
  S.mapPointAt = mapPointKey();
  if (!k1 || !k2) return;
  const x = v.px(S.values[k1]), y = v.py(S.values[k2]);
  ctx.fillStyle = "#1565c0"; ctx.beginPath(); ctx.arc(x, y, 5, 0, 2 * Math.PI); ctx.fill();
}

function drawPoints() {  // current poles and delay point follow the sliders at once
  // (each canvas only when what it would show has changed: a slider moved by the user changes one
  // or neither, and redrawing a canvas costs a frame its raster and compositing)
  if (S.map && S.mapView && !sameKey(S.mapPointAt, mapPointKey())) drawMapPoint();
  if (S.locus && S.locusView && curAnalysis() && !sameKey(S.locusAt, locusKey())) drawLocus();
}

function setupMapDrag() {
  const cv = $("map");
  const at = (e) => { const r = cv.getBoundingClientRect(); return [(e.clientX - r.left) * cv.width / r.width, (e.clientY - r.top) * cv.height / r.height]; };
  const move = (e) => {
    const [mx, my] = at(e), v = S.mapView, [k1, k2] = delayKeys();
    const d1 = round(Math.max(0, Math.min(S.map.d1_max, v.ix(mx)))), d2 = round(Math.max(0, Math.min(S.map.d2_max, v.iy(my))));
    S.values[k1] = d1; S.values[k2] = d2;
    for (const k of [k1, k2]) { const t = tun(k); fit(t, S.values[k]); syncSlider(t); }
    onChange();
  };
  cv.addEventListener("mousedown", (e) => {
    if (!S.map || !S.mapView) return;
    const [k1, k2] = delayKeys(); if (!k1 || !k2) return;
    S.drag = "map"; e.preventDefault(); move(e);
  });
  window.addEventListener("mousemove", (e) => { if (S.drag === "map") move(e); });
  window.addEventListener("mouseup", () => { if (S.drag === "map") { S.drag = null; release(); } });
}
