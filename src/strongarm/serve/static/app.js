// strongarm designer page: sliders -> WebSocket requests -> panels.  Plain JS, no build step.
// Every reply carries the id of its request; a panel draws a reply only when that id is the newest
// request sent for its op, and is greyed ("stale") until then, so no panel ever shows an answer for
// parameters other than those on screen.  The cheap reply comes in parts, all drawn in one frame
// when the last (final) part has come; a heavy panel is recomputed on
// release only when a value it depends on has changed (the delay map does not depend on the delays,
// a locus not on its own key), and a heavy task still running for values no longer on screen is
// cancelled at the next change.
"use strict";

const S = {
  init: null, values: {}, base: {}, rate: null,
  next: 1,
  latest: {}, undo: [], redo: [], compare: null,
  cheap: null, cur: null, locus: null, map: null, intervals: null,
  ws: null, queue: [], plots: {}, drag: null,
  inflight: {}, heavyFor: {},  // heavy op -> id still running; -> the inputs its answer is for
  sentFor: {},  // op -> { values, rate } of its newest request (what its answer, when drawn, is for)
  errors: {},  // source (an op, "rate", "type:KEY", "save", "connection") -> the error it shows
  staleBy: {},  // element id -> the set of ops whose answer it shows is not for the values on screen
  // op -> id -> performance.now(), read by benchmarks/serve.py: sent, painted (complete), parts
  // (cheap: part -> id -> first drawn), arrived (cheap: part -> id -> its message handled), coarse
  // (map: first drawing), released (map: the release that asked for it)
  perf: { sent: {}, painted: {}, parts: {}, arrived: {}, coarse: {}, released: {} },
  onPainted: null,  // (op, id) => ..., called after each painted stamp (the benchmark waits on it: no polling)
};
window.__sa = S;

const $ = (id) => document.getElementById(id);
const fmt = (v, p = 4) => (v === null || v === undefined) ? "none" : (Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-3 && v !== 0)) ? v.toExponential(p - 1) : Number(v.toPrecision(p)).toString();

// ------------------------------------------------------------------ connection
function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  S.ws = ws;
  ws.onopen = () => { for (const m of S.queue) ws.send(JSON.stringify(m)); S.queue = []; };
  ws.onmessage = (ev) => onReply(JSON.parse(ev.data));
  ws.onclose = () => setError("connection", { field: null, text: "connection to the server closed; reload the page when it runs again" });
}

function send(op, extra = {}) {
  const id = S.next++;
  S.latest[op] = id;
  S.sentFor[op] = { values: Object.assign({}, S.values), rate: S.rate };
  const msg = Object.assign({ id, op, params: Object.assign({}, S.values), rate_hz: S.rate }, extra);
  S.perf.sent[op] = S.perf.sent[op] || {};
  S.perf.sent[op][id] = performance.now();
  markStale(op, true);
  if (S.ws && S.ws.readyState === 1) S.ws.send(JSON.stringify(msg)); else S.queue.push(msg);
  return id;
}

function onReply(r) {
  if (r.id !== S.latest[r.op]) return;  // superseded: never drawn
  if (r.op === "cheap") { if (r.ok && r.part) onCheapPart(r); else if (!r.ok) onCheapError(r); return; }
  if (!r.progress) S.inflight[r.op] = null;
  if (r.cancelled) {
    if (r.op === "design") { designDone(); $("design-result").textContent = "cancelled"; }
    if (r.op === "map") afterMap();  // the panels that wait for the map's first drawing
    return;
  }
  if (r.progress && r.op === "design") {
    const b = $("design-progress"); b.hidden = false; b.max = r.progress[1] || 1; b.value = r.progress[0]; return;
  }
  if (r.progress) {  // intervals arrive key by key; the map's curves and stable set before its grid
    if (r.op === "intervals") { S.intervals = Object.assign(S.intervalsFor === r.id ? S.intervals : {}, r.partial); S.intervalsFor = r.id; S.intervalsValues = S.sentFor.intervals.values; paintIntervals(); }
    if (r.op === "map" && r.partial) {
      S.map = r.partial; drawMap(); markStale("map", false);
      S.perf.coarse.map = S.perf.coarse.map || {}; S.perf.coarse.map[r.id] = performance.now();
      afterMap();
    }
    return;
  }
  if (r.op === "map") afterMap();
  markStale(r.op, false);
  if (!r.ok) {
    if (r.op === "design") { designDone(); S.design = null; $("design-apply").hidden = true; $("design-result").textContent = r.error.text; return; }
    // the op's message stays (on its field, else above the panels) until the op answers again or is
    // cancelled: an answer of another op for the same values never hides it
    setError(r.op, r.error);
    if (r.op === "locus" || r.op === "map") {  // a heavy panel says why it has nothing to show
      S[r.op] = null; const cv = $(r.op); cv.getContext("2d").clearRect(0, 0, cv.width, cv.height);
      setLine(`note-${r.op}`, r.error.text);
    }
    return;  // analysis: e.g. contradictory verdicts (none is shown); intervals: the old ones stay greyed
  }
  if (r.op !== "design") setError(r.op, null);
  if (r.op === "analysis") {  // the delay badge shows its square of independent delays
    S.full = r.data.analysis; S.fullFor = S.heavyFor.analysis;
    if (S.cheap && S.cheapId === S.latest.cheap) drawDelayBadge(S.cheap.analysis);
  }
  else if (r.op === "intervals") { S.intervals = r.data; S.intervalsFor = r.id; S.intervalsValues = S.sentFor.intervals.values; paintIntervals(); }
  else if (r.op === "locus") { S.locus = r.data; drawLocus(); }
  else if (r.op === "map") { S.map = r.data; drawMap(); }
  else if (r.op === "design") { S.design = r.data; drawDesign(); }
  S.perf.painted[r.op] = S.perf.painted[r.op] || {};
  S.perf.painted[r.op][r.id] = performance.now();
  if (S.onPainted) S.onPainted(r.op, r.id);
}

