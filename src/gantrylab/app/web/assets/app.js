// gantrylab app: the page. Every change of a field posts the whole set-up to /api/run and draws the answer.
// window.gantrylab holds what the page shows: the set-up, the last good result, the plotted data, latencies.
"use strict";

// latencies: from a change to the next frame after its redraw [ms]; answerMs: the request's part of it.
const G = (window.gantrylab = {
  setup: {}, result: null, plotted: {}, latencies: [], answerMs: [], runs: 0, busy: false, errors: {}, ready: false,
});
const DEG = 180 / Math.PI;
let META = null;
let pending = null; // time of the oldest change not yet drawn
let inFlight = false;
let again = false;

const $ = (id) => document.getElementById(id);
const el = (tag, attrs = {}, ...kids) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
};

// ---------- the form ----------
function sliderRange(name, value) {
  const v = Number(value);
  if (!isFinite(v)) return null;
  if (["x0", "theta0"].includes(name)) return [-0.5, 0.5];
  if (v === 0) return name.startsWith("k") ? [-1, 1] : [0, 1];
  const a = Math.abs(v);
  if (name.startsWith("k")) return v > 0 ? [0, 2 * v] : [2 * v, 0];
  return [a / 4, 4 * a].map((x) => (v > 0 ? x : -x)).sort((p, q) => p - q);
}

// Centre the slider on the field's value (a preset, a permalink), or only move it when the value fits
// its range (a typed value); a value that is no number leaves the slider where it is.
function setSlider(f, recentre = true) {
  const s = $("s-" + f.name);
  if (!s) return;
  const v = Number($("f-" + f.name).value);
  if ($("f-" + f.name).value.trim() === "" || !isFinite(v)) return;
  const inside = v >= Number(s.min) && v <= Number(s.max) && s.dataset.ranged;
  if (recentre || !inside) {
    const r = sliderRange(f.name, v);
    s.min = r[0]; s.max = r[1]; s.step = (r[1] - r[0]) / 400; s.dataset.ranged = "1";
  }
  s.value = v;
}

function buildForm() {
  for (const f of META.fields) {
    const box = document.querySelector(`fieldset[data-group="${f.group}"]`);
    const row = el("div", { class: "field", id: "row-" + f.name });
    const label = el("label", { for: "f-" + f.name });
    label.append(f.label, f.unit ? el("span", { class: "unit", text: ` [${f.unit}]` }) : "");
    row.append(label);
    let input;
    if (f.choices.length) {
      input = el("select", { id: "f-" + f.name, name: f.name });
      for (const c of f.choices) input.append(el("option", { value: c, text: c || "none" }));
      input.addEventListener("change", () => onPreset(f.name));
    } else {
      input = el("input", { type: "text", id: "f-" + f.name, name: f.name, inputmode: "decimal", spellcheck: "false" });
      input.addEventListener("change", () => { setSlider(f, false); changed(); });
      input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") { input.blur(); } });
    }
    row.append(input);
    if (!f.choices.length && !["limit", "Ts"].includes(f.name)) {
      const s = el("input", { type: "range", id: "s-" + f.name, "aria-label": f.label + " slider" });
      s.addEventListener("input", () => { input.value = s.value; changed(); });
      row.append(s);
    }
    row.append(el("div", { class: "err", id: "err-" + f.name, role: "alert" }));
    box.append(row);
  }
}

function fill(setup) {
  for (const f of META.fields) {
    const v = setup[f.name];
    if (v !== undefined) $("f-" + f.name).value = v;
    setSlider(f);
  }
}

function readSetup() {
  const s = {};
  for (const f of META.fields) s[f.name] = $("f-" + f.name).value.trim();
  return s;
}

function onPreset(name) {
  const v = $("f-" + name).value;
  if (name === "crane" && META.crane_presets[v]) fill(META.crane_presets[v]);
  if (name === "gains" && META.gain_presets[v]) fill(META.gain_presets[v]);
  changed();
}

function changed() {
  if (pending === null) pending = performance.now();
  schedule();
}