// the elements each part of the cheap reply redraws (the locus panel: its current poles)
const PART_ELS = {
  stability: ["badge-stable", "badge-amp", "panel-amp", "panel-locus"], small_gain: ["badge-sg", "panel-bound"],
  delay: ["badge-delay"], sampled: ["badge-sampled"], simulation: ["panel-sim"],
};
const STALE_ELS = { cheap: [].concat(...Object.values(PART_ELS)), locus: ["panel-locus"], map: ["panel-map"] };
// An element is greyed while any op whose answer it shows is waiting for the answer for the values
// on screen (the locus panel shows the locus and the cheap reply's poles: either can be old).
function markStale(op, on, els = STALE_ELS[op] || []) {
  for (const e of els) {
    const by = S.staleBy[e] || (S.staleBy[e] = new Set());
    if (on) by.add(op); else by.delete(op);
    const el = $(e); if (el) el.classList.toggle("stale", by.size > 0);
  }
}
function onCheapError(r) {  // nothing of this request is drawn: the panels keep the old answer, greyed
  S.cheap = null; S.cur = null; S.storeWanted = false;
  setError("cheap", r.error);
}

// A cheap reply is drawn in one frame, when its final part has come: every panel changes at once,
// consistent with the others.  A frame costs the browser about 10 ms of CPU (layout, paint, commit,
// software compositing), taken from the cores the server computes the rest of the reply on: on two
// cores a frame for the verdicts (the first part) delayed the last part by as much (p95 of all
// cheap panels 66 -> 51 ms without it, in one period).
function onCheapPart(r) {  // the part's data now; every part drawn in the frame after the final one
  (S.perf.arrived[r.part] = S.perf.arrived[r.part] || {})[r.id] = performance.now();
  if (!S.cur || S.cur.id !== r.id) { S.cur = { id: r.id, analysis: {}, parts: new Set() }; S.toDraw = []; }
  const c = S.cur, d = r.data;
  Object.assign(c.analysis, d.analysis || {});
  for (const k of ["bound", "amplification_curve", "simulation", "simulation_error"]) if (k in d) c[k] = d[k];
  c.parts.add(r.part);
  if (r.part === "final") c.analysis = d.analysis;
  S.toDraw.push(r.part);
  if (!S.frame && r.part === "final") S.frame = requestAnimationFrame(drawArrived);
}

function drawArrived() {  // one frame for every part arrived since the last: fewer frames per slider event
  S.frame = null;
  const c = S.cur;
  // a newer request was sent meanwhile: never drawn; its parts so far wait for its own final part
  if (!c || c.id !== S.latest.cheap || !c.parts.has("final")) return;
  const parts = S.toDraw || [];
  S.toDraw = [];
  for (const part of parts) {
    if (part === "stability") drawStability(c);
    else if (part === "small_gain") drawSmallGain(c);
    else if (part === "delay") drawDelayBadge(c.analysis);
    else if (part === "simulation") drawSim(c);
    else if (part === "sampled") drawSampledBadge(c.analysis);
    else if (part === "final") {
      S.cheap = { analysis: c.analysis, bound: c.bound, amplification_curve: c.amplification_curve,
                  simulation: c.simulation, simulation_error: c.simulation_error };
      S.cheapId = c.id; S.cheapFor = S.sentFor.cheap;
      setError("cheap", null);
      // panels without a part of their own (no blocks, no delays, no rate) are drawn from the final object
      if (!c.parts.has("small_gain")) drawSmallGain(c);
      if (!c.parts.has("delay")) drawDelayBadge(c.analysis);
      if (!c.parts.has("sampled")) drawSampledBadge(c.analysis);
      if (!c.parts.has("simulation")) drawSim(c);
      markStale("cheap", false);
      storeIfDrawn();
    }
  }
  const now = performance.now();
  for (const part of parts) {
    (S.perf.parts[part] = S.perf.parts[part] || {})[c.id] = now;
    if (part === "final") (S.perf.painted.cheap = S.perf.painted.cheap || {})[c.id] = now;
  }
  if (parts.includes("final") && S.onPainted) S.onPainted("cheap", c.id);
}
function curAnalysis() { return (S.cur && S.cur.analysis.poles) ? S.cur.analysis : (S.cheap && S.cheap.analysis); }