// ---------- running ----------
async function schedule() {
  if (inFlight) { again = true; return; }
  inFlight = true; G.busy = true;
  const t0 = pending;
  pending = null;
  const setup = readSetup();
  status("running…");
  let answer;
  const asked = performance.now();
  try {
    const r = await fetch("/api/run", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(setup) });
    answer = await r.json();
  } catch (e) {
    answer = { ok: false, errors: { "": "the app's server does not answer: " + e } };
  }
  G.answerMs.push(performance.now() - asked);
  if (answer.ok) {
    G.setup = answer.setup; G.result = answer; G.errors = {};
    showErrors({});
    draw(answer);
    permalink(answer.setup);
    status(`ran ${answer.runs[0].describe}`);
  } else {
    G.errors = answer.errors || {};
    showErrors(G.errors);
    status("refused: the result shown is of the last accepted set-up", true);
  }
  G.runs += 1;
  requestAnimationFrame(() => {
    if (t0 !== null) G.latencies.push(performance.now() - t0);
    inFlight = false;
    if (again || pending !== null) { again = false; if (pending === null) pending = performance.now(); schedule(); }
    else G.busy = false;
  });
}

function status(text, bad = false) {
  const s = $("status");
  s.textContent = text; s.classList.toggle("bad", bad);
}

function showErrors(errors) {
  for (const f of META.fields) {
    $("err-" + f.name).textContent = errors[f.name] || "";
    $("row-" + f.name).classList.toggle("invalid", f.name in errors);
  }
  $("general-error").textContent = errors[""] || "";
}

function query(setup) {
  const d = META.defaults;
  const p = new URLSearchParams();
  for (const f of META.fields) p.set(f.name, setup[f.name] ?? d[f.name]);
  return p.toString();
}

// The page's address: the closed loop's accepted set-up, then the other pages' fields (prefixed d_, f_).
function permalink(setup) {
  if (setup) G.linked = setup;
  if (!G.linked) return;
  const q = query(G.linked);
  const extra = new URLSearchParams();
  for (const [prefix, ids] of [["d_", document.querySelectorAll("#dform [id^=d-f-]")], ["f_", document.querySelectorAll("#fform [id^=f-f-]")]]) {
    for (const e of ids) extra.set(prefix + e.name, e.value.trim());
  }
  const url = `${location.pathname}?${q}${extra.toString() ? "&" + extra.toString() : ""}${location.hash}`;
  history.replaceState(null, "", url);
  $("permalink").href = url;
  $("dl-csv").href = "/api/run.csv?" + q;
  $("dl-png").href = "/api/figure.png?" + q;
  $("dl-svg").href = "/api/figure.svg?" + q;
}

// ---------- plots ----------
const COLORS = ["#1f5fa8", "#c2571a"];
const REF = "#6b6b6b";
function fmt(v) {
  if (v === null || v === undefined) return "–";
  if (typeof v !== "number") return String(v);
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 1e4 || a < 1e-3 ? v.toExponential(3).replace(/\.?0+e/, "e") : v.toPrecision(4).replace(/\.?0+$/, "");
}

function ticks(lo, hi, n = 5) {
  const span = hi - lo || 1;
  const step0 = span / n;
  const mag = Math.pow(10, Math.floor(Math.log10(step0)));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= step0);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

// Draw series against t in an SVG; record exactly the arrays drawn in G.plotted[id].
function linePlot(id, title, unit, t, series) {
  const W = 520, H = 226, L = 64, R = 10, T = 40, B = 30;
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (const v of s.y) { if (v < lo) lo = v; if (v > hi) hi = v; }
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const pad = (hi - lo) * 0.05; lo -= pad; hi += pad;
  const t0 = t[0], t1 = t[t.length - 1];
  const X = (v) => L + ((v - t0) / (t1 - t0)) * (W - L - R);
  const Y = (v) => T + (1 - (v - lo) / (hi - lo)) * (H - T - B);
  const parts = [`<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 ${W} ${H}" width="100%" role="img" aria-label="${title}">`];
  for (const v of ticks(lo, hi)) {
    parts.push(`<line class="grid" x1="${L}" x2="${W - R}" y1="${Y(v)}" y2="${Y(v)}"/><text x="${L - 4}" y="${Y(v) + 4}" text-anchor="end">${fmt(v)}</text>`);
  }
  for (const v of ticks(t0, t1, 8)) {
    parts.push(`<line class="grid" y1="${T}" y2="${H - B}" x1="${X(v)}" x2="${X(v)}"/><text x="${X(v)}" y="${H - B + 14}" text-anchor="middle">${fmt(v)}</text>`);
  }
  parts.push(`<rect class="axis" x="${L}" y="${T}" width="${W - L - R}" height="${H - T - B}" fill="none"/>`);
  parts.push(`<text x="${(L + W - R) / 2}" y="${H - 3}" text-anchor="middle">t [s]</text>`);
  parts.push(`<text x="${L}" y="14" font-weight="600">${title} [${unit}]</text>`);
  let lx = W - R - 4;
  for (const s of [...series].reverse()) {
    const d = s.y.map((v, i) => `${i ? "L" : "M"}${X(t[i]).toFixed(1)},${Y(v).toFixed(1)}`).join("");
    parts.push(`<path d="${d}" fill="none" stroke="${s.color}" stroke-width="1.4" ${s.dash ? `stroke-dasharray="${s.dash}"` : ""}/>`);
    const w = 6.5 * s.name.length + 26;
    lx -= w;
    parts.push(`<line x1="${lx}" x2="${lx + 14}" y1="27" y2="27" stroke="${s.color}" stroke-width="2" ${s.dash ? `stroke-dasharray="${s.dash}"` : ""}/><text x="${lx + 17}" y="31">${s.name}</text>`);
  }
  parts.push("</svg>");
  $(id).innerHTML = parts.join("");
  G.plotted[id] = { t, unit, series: Object.fromEntries(series.map((s) => [s.name, s.y])) };
}

function draw(answer) {
  const runs = answer.runs;
  const t = runs[0].t;
  const label = (i) => (runs.length > 1 ? (i ? " (B)" : " (A)") : "");
  const deg = (a) => a.map((v) => v * DEG);
  const sx = [], sth = [], sF = [], sv = [];
  runs.forEach((r, i) => {
    const c = COLORS[i], s = r.signals;
    sx.push({ name: "x" + label(i), y: s.x, color: c });
    sth.push({ name: "θ" + label(i), y: deg(s.theta), color: c });
    sF.push({ name: "F" + label(i), y: s.F, color: c });
    sv.push({ name: "ẋ" + label(i), y: s.x_dot, color: c }, { name: "θ̇" + label(i), y: s.theta_dot, color: c, dash: "2 2" });
  });
  sx.push({ name: "x*", y: runs[0].signals.x_ref, color: REF, dash: "5 3" });
  sth.push({ name: "θ*", y: deg(runs[0].signals.theta_ref), color: REF, dash: "5 3" });
  linePlot("plot-x", "cart position x", "m", t, sx);
  linePlot("plot-theta", "sway θ", "deg", t, sth);
  linePlot("plot-F", "force F", "N", t, sF);
  linePlot("plot-v", "speeds ẋ, θ̇", "m/s, rad/s", t, sv);
  metricsTable(runs);
  eigenPlot(runs);
  anim.load(answer);
}

const METRICS = [
  ["max_sway_deg", "max sway", "deg"], ["residual_sway_deg", "residual sway", "deg"],
  ["rms_tracking_error_m", "RMS tracking error", "m"], ["max_tracking_error_m", "max tracking error", "m"],
  ["overshoot_percent", "overshoot", "% of d"], ["settling_time_s", "2 % settling time", "s"],
  ["final_position_error_m", "final position error", "m"], ["max_force_N", "max |F|", "N"],
  ["control_energy_N2s", "∫F² dt", "N² s"], ["mechanical_work_J", "mechanical work", "J"],
];

function metricsTable(runs) {
  const tab = $("metrics");
  tab.innerHTML = "";
  const head = el("tr", {}, el("th", { text: "metric" }));
  runs.forEach((r, i) => head.append(el("th", { class: i ? "b" : "a", text: runs.length > 1 ? (i ? "B: " : "A: ") + r.gains.name : r.gains.name })));
  tab.append(head);
  let notes = [];
  const row = (key, name, unit, values) => {
    const tr = el("tr", { "data-metric": key }, el("td", { text: `${name} [${unit}]` }));
    values.forEach((v, i) => {
      const note = notes[i];
      const td = el("td", { text: v === null ? "never" : fmt(v) });
      if (v === null && note) td.title = note;
      td.dataset.value = v === null ? "null" : JSON.stringify(v);
      tr.append(td);
    });
    tab.append(tr);
  };
  for (const [key, name, unit] of METRICS) {
    notes = runs.map((r) => r.metrics[key.replace(/_s$/, "_note")] || r.metrics[key + "_note"] || "");
    row(key, name, unit, runs.map((r) => r.metrics[key]));
  }
  notes = [];
  row("max_real_part", "max Re λ", "1/s", runs.map((r) => r.max_real_part));
  const tr = el("tr", {}, el("td", { text: "linearised loop" }));
  runs.forEach((r) => tr.append(el("td", { text: r.stable ? "stable" : "UNSTABLE" })));
  tab.append(tr);
}