// Every message shown has a source; it is shown until that source answers without error (or is
// cancelled), whatever the other sources answer meanwhile: on its field if it names a slider's key,
// else above the panels.
function setError(source, err) {
  if (err) S.errors[source] = err;
  else if (source in S.errors) delete S.errors[source];
  else return;
  const fields = {}, global = [];
  for (const e of Object.values(S.errors)) {
    const row = e.field && document.querySelector(`.slider[data-key="${CSS.escape(e.field)}"]`);
    if (row) { if (!(e.field in fields)) fields[e.field] = e.text; } else if (!global.includes(e.text)) global.push(e.text || "error");
  }
  for (const row of document.querySelectorAll(".slider")) {
    const m = fields[row.dataset.key] || "", el = row.querySelector(".err");
    row.classList.toggle("bad", Boolean(m));
    setLine(el, m);
  }
  const g = $("global-error");
  setLine(g, global.join(" · "));
  g.hidden = !global.length;
}

// ------------------------------------------------------------------ sliders
const POS = 1000;
function toPos(t, v) {
  if (t.scale === "log" && v > 0) return Math.round(POS * Math.log(v / t.min) / Math.log(t.max / t.min));
  return Math.round(POS * (v - t.min) / (t.max - t.min));
}
function fromPos(t, p) {
  if (t.scale === "log") return t.min * Math.pow(t.max / t.min, p / POS);
  return t.min + (t.max - t.min) * p / POS;
}
const round = (v) => Number(v.toPrecision(6));

function buildSliders() {
  const box = $("sliders");
  for (const t of S.init.tunables) {
    const row = document.createElement("div");
    row.className = "slider"; row.dataset.key = t.key;
    row.innerHTML = `<div class="key">${t.key}</div><div class="row"><input type="range" min="0" max="${POS}" step="1" aria-label="${t.key}"><input type="number" step="any" aria-label="${t.key} value"></div><div class="iv"></div><div class="err"></div>`;
    box.appendChild(row);
    const range = row.querySelector("input[type=range]"), num = row.querySelector("input[type=number]");
    t.range = range; t.num = num; t.row = row;
    range.addEventListener("input", () => setValue(t.key, round(fromPos(t, +range.value)), "slide"));
    range.addEventListener("change", () => release());
    num.addEventListener("change", () => {
      const v = Number(num.value);
      if (num.value.trim() === "" || !Number.isFinite(v)) { setError(`type:${t.key}`, { field: t.key, text: `${t.key}: must be a number` }); return; }
      fit(t, v); setValue(t.key, v, "type"); release();
    });
  }
  const sel = $("locus-key");
  for (const t of S.init.tunables) if (!t.delay) { const o = document.createElement("option"); o.value = o.textContent = t.key; sel.appendChild(o); }
  const g = S.init.gain; if (g && [...sel.options].some(o => o.value === g)) sel.value = g;
  sel.addEventListener("change", () => requestLocus());
}

function fit(t, v) {  // re-centre a slider whose typed value is outside its span
  if (v >= t.min && v <= t.max) return;
  if (t.scale === "log" && !(v > 0)) return;  // outside a log span's reach: the server says what is wrong
  if (t.scale === "log" && v > 0) { t.min = v / 10; t.max = v * 10; } else { const s = Math.max(1, Math.abs(v)); t.min = v - s; t.max = v + s; }
  if (t.domain[0] > t.min) t.min = t.lo_open && t.scale === "log" ? Math.max(t.domain[0], v / 10) : t.domain[0];
  if (t.domain[1] < t.max) t.max = t.domain[1];
}

function tun(key) { return S.init.tunables.find(t => t.key === key); }

function syncSlider(t) {
  const v = S.values[t.key];
  t.range.value = String(Math.max(0, Math.min(POS, toPos(t, v))));
  if (document.activeElement !== t.num) t.num.value = String(v);
}

function setValue(key, v, how) {
  S.values[key] = v; S.lastKey = key;
  setError(`type:${key}`, null);  // the field holds a number again
  const t = tun(key); if (t) syncSlider(t);
  onChange();
}

function onChange() {
  markDesign();
  writeUrlSoon();
  updateCli();
  send("cheap");
  // a heavy answer for values no longer on screen: never drawn, and stopped (it would only take a core
  // from the cheap panels); one that does not depend on what moved stays
  for (const op of HEAVY) if (S.heavyFor[op] !== undefined && S.heavyFor[op] !== heavyInputs(op)) {
    if (S.inflight[op]) send("cancel", { key: op });
    S.inflight[op] = null; S.latest[op] = -1; S.heavyFor[op] = undefined; markStale(op, true);
    setError(op, null);  // its message was about values no longer on screen
  }
  markIntervals();
  drawPoints();
}