function eigenPlot(runs) {
  const W = 300, H = 200, M = 30;
  let re = [], im = [];
  runs.forEach((r) => { re = re.concat(r.eigenvalues.re); im = im.concat(r.eigenvalues.im); });
  const rlo = Math.min(-0.1, ...re) * 1.1, rhi = Math.max(0.1, ...re) * 1.1;
  const ih = Math.max(0.1, ...im.map(Math.abs)) * 1.15;
  const X = (v) => M + ((v - rlo) / (rhi - rlo)) * (W - M - 8);
  const Y = (v) => 10 + (1 - (v + ih) / (2 * ih)) * (H - M - 10);
  const p = [`<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 ${W} ${H}" width="300" role="img" aria-label="eigenvalues">`];
  p.push(`<rect x="${X(0)}" y="10" width="${W - 8 - X(0)}" height="${H - M - 10}" fill="#fdecec"/>`);
  p.push(`<line class="axis" x1="${M}" x2="${W - 8}" y1="${Y(0)}" y2="${Y(0)}"/><line class="axis" x1="${X(0)}" x2="${X(0)}" y1="10" y2="${H - M}"/>`);
  p.push(`<text x="${W / 2}" y="${H - 8}" text-anchor="middle">Re λ [1/s]  (${fmt(rlo)} … ${fmt(rhi)})</text>`);
  p.push(`<text x="4" y="14">Im ±${fmt(ih)}</text>`);
  runs.forEach((r, i) => r.eigenvalues.re.forEach((x, k) => {
    const y = r.eigenvalues.im[k];
    p.push(i ? `<rect x="${X(x) - 4}" y="${Y(y) - 4}" width="8" height="8" fill="none" stroke="${COLORS[i]}" stroke-width="1.5"/>`
      : `<path d="M${X(x) - 4},${Y(y) - 4}L${X(x) + 4},${Y(y) + 4}M${X(x) - 4},${Y(y) + 4}L${X(x) + 4},${Y(y) - 4}" stroke="${COLORS[i]}" stroke-width="1.8"/>`);
  }));
  p.push("</svg>");
  $("eig").innerHTML = p.join("");
  const r0 = runs[0];
  $("eig-note").textContent = `${r0.stable ? "stable" : "unstable"}: max Re λ = ${fmt(r0.max_real_part)} 1/s` +
    (runs.length > 1 ? `; B: ${runs[1].stable ? "stable" : "unstable"}, ${fmt(runs[1].max_real_part)} 1/s` : "");
}

// ---------- the animated crane ----------
// An animation of answer.runs[k].signals.{x, theta} on the canvas `ids.canvas`, with a play button and a time slider.
function makeAnim(ids) {
  const a = {
    answer: null, i: 0, playing: false, last: 0,
    load(answer) { this.answer = answer; this.i = Math.min(this.i, answer.runs[0].t.length - 1); this.paint(); },
    paint() {
      const ans = this.answer; if (!ans) return;
      const runs = ans.runs.filter((r) => r.signals);
      if (!runs.length) return;
      const cv = $(ids.canvas), c = cv.getContext("2d");
      const W = cv.width, H = cv.height;
      c.clearRect(0, 0, W, H);
      const l = ans.params.l, r = ans.params.r;
      let xmin = Infinity, xmax = -Infinity;
      for (const run of runs) for (const v of run.signals.x) { xmin = Math.min(xmin, v); xmax = Math.max(xmax, v); }
      xmin = Math.min(xmin, 0) - 0.6 * l; xmax = Math.max(xmax, ans.path.d) + 0.6 * l;
      const s = Math.min((W - 20) / (xmax - xmin), (H - 60) / (1.15 * l + r));
      const X = (v) => 10 + (v - xmin) * s, rail = 34;
      c.strokeStyle = "#555"; c.lineWidth = 3; c.beginPath(); c.moveTo(0, rail); c.lineTo(W, rail); c.stroke();
      c.setLineDash([4, 4]); c.lineWidth = 1; c.strokeStyle = "#999";
      c.beginPath(); c.moveTo(X(ans.path.d), rail); c.lineTo(X(ans.path.d), H); c.stroke(); c.setLineDash([]);
      c.fillStyle = "#666"; c.font = "11px sans-serif"; c.fillText("target d", X(ans.path.d) + 3, H - 6);
      const i = Math.min(this.i, runs[0].t.length - 1);
      runs.forEach((run, k) => {
        const j = Math.min(i, run.t.length - 1);
        const x = run.signals.x[j], th = run.signals.theta[j];
        const col = run.color || COLORS[k];
        c.globalAlpha = k ? 0.75 : 1;
        c.fillStyle = col; c.fillRect(X(x) - 22, rail - 12, 44, 18);
        const px = X(x), py = rail + 6, bx = px + l * s * Math.sin(th), by = py + l * s * Math.cos(th);
        c.strokeStyle = col; c.lineWidth = 2; c.beginPath(); c.moveTo(px, py); c.lineTo(bx, by); c.stroke();
        c.beginPath(); c.arc(bx, by, Math.max(4, r * s), 0, 2 * Math.PI); c.fill();
        c.globalAlpha = 1;
      });
      $(ids.clock).textContent = `t = ${runs[0].t[i].toFixed(2)} s`;
      $(ids.scrub).value = Math.round((1000 * i) / (runs[0].t.length - 1));
    },
    toggle() {
      if (!this.answer) return;
      this.playing = !this.playing; $(ids.play).textContent = this.playing ? "pause" : "play";
      if (this.playing) { if (this.i >= this.answer.runs[0].t.length - 1) this.i = 0; this.last = performance.now(); requestAnimationFrame((n) => this.tick(n)); }
    },
    tick(now) {
      if (!this.playing || !this.answer) return;
      const t = this.answer.runs[0].t, dt = t[1] - t[0];
      const steps = Math.floor((now - this.last) / 1000 / dt);
      if (steps > 0) { this.i = Math.min(t.length - 1, this.i + steps); this.last += steps * dt * 1000; this.paint(); }
      if (this.i >= t.length - 1) { this.toggle(); return; }
      requestAnimationFrame((n) => this.tick(n));
    },
  };
  $(ids.play).addEventListener("click", () => a.toggle());
  $(ids.scrub).addEventListener("input", () => {
    if (!a.answer) return;
    a.i = Math.round((Number($(ids.scrub).value) / 1000) * (a.answer.runs[0].t.length - 1)); a.paint();
  });
  return a;
}
let anim = null;

// ---------- the page Controllers ----------
const D = { meta: null, answer: null, busy: false, runs: 0, errors: {} };
G.designs = D;
let dAnim = null;
const MOVE_METRICS = [
  ["move_time_s", "move time", "s"], ["ratio_nominal", "move time / time-optimal", ""],
  ["max_sway_deg", "max sway", "deg"], ["residual_sway_deg", "residual sway", "deg"],
  ["peak_force_N", "peak |F|", "N"], ["time_at_limit_s", "time at the limit", "s"],
  ["overshoot_m", "overshoot", "m"], ["final_position_error_m", "final position error", "m"],
  ["control_energy_N2s", "∫F² dt", "N² s"], ["mechanical_work_J", "mechanical work", "J"],
];

async function startDesigns() {
  D.meta = await (await fetch("/api/designs/fields")).json();
  const box = document.querySelector('fieldset[data-group="designs"]');
  const labels = D.meta.fields.find((f) => f.name === "_labels").labels;
  for (const f of D.meta.fields.filter((f) => f.name !== "_labels")) {
    const row = el("div", { class: "field", id: "d-row-" + f.name });
    const label = el("label", { for: "d-f-" + f.name });
    label.append(f.label, f.unit ? el("span", { class: "unit", text: ` [${f.unit}]` }) : "");
    let input;
    if (f.choices.length) {
      input = el("select", { id: "d-f-" + f.name, name: f.name });
      for (const c of f.choices) input.append(el("option", { value: c, text: c ? (labels[c] || c) : "none" }));
    } else {
      input = el("input", { type: "text", id: "d-f-" + f.name, name: f.name, inputmode: "decimal", spellcheck: "false" });
    }
    input.value = D.meta.defaults[f.name];
    input.addEventListener("change", runDesigns);
    row.append(label, input, el("div", { class: "err", id: "d-err-" + f.name, role: "alert" }));
    box.append(row);
  }
  $("dform").addEventListener("submit", (ev) => ev.preventDefault());
  dAnim = makeAnim({ canvas: "d-crane", play: "d-play", scrub: "d-scrub", clock: "d-clock" });
}