const HEAVY = ["map", "locus", "intervals", "analysis"];
function heavyInputs(op) {  // what a heavy answer depends on
  if (op === "map") { const v = {}; for (const t of S.init.tunables) if (!t.delay) v[t.key] = S.values[t.key]; return JSON.stringify(v); }
  if (op === "locus") {
    const key = $("locus-key").value, t = tun(key), v = Object.assign({}, S.values); delete v[key];
    return JSON.stringify([key, v, t ? [t.min, t.max, t.scale] : null]);
  }
  if (op === "intervals") return JSON.stringify(S.values);
  return JSON.stringify([S.values, S.rate]);
}
function startHeavy(t0) {  // on release: the map first (its first drawing), then the others
  const need = HEAVY.filter(op => S.heavyFor[op] !== heavyInputs(op));
  const rest = () => {
    if (need.includes("locus")) requestLocus();
    if (need.includes("intervals")) { S.heavyFor.intervals = heavyInputs("intervals"); S.inflight.intervals = send("intervals", { key: S.lastKey || null }); }
    if (need.includes("analysis")) { S.heavyFor.analysis = heavyInputs("analysis"); S.inflight.analysis = send("analysis"); }
  };
  S.afterMap = null;
  const id = need.includes("map") ? requestMap() : null;
  if (id) { S.perf.released.map = S.perf.released.map || {}; S.perf.released.map[id] = t0; S.afterMap = rest; } else rest();
}
function afterMap() { const f = S.afterMap; S.afterMap = null; if (f) f(); }

function snapshot() { return JSON.stringify({ values: S.values, rate: S.rate }); }
let lastCommitted = null;
function release() {
  writeUrl();
  const snap = snapshot(), now = performance.now();
  // a burst of commits on one key (arrow keys fire one per press) is one undo step
  const burst = S.lastCommit && S.lastCommit.key === S.lastKey && now - S.lastCommit.t < 800;
  if (lastCommitted !== null && snap !== lastCommitted && !burst) { S.undo.push(lastCommitted); S.redo = []; }
  if (snap !== lastCommitted) S.lastCommit = { key: S.lastKey, t: now };
  lastCommitted = snap;
  updateUndo();
  // heavy panels at once on a single release; after the last of a burst of commits (arrow keys
  // commit on every press) 250 ms later: each newer request would cancel the older anyway, but
  // starting them costs the cheap panels CPU
  const burst2 = S.lastRelease !== undefined && now - S.lastRelease < 250;
  S.lastRelease = now;
  clearTimeout(S.heavyTimer);
  if (burst2) S.heavyTimer = setTimeout(() => startHeavy(now), 250); else startHeavy(now);
}

function restore(snap) {
  const o = JSON.parse(snap);
  S.lastCommit = null;
  S.values = o.values; S.rate = o.rate;
  $("rate").value = S.rate ? String(S.rate) : "";
  for (const t of S.init.tunables) { fit(t, S.values[t.key]); syncSlider(t); }
  lastCommitted = snap;
  onChange(); writeUrl(); startHeavy(performance.now()); updateUndo();
}
function updateUndo() { $("undo").disabled = !S.undo.length; $("redo").disabled = !S.redo.length; }

function paintIntervals() {
  for (const t of S.init.tunables) {
    if (!(t.key in S.intervals)) { setLine(t.row.querySelector(".iv"), "intervals: computing…"); continue; }
    const e = S.intervals[t.key];
    const parts = [];
    const paint = [];
    const ends = (iv) => iv && iv.range ? iv.range.map(x => x === null ? null : x) : null;
    const ex = ends(e.exact), sg = ends(e.small_gain);
    if (e.exact) parts.push(`stable: ${ivText(ex, e.exact.closed, "unstable at this value")}`); else if (e.exact_error) parts.push(`stable: ${e.exact_error}`);
    if (e.small_gain) parts.push(`small gain: ${ivText(sg, e.small_gain.closed, "fails at this value")}`); else if (e.small_gain_error) parts.push(`small gain: n/a`);
    setLine(t.row.querySelector(".iv"), parts.join(" · "));
    t.row.dataset.stable = JSON.stringify(ex); t.row.dataset.smallGain = JSON.stringify(sg);
    const pct = (x, dflt) => x === null ? dflt : Math.max(0, Math.min(100, 100 * toPos(t, x) / POS));
    let bg = "#ddd";
    const layers = [];
    if (sg) layers.push(`linear-gradient(to right, transparent ${pct(sg[0], 0)}%, #1e88e5 ${pct(sg[0], 0)}%, #1e88e5 ${pct(sg[1], 100)}%, transparent ${pct(sg[1], 100)}%) center / 100% 40% no-repeat`);
    if (ex) layers.push(`linear-gradient(to right, #ef9a9a ${pct(ex[0], 0)}%, #81c784 ${pct(ex[0], 0)}%, #81c784 ${pct(ex[1], 100)}%, #ef9a9a ${pct(ex[1], 100)}%)`);
    else if (e.exact) layers.push("#ef9a9a");
    t.range.style.background = layers.length ? layers.join(", ") : bg;
  }
  markIntervals();
}
// A slider's intervals (over its own key, the others fixed) hold while every other value is the one
// they were computed for: greyed, the track unpainted, as soon as another value differs.
function markIntervals() {
  const at = S.intervalsValues;
  for (const t of S.init.tunables) {
    const fresh = Boolean(at && S.intervals && t.key in S.intervals)
      && Object.keys(S.values).every(k => k === t.key || at[k] === S.values[k]);
    t.row.classList.toggle("iv-stale", !fresh);
  }
}
function ivText(r, closed, none) {
  if (!r) return `none (${none})`;
  const c = closed || [false, false];
  return `${c[0] ? "[" : "("}${r[0] === null ? "-inf" : fmt(r[0], 6)}, ${r[1] === null ? "inf" : fmt(r[1], 6)}${c[1] ? "]" : ")"}`;
}