async function runDesigns() {
  if (!D.meta) return;
  if (D.busy) { D.again = true; return; }
  D.busy = true;
  const setup = {};
  for (const f of D.meta.fields.filter((f) => f.name !== "_labels")) setup[f.name] = $("d-f-" + f.name).value.trim();
  status("designing and running…");
  let answer;
  try {
    answer = await (await fetch("/api/designs", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(setup) })).json();
  } catch (e) { answer = { ok: false, errors: { "": "the app's server does not answer: " + e } }; }
  const errors = answer.ok ? {} : answer.errors || {};
  for (const f of D.meta.fields.filter((f) => f.name !== "_labels")) {
    $("d-err-" + f.name).textContent = errors[f.name] || "";
    $("d-row-" + f.name).classList.toggle("invalid", f.name in errors);
  }
  $("d-general-error").textContent = errors[""] || "";
  if (answer.ok) { D.answer = answer; drawDesigns(answer); permalink(); status("ran " + answer.runs.map((r) => r.label).join(" and ")); }
  else status("refused: the result shown is of the last accepted set-up", true);
  D.runs += 1;
  D.busy = false;
  if (D.again) { D.again = false; runDesigns(); }
}

function drawDesigns(answer) {
  const runs = answer.runs.map((r, i) => ({ ...r, color: COLORS[i] })).filter((r) => r.signals);
  const sx = [], sth = [], sF = [];
  runs.forEach((r) => {
    const c = r.color;
    sx.push({ name: r.label, y: r.signals.x, color: c });
    sth.push({ name: r.label, y: r.signals.theta.map((v) => v * DEG), color: c });
    sF.push({ name: r.label, y: r.signals.F, color: c });
  });
  if (runs.length) {
    const t = runs[0].t;
    linePlot("d-plot-x", "cart position x", "m", t, sx);
    linePlot("d-plot-theta", "sway θ", "deg", t, sth);
    linePlot("d-plot-F", "force F", "N", t, sF);
    dAnim.load({ ...answer, runs });
  }
  const tab = $("d-metrics");
  tab.innerHTML = "";
  const head = el("tr", {}, el("th", { text: "metric" }));
  answer.runs.forEach((r, i) => head.append(el("th", { class: i ? "b" : "a", text: r.label })));
  tab.append(head);
  for (const [key, name, unit] of MOVE_METRICS) {
    const tr = el("tr", { "data-metric": key }, el("td", { text: unit ? `${name} [${unit}]` : name }));
    answer.runs.forEach((r) => {
      const v = r.status === "ok" ? r.metrics[key] : undefined;
      const td = el("td", { text: r.status !== "ok" ? r.status : v === null ? "never" : fmt(v) });
      td.dataset.value = v === undefined || v === null ? "null" : JSON.stringify(v);
      tr.append(td);
    });
    tab.append(tr);
  }
  $("d-notes").textContent = answer.runs.filter((r) => r.note).map((r) => `${r.label}: ${r.note}`).join(" · ");
}

// ---------- the page Free response ----------
const F = { contours: null, answer: null, busy: false, runs: 0, again: false };
G.free = F;
const LEVEL_COLORS = ["#3b4cc0", "#5977e3", "#7b9ff9", "#222222", "#e7745b", "#c0282d", "#7a0403"];
const FREE_FIELDS = [["crane", "crane preset", "", ["paper", "light", "industrial"]], ["level", "energy level E", "J"],
  ["theta0", "release angle", "rad"], ["t_end", "end time", "s"]];

async function startFree() {
  const box = document.querySelector('fieldset[data-group="free"]');
  const d = { crane: "paper", level: "0.0", theta0: "0.0", t_end: "10.0" };
  for (const [name, label, unit, choices] of FREE_FIELDS) {
    const row = el("div", { class: "field", id: "f-row-" + name });
    const lab = el("label", { for: "f-f-" + name });
    lab.append(label, unit ? el("span", { class: "unit", text: ` [${unit}]` }) : "");
    let input;
    if (choices) {
      input = el("select", { id: "f-f-" + name, name });
      for (const c of choices) input.append(el("option", { value: c, text: c }));
    } else input = el("input", { type: "text", id: "f-f-" + name, name, inputmode: "decimal", spellcheck: "false" });
    input.value = d[name];
    input.addEventListener("change", () => (name === "crane" ? loadContours().then(runFree) : runFree()));
    row.append(lab, input, el("div", { class: "err", id: "f-err-" + name, role: "alert" }));
    box.append(row);
  }
  $("fform").addEventListener("submit", (ev) => ev.preventDefault());
}

async function loadContours() {
  const c = await (await fetch("/api/free/contours?crane=" + encodeURIComponent($("f-f-crane").value))).json();
  if (c.ok) { F.contours = c; drawContours(); }
}

const CW = 560, CH = 300, CL = 52, CR = 70, CT = 10, CB = 34;
function contourXY(th, x) {
  const c = F.contours;
  return [CL + ((th - c.theta[0]) / (c.theta[1] - c.theta[0])) * (CW - CL - CR), CT + (1 - (x - c.x[0]) / (c.x[1] - c.x[0])) * (CH - CT - CB)];
}

function drawContours() {
  const c = F.contours; if (!c) return;
  const p = [`<svg xmlns="http://www.w3.org/2000/svg" id="f-svg" viewBox="0 0 ${CW} ${CH}" width="${CW}" role="img" aria-label="energy contours">`];
  p.push(`<defs><clipPath id="f-clip"><rect x="${CL}" y="${CT}" width="${CW - CL - CR}" height="${CH - CT - CB}"/></clipPath></defs>`);
  p.push(`<rect class="axis" x="${CL}" y="${CT}" width="${CW - CL - CR}" height="${CH - CT - CB}" fill="#fbfbfd"/>`);
  for (const v of ticks(c.x[0], c.x[1], 4)) { const [, y] = contourXY(0, v); p.push(`<text x="${CL - 4}" y="${y + 4}" text-anchor="end">${fmt(v)}</text>`); }
  for (const v of ticks(c.theta[0], c.theta[1], 6)) { const [x] = contourXY(v, 0); p.push(`<text x="${x}" y="${CH - CB + 14}" text-anchor="middle">${fmt(v)}</text>`); }
  p.push(`<text x="${(CL + CW - CR) / 2}" y="${CH - 4}" text-anchor="middle">θ [rad]</text><text x="${CL - 4}" y="${CH - 4}" text-anchor="end">x [m]</text>`);
  c.lines.forEach((polys, k) => {
    for (const poly of polys) {
      const d = poly.map(([th, x], i) => { const [a, b] = contourXY(th, x); return `${i ? "L" : "M"}${a.toFixed(1)},${b.toFixed(1)}`; }).join("");
      p.push(`<path d="${d}" fill="none" stroke="${LEVEL_COLORS[k % LEVEL_COLORS.length]}" stroke-width="1.3" clip-path="url(#f-clip)" data-level="${c.levels[k]}"/>`);
    }
    p.push(`<line x1="${CW - CR + 8}" x2="${CW - CR + 22}" y1="${CT + 12 + 14 * k}" y2="${CT + 12 + 14 * k}" stroke="${LEVEL_COLORS[k % LEVEL_COLORS.length]}" stroke-width="2"/><text x="${CW - CR + 26}" y="${CT + 16 + 14 * k}">${fmt(c.levels[k])}</text>`);
  });
  const a = F.answer;
  if (a) {
    const d = a.signals.theta.map((th, i) => { const [u, v] = contourXY(th, a.signals.x[i]); return `${i ? "L" : "M"}${u.toFixed(1)},${v.toFixed(1)}`; }).join("");
    p.push(`<path d="${d}" fill="none" stroke="#1b9e3e" stroke-width="1.6" stroke-dasharray="3 2" clip-path="url(#f-clip)"/>`);
    const [u, v] = contourXY(a.signals.theta[0], a.x0);
    p.push(`<circle cx="${u}" cy="${v}" r="5" fill="#1b9e3e"/>`);
  }
  p.push("</svg>");
  $("f-contours").innerHTML = p.join("");
  $("f-svg").addEventListener("click", pickOnContour);
}