// ------------------------------------------------------------------ URL, CLI line, rate
// each history write is an IPC that costs the browser process CPU on the cores that compute and draw
// the reply (written every 250 ms of a drag, 4 ms per slider event of its CPU; without, 2): during a
// drag the URL is written once the values have rested 250 ms (a link is copied from a page at rest);
// a release, an undo or a typed value writes it at once
let urlTimer = null;
function writeUrlSoon() {
  clearTimeout(urlTimer);
  urlTimer = setTimeout(writeUrl, 250);
}
function writeUrl() {
  clearTimeout(urlTimer); urlTimer = null;
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(S.values)) if (S.base[k] !== v) q.set(k, String(v));
  if (S.rate) q.set("rate", String(S.rate));
  const s = q.toString();
  history.replaceState(null, "", s ? `?${s}` : location.pathname);
}
function readUrl() {
  const q = new URLSearchParams(location.search);
  for (const [k, v] of q) {
    if (k === "rate") { const r = Number(v); if (r > 0) S.rate = r; continue; }
    if (k in S.values && Number.isFinite(Number(v))) S.values[k] = Number(v);
  }
}
function updateCli() {
  const sets = Object.entries(S.values).filter(([k, v]) => S.base[k] !== v).map(([k, v]) => `--set ${k}=${Number.isInteger(v) ? v.toFixed(1) : String(v)}`);
  const rate = S.rate ? [`--rate ${Number.isInteger(S.rate) ? S.rate.toFixed(1) : S.rate}`] : [];
  setLine($("cli-line"), ["strongarm", "analyze", S.init.source, ...sets, ...rate].join(" "));
}

// ------------------------------------------------------------------ verdicts and curves
// A line whose height never changes (the CLI line, a message, a slider's intervals, a badge's
// margin, a panel's note: cut by the style), so nothing below it moves: its text, the whole also in
// its title.  ``el``: the element or its id.
function setLine(el, text) {
  if (typeof el === "string") el = $(el);
  if (el.textContent !== text) el.textContent = el.title = text;
}

function badge(id, state, val, margin) {
  const b = $(id); b.classList.remove("ok", "bad", "na"); b.classList.add(state);
  b.querySelector(".val").textContent = val; setLine(b.querySelector(".margin"), margin || "");
}

function storeIfDrawn() {  // "store for compare", once the reply for the values on screen is drawn
  if (!S.storeWanted || !S.cheap || S.cheapId !== S.latest.cheap) return;
  S.storeWanted = false;
  S.compare = { values: Object.assign({}, S.cheapFor.values), cheap: S.cheap };
  $("clear-compare").disabled = false;
  drawCheap();
}
function drawCheap() {  // every cheap panel from the last complete reply (store / clear compare)
  const c = S.cheap; if (!c) return;
  drawStability(c); drawSmallGain(c); drawDelayBadge(c.analysis); drawSampledBadge(c.analysis); drawSim(c);
}

function drawStability(c) {
  const a = c.analysis, rr = a.rightmost_root;
  badge("badge-stable", a.stable ? "ok" : "bad", a.stable ? "STABLE" : "UNSTABLE", rr ? `rightmost root ${fmt(rr[0])} ${rr[1] >= 0 ? "+" : "-"} ${fmt(Math.abs(rr[1]))}j /s` : "");
  const amp = a.amplification;
  if (!amp) badge("badge-amp", "na", "n/a", "");
  else badge("badge-amp", a.stable ? "ok" : "na", amp.static === null ? "inf" : fmt(amp.static), amp.load_share !== null && amp.load_share !== undefined ? `person carries ${fmt(100 * amp.load_share)} % of the load` : (a.stable ? "" : "formal: the system is unstable"));
  drawLine("amp", "plot-amp", c.amplification_curve, [["ratio", "|f_en/f_eh|", "#c62828"]], true);
  setLine("note-amp", !amp ? "" : amp.static === 0 ? "f_en = 0 for this environment (free space): nothing to amplify; give a constrained environment" : `DC ${amp.static === null ? "inf" : fmt(amp.static)} (excitation ${amp.excitation})`);
  drawPoints();
}

function drawSmallGain(c) {
  const sg = c.analysis.small_gain;
  if (!sg || sg.holds === null || sg.holds === undefined) badge("badge-sg", "na", "n/a", "");
  else badge("badge-sg", sg.holds ? "ok" : "bad", sg.holds ? "HOLDS" : "FAILS", `sup LHS/RHS ${fmt(sg.worst_ratio)}${sg.worst_frequency_rad_s === null ? "" : ` at ${fmt(sg.worst_frequency_rad_s)} rad/s`}`);
  setLine("note-bound", c.bound ? (c.bound.form === "siso" ? "LHS |G_e H1 S_h + G_e H2 E_n| against RHS |1 + S_eh S_h + S_en E_n| (Part I ineq. 35)" : "sigma_max of LHS against sigma_min of RHS (Part I ineq. 34)") : "no small-gain condition for this config");
  drawLine("bound", "plot-bound", c.bound, [["lhs", "LHS", "#1565c0"], ["rhs", "RHS", "#212121"]], true);
}