// A click: the nearest point of a contour line gives the level and the release angle (the crane is then
// released at that angle on that level: x from the level, as --on-level does).
function pickOnContour(ev) {
  const c = F.contours, svg = $("f-svg"), box = svg.getBoundingClientRect();
  const u = ((ev.clientX - box.left) / box.width) * CW, v = ((ev.clientY - box.top) / box.height) * CH;
  if (u < CL || u > CW - CR || v < CT || v > CH - CB) return;
  let best = null, theta = 0, dist = Infinity;
  c.lines.forEach((polys, k) => polys.forEach((poly) => poly.forEach(([th, x]) => {
    const [a, b] = contourXY(th, x), d2 = (a - u) ** 2 + (b - v) ** 2;
    if (d2 < dist) { dist = d2; best = k; theta = th; }
  })));
  if (best === null) return;
  $("f-f-theta0").value = String(Number(theta.toFixed(4)));
  $("f-f-level").value = String(c.levels[best]);
  runFree();
}

async function runFree() {
  if (F.busy) { F.again = true; return; }
  F.busy = true;
  const setup = {};
  for (const [name] of FREE_FIELDS) setup[name] = $("f-f-" + name).value.trim();
  status("releasing the crane…");
  let answer;
  try {
    answer = await (await fetch("/api/free", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(setup) })).json();
  } catch (e) { answer = { ok: false, errors: { "": "the app's server does not answer: " + e } }; }
  const errors = answer.ok ? {} : answer.errors || {};
  for (const [name] of FREE_FIELDS) {
    $("f-err-" + name).textContent = errors[name] || "";
    $("f-row-" + name).classList.toggle("invalid", name in errors);
  }
  $("f-general-error").textContent = errors[""] || "";
  if (answer.ok) {
    F.answer = answer;
    const t = answer.t, s = answer.signals, E0 = s.energy[0];
    linePlot("f-plot-theta", "sway θ", "rad", t, [{ name: "θ", y: s.theta, color: COLORS[0] }]);
    linePlot("f-plot-x", "cart position x", "m", t, [{ name: "x", y: s.x, color: COLORS[0] }]);
    linePlot("f-plot-E", "energy error E(t) − E(0)", "J", t, [{ name: "E − E(0)", y: s.energy.map((e) => e - E0), color: COLORS[1] }]);
    drawContours();
    permalink();
    $("f-summary").textContent = `released at θ0 = ${answer.setup.theta0} rad, x0 = ${fmt(answer.x0)} m on ${answer.setup.level} J; ` +
      `energy drift ${answer.drift.toExponential(2)} of the energy scale (bound ${answer.bound.toExponential(1)}): ${answer.trusted ? "trusted" : "NOT TRUSTED"}`;
    status("released the crane");
  } else status("refused: the result shown is of the last accepted set-up", true);
  F.runs += 1;
  F.busy = false;
  if (F.again) { F.again = false; runFree(); }
}

// ---------- pages ----------
function showPage() {
  const page = (location.hash || "#loop").slice(1);
  for (const a of document.querySelectorAll("#pages a")) a.classList.toggle("active", a.dataset.page === page);
  for (const s of document.querySelectorAll(".page")) s.hidden = s.id !== "page-" + page;
  if (page === "designs" && D.meta && !D.answer && !D.busy) runDesigns();
  if (page === "free" && !F.answer && !F.busy) loadContours().then(runFree);
}

async function start() {
  META = await (await fetch("/api/fields")).json();
  buildForm();
  const given = Object.fromEntries(new URLSearchParams(location.search));
  const base = { ...META.defaults };
  if (given.crane && META.crane_presets[given.crane]) Object.assign(base, META.crane_presets[given.crane]);
  if (given.gains && META.gain_presets[given.gains]) Object.assign(base, META.gain_presets[given.gains]);
  const known = Object.fromEntries(Object.entries(given).filter(([k]) => META.fields.some((f) => f.name === k)));
  fill({ ...base, ...known });
  $("form").addEventListener("submit", (ev) => ev.preventDefault());
  anim = makeAnim({ canvas: "crane", play: "play", scrub: "scrub", clock: "clock" });
  await startDesigns();
  await startFree();
  for (const [k, v] of Object.entries(given)) {
    const id = k.startsWith("d_") ? "d-f-" + k.slice(2) : k.startsWith("f_") ? "f-f-" + k.slice(2) : null;
    if (id && $(id)) $(id).value = v;
  }
  $("permalink").addEventListener("click", (ev) => {
    ev.preventDefault();
    if (navigator.clipboard) navigator.clipboard.writeText(location.href).catch(() => {});
    status("permalink: " + location.href);
  });
  $("save").addEventListener("click", save);
  window.addEventListener("hashchange", () => { showPage(); permalink(); });
  showPage();
  G.ready = true;
  changed();
}

start();