function drawDelayBadge(a) {
  const dl = a.delay;
  if (!dl) { badge("badge-delay", "na", "no delays", ""); return; }
  const cd = dl.critical_delay_s;
  badge("badge-delay", dl.stable_at_configured_delays ? "ok" : "bad", cd === null ? (dl.stable_for_all_delays ? "any delay" : "unstable at 0") : `${fmt(cd)} s`,
    `${dl.delays.length > 1 ? "equal " + dl.delays.join(" = ") : "delay " + dl.delays[0]}; ${dl.stable_at_configured_delays ? "stable" : "UNSTABLE"} at the configured delays` + independentDelays(dl));
}
// Two delays: the largest square of independent delays that stays stable, from the full analysis
// of the values on screen (the slider path leaves it out: it is two thirds of the delay study);
// until that analysis has come (on release), the badge says so.
function independentDelays(dl) {
  if (dl.delays.length !== 2) return "";
  const full = S.full && S.fullFor === heavyInputs("analysis") && S.full.delay;
  if (!full) return "; independent delays: on release";
  const u = full.unequal_delays;
  if (!u || u.stable_square_s === null) return "; independent delays: not mapped here (see the map)";
  return `; independent: stable for ${dl.delays.join(", ")} ≤ ${fmt(u.stable_square_s)} s`;
}

function drawSampledBadge(a) {
  const sm = a.sampled;
  if (!sm) badge("badge-sampled", "na", S.rate ? "n/a" : "continuous", S.rate ? "" : "set a rate (Hz)");
  else badge("badge-sampled", sm.stable ? "ok" : "bad", sm.stable ? "STABLE" : "UNSTABLE", `at ${fmt(sm.rate_hz)} Hz, spectral radius ${fmt(sm.spectral_radius, 6)}`);
}

function curveData(c, cols, ref) {
  if (!c) return null;
  const data = [c.x];
  for (const [k] of cols) data.push(c[k]);
  return data;
}

function drawLine(name, el, c, cols, logxy) {
  const box = $(el);
  if (!c) { if (S.plots[name]) { S.plots[name].destroy(); delete S.plots[name]; } box.textContent = "not available for this config"; return; }
  const ref = S.compare && S.compare.cheap && (name === "bound" ? S.compare.cheap.bound : S.compare.cheap.amplification_curve);
  let x = c.x, ys = cols.map(([k]) => c[k]), labels = cols.map(([, l]) => l), colors = cols.map(([, , col]) => col);
  let dash = cols.map(() => null);
  if (ref) {  // overlay the stored design, resampled onto this grid
    for (const [k, l] of cols) { ys.push(resample(ref.x, ref[k], x)); labels.push(`${l} (stored)`); colors.push("#9e9e9e"); dash.push([5, 4]); }
  }
  const data = [x, ...ys];
  const key = `${name}:${labels.join("|")}`;
  if (S.plots[name] && S.plots[name]._key === key) { S.plots[name].setData(data); return; }
  if (S.plots[name]) S.plots[name].destroy();
  box.textContent = "";
  const opts = {
    width: 460, height: 240,
    scales: { x: { time: false, distr: logxy ? 3 : 1 }, y: { distr: logxy ? 3 : 1 } },
    series: [{ label: "w (rad/s)" }, ...labels.map((l, i) => ({ label: l, stroke: colors[i], width: 1.5, dash: dash[i] || undefined, spanGaps: false }))],
    axes: [{ label: "frequency (rad/s)", values: tickFmt }, { label: "magnitude", values: tickFmt, size: 60 }],
    legend: { show: true },
  };
  const u = new uPlot(opts, data, box); u._key = key; S.plots[name] = u;
}

function tickFmt(u, vals) {  // two significant digits, more when two ticks would read the same
  const shown = vals.filter(v => v !== null);
  let p = 2;
  while (p < 8 && new Set(shown.map(v => fmt(v, p))).size < shown.length) p++;
  return vals.map(v => v === null ? "" : fmt(v, p));
}

function resample(xs, ys, x) {
  const out = new Array(x.length).fill(null);
  let j = 0;
  for (let i = 0; i < x.length; i++) {
    while (j < xs.length - 2 && xs[j + 1] < x[i]) j++;
    if (x[i] >= xs[0] && x[i] <= xs[xs.length - 1] && ys[j] !== null && ys[j + 1] !== null) {
      const f = (x[i] - xs[j]) / ((xs[j + 1] - xs[j]) || 1);
      out[i] = ys[j] + f * (ys[j + 1] - ys[j]);
    }
  }
  return out;
}

function drawSim(c) {
  const sim = c.simulation;
  if (!sim) { setLine("note-sim", c.simulation_error || "no simulation for this config"); return; }
  const units = (S.init.units || "").split(",").map(s => s.trim());
  const fu = units[0] ? ` (${units[0]})` : "";
  const inputs = Object.keys(sim.inputs);
  // inputs that are forces (u_h, f_ext) go with the forces, a position reference (theta_vd) with the motion
  const isForce = (k) => k === "u_h" || k === "f_ext" || k.startsWith("f_");
  const fin = inputs.filter(isForce), yin = inputs.filter(k => !isForce(k));
  const ref = S.compare && S.compare.cheap && S.compare.cheap.simulation;
  const series = (defs, ins, refOn) => {
    const data = [sim.t], labels = [], colors = [], dash = [];
    for (const [k, c] of defs) if (sim.signals[k]) { data.push(sim.signals[k]); labels.push(k); colors.push(c); dash.push(null); }
    for (const k of ins) { data.push(sim.inputs[k]); labels.push(`input ${k}`); colors.push("#ef6c00"); dash.push([2, 2]); }
    if (ref && refOn) for (const [k] of defs) if (ref.signals[k] && sim.signals[k]) { data.push(resample(ref.t, ref.signals[k], sim.t)); labels.push(`${k} (stored)`); colors.push("#9e9e9e"); dash.push([5, 4]); }
    return [data, labels, colors, dash];
  };
  const [fd, fl, fc, fdsh] = series([["f_eh", "#1565c0"], ["f_en", "#c62828"]], fin, true);
  // f_en is often a hundred times f_eh: its own axis on the right
  const right = fl.map(l => l.startsWith("f_en") || l === "input f_ext");
  linePlot("simf", "plot-sim-f", fd, fl, fc, fdsh, "time (s)", `f_eh${fu}`, right, `f_en${fu}`);
  const pu = units[1] ? ` (${units[1]}, ${units[1]}/s)` : "";
  const [yd, yl, yc, ydsh] = series([["y_e", "#212121"], ["v_e", "#2e7d32"]], yin, true);
  linePlot("simy", "plot-sim-y", yd, yl, yc, ydsh, "time (s)", `position, velocity${pu}`);
  const [ud, ul, uc, udsh] = series([["u_e", "#6a1b9a"]], [], true);
  if (ul.length) linePlot("simu", "plot-sim-u", ud, ul, uc, udsh, "time (s)", "command u_e");
  const s = sim.summary || {};
  setLine("note-sim", `bounded: ${s.bounded === null || s.bounded === undefined ? "undetermined" : s.bounded}` + (s.notes && s.notes.length ? ` · ${s.notes[0]}` : ""));
}

function linePlot(name, el, data, labels, colors, dash, xl, yl, right = null, yr = "") {
  const key = `${name}:${labels.join("|")}`;
  if (S.plots[name] && S.plots[name]._key === key) { S.plots[name].setData(data); return; }
  if (S.plots[name]) S.plots[name].destroy();
  const box = $(el); box.textContent = "";
  const two = right && right.some(Boolean);
  const axesDef = [{ label: xl }, { label: yl, values: tickFmt, size: 60, scale: "y" }];
  if (two) axesDef.push({ label: yr, values: tickFmt, size: 60, side: 1, scale: "y2", grid: { show: false } });
  const u = new uPlot({
    width: 940, height: 200, scales: { x: { time: false }, y: {}, ...(two ? { y2: {} } : {}) },
    series: [{ label: xl }, ...labels.map((l, i) => ({ label: l, stroke: colors[i], width: 1.2, dash: dash[i] || undefined, scale: two && right[i] ? "y2" : "y" }))],
    axes: axesDef,
  }, data, box);
  u._key = key; S.plots[name] = u;
}

// ------------------------------------------------------------------ save, compare, undo
async function save(overwrite = false) {
  const path = $("save-name").value.trim();
  if (!overwrite) {  // ask before replacing a file (the server refuses it without this confirmation)
    const e = await (await fetch(`/api/exists?path=${encodeURIComponent(path)}`)).json();
    if (!e.ok) { setError("save", e.error); return; }
    if (e.exists) {
      if (window.confirm(`${path} exists. Overwrite it?`)) return save(true);
      $("save-status").textContent = "not saved"; return;
    }
  }
  const r = await fetch("/api/save", { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify({ params: S.values, path, overwrite }) });
  const j = await r.json();
  if (r.status === 409 && j.exists) {
    if (window.confirm(`${path} exists. Overwrite it?`)) return save(true);
    $("save-status").textContent = "not saved"; return;
  }
  if (!j.ok) { $("save-status").textContent = ""; setError("save", j.error); return; }
  setError("save", null);
  $("save-status").textContent = `saved ${j.path} — analyse it with: strongarm analyze ${j.path}`;
}

function setupTools() {
  $("undo").addEventListener("click", () => { if (!S.undo.length) return; S.redo.push(snapshot()); restore(S.undo.pop()); });
  $("redo").addEventListener("click", () => { if (!S.redo.length) return; S.undo.push(snapshot()); restore(S.redo.pop()); });
  document.addEventListener("keydown", (e) => {
    if (!(e.ctrlKey || e.metaKey) || e.target.tagName === "INPUT" && e.target.type !== "range") return;
    if (e.key === "z") { e.preventDefault(); $("undo").click(); } else if (e.key === "y") { e.preventDefault(); $("redo").click(); }
  });
  // the answer stored is the one for the values on screen: if it has not been drawn yet (a value typed
  // and the button clicked at once), it is stored when it is; an error stores nothing
  $("store").addEventListener("click", () => { S.storeWanted = true; storeIfDrawn(); });
  $("clear-compare").addEventListener("click", () => { S.compare = null; $("clear-compare").disabled = true; if (S.cheap) drawCheap(); });
  $("save").addEventListener("click", () => save(false));
  $("rate").addEventListener("change", () => {
    const r = $("rate").value.trim() === "" ? null : Number($("rate").value);
    if (r !== null && !(r > 0)) { setError("rate", { field: null, text: "--rate: must be > 0" }); return; }
    setError("rate", null);
    S.rate = r; onChange(); release();
  });
}

// ------------------------------------------------------------------ design panel (background, progress, cancel)
function designOptions() {
  const lines = (id) => $(id).value.split("\n").map(x => x.trim()).filter(Boolean);
  const o = [];
  for (const t of lines("design-tune")) o.push("--tune", t);
  for (const h of lines("design-human")) o.push("--human", h);
  o.push("--objective", $("design-objective").value);
  if ($("design-delay").value.trim() !== "") o.push("--delay-margin", $("design-delay").value.trim());
  if ($("design-rate").checked && S.rate) o.push("--rate", String(S.rate));
  o.push("--seed", String(Math.max(0, Math.round(Number($("design-seed").value) || 0))), "--samples", "16");
  return o;
}
function designDone() { $("design-run").disabled = false; $("design-cancel").disabled = true; $("design-progress").hidden = true; }
// A design holds for the values it does not tune (and the rate it was asked for): greyed when one of
// them differs from the screen.
function designInputs(tuned, withRate) {
  const v = {}; for (const [k, x] of Object.entries(S.values)) if (!tuned.includes(k)) v[k] = x;
  return JSON.stringify([v, withRate ? S.rate : null]);
}
function markDesign() {
  const d = S.designRun;
  $("panel-design").classList.toggle("stale", Boolean(S.design && d && designInputs(d.tuned, d.withRate) !== d.inputs));
}
function drawDesign() {
  designDone();
  const d = S.design, box = $("design-result");
  const esc = (t) => String(t).replace(/[&<>]/g, c => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;" }[c]));
  const rows = d.requirements.map(q => `<tr><td>${esc(q.name)}</td><td>${q.holds ? "holds" : "FAILS"}</td><td>${fmt(q.margin)}</td><td>${esc(q.method)}</td></tr>`).join("");
  const v = d.verified || {}, sim = v.simulated || {};
  box.innerHTML = `<div>design: ${Object.entries(d.design).map(([k, x]) => `<code>${esc(k)} = ${fmt(x, 6)}</code>`).join(", ")}` +
    ` · worst-case ${esc(d.objective.kind)} ${fmt(d.objective.value)}</div>` +
    `<table><tr><th>requirement</th><th></th><th>margin</th><th>method</th></tr>${rows}</table>` +
    `<div>re-verified: spectral ${v.spectral === undefined ? "n/a" : esc(JSON.stringify(v.spectral)).slice(0, 120)}; simulated ${sim.unstable ?? "?"} unstable of ${sim.samples ?? "?"}</div>`;
  $("design-apply").hidden = false;
  markDesign();
}
function setupDesign() {
  const g = S.init.gain, t = g && tun(g);
  if (t) $("design-tune").value = `${g}=${fmt(t.min, 4)}:${fmt(t.max, 4)}`;
  $("design-run").addEventListener("click", () => {
    $("design-run").disabled = true; $("design-cancel").disabled = false; $("design-result").textContent = "running…";
    const options = designOptions();
    const tuned = options.filter((o, i) => i > 0 && options[i - 1] === "--tune").map(o => o.split("=")[0].trim());
    const withRate = options.includes("--rate");
    S.design = null; $("design-apply").hidden = true; markDesign();  // the old design is no longer shown
    S.designRun = { tuned, withRate, inputs: designInputs(tuned, withRate) };
    send("design", { options });
  });
  $("design-cancel").addEventListener("click", () => send("cancel", { key: "design" }));
  $("design-apply").addEventListener("click", () => {
    for (const [k, x] of Object.entries(S.design.design)) { const tt = tun(k); if (tt) { S.values[k] = x; fit(tt, x); syncSlider(tt); S.lastKey = k; } }
    onChange(); release();
  });
}

// ------------------------------------------------------------------ start
async function start() {
  const r = await fetch("/api/init");
  S.init = await r.json();
  $("title").textContent = S.init.title || "";
  $("source").textContent = S.init.source + (S.init.variant ? ` (variant ${S.init.variant})` : "");
  for (const t of S.init.tunables) { S.values[t.key] = t.value; S.base[t.key] = t.value; }
  S.rate = S.init.rate_hz;
  readUrl();
  $("rate").value = S.rate ? String(S.rate) : "";
  buildSliders();
  for (const t of S.init.tunables) { fit(t, S.values[t.key]); syncSlider(t); }
  setupTools(); setupLocusDrag(); setupMapDrag(); setupDesign();
  connect();
  onChange();
  lastCommitted = snapshot();
  release();
  updateUndo();
}
start();
