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
      if (f.name === "crane") {  // the family's members run on their own page
        const grp = el("optgroup", { label: "the family (page Family)" });
        for (const c of META.members) grp.append(el("option", { value: c, text: c }));
        input.append(grp);
      }
      input.addEventListener("change", () => onPreset(f.name));
    } else {
      input = el("input", { type: "text", id: "f-" + f.name, name: f.name, inputmode: "decimal", spellcheck: "false" });
      input.addEventListener("change", () => { setSlider(f, false); changed(); });
      input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") { input.blur(); } });
    }
    row.append(input);
    if (!f.choices.length && !["limit", "Ts", ...META.no_slider].includes(f.name)) {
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
  if (name === "crane" && META.members.includes(v)) {
    $("f-crane").value = G.setup.crane || "paper";
    MB.loading = true;
    loadMember(v).then(() => { MB.loading = false; location.hash = "#member"; memberChanged(); });
    return;
  }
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
  s.textContent = text; s.title = text; s.classList.toggle("bad", bad);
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
  for (const [prefix, ids] of [["d_", document.querySelectorAll("#dform [id^=d-f-]")], ["f_", document.querySelectorAll("#fform [id^=f-f-]")], ["m_", document.querySelectorAll("#mform [id^=m-f-]")], ["o_", document.querySelectorAll("#oform [id^=o-f-]")]]) {
    for (const e of ids) extra.set(prefix + e.name, e.value.trim());
  }
  if (!MB.meta) for (const [k, v] of Object.entries(MB.given || {})) extra.set("m_" + k, v);  // Family not built yet
  const url = `${location.pathname}?${q}${extra.toString() ? "&" + extra.toString() : ""}${location.hash}`;
  history.replaceState(null, "", url);
  $("permalink").href = url;
  $("m-permalink").href = url;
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

function eigenPlot(runs, prefix = "") {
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
  $(prefix + "eig").innerHTML = p.join("");
  const r0 = runs[0];
  $(prefix + "eig-note").textContent = `${r0.stable ? "stable" : "unstable"}: max Re λ = ${fmt(r0.max_real_part)} 1/s` +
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


// ---------- the page Family ----------
// A member of the crane family with its LQR on the compiled engine; the fields depend on the member.
const MB = { meta: null, answer: null, busy: false, runs: 0, again: false, pending: null, latencies: [], answerMs: [], errors: {}, plotted: {} };
G.member = MB;
const TRAVEL_COLORS = { x: "#1f5fa8", y: "#2e8b57", l: "#8e44ad" };
const SWAY_COLORS = ["#c0392b", "#8e44ad", "#d35400", "#16a085"];

async function loadMember(crane, values = {}) {
  const meta = await (await fetch("/api/member/fields?crane=" + encodeURIComponent(crane))).json();
  if (!meta.ok) { $("m-general-error").textContent = Object.values(meta.errors).join(" "); return false; }
  MB.meta = meta;
  for (const g of ["m-crane", "m-task"]) {
    const box = document.querySelector(`fieldset[data-group="${g}"]`);
    box.querySelectorAll(".field").forEach((e) => e.remove());
  }
  const fields = [{ name: "crane", label: "member preset", unit: "", group: "crane", choices: meta.members }, ...meta.fields];
  for (const f of fields) {
    const box = document.querySelector(`fieldset[data-group="m-${f.group}"]`);
    const row = el("div", { class: "field", id: "m-row-" + f.name });
    const label = el("label", { for: "m-f-" + f.name });
    label.append(f.label, f.unit ? el("span", { class: "unit", text: ` [${f.unit}]` }) : "");
    let input;
    if (f.choices) {
      input = el("select", { id: "m-f-" + f.name, name: f.name });
      for (const c of f.choices) input.append(el("option", { value: c, text: c }));
      input.addEventListener("change", () => loadMember(input.value).then(memberChanged));
    } else {
      input = el("input", { type: "text", id: "m-f-" + f.name, name: f.name, inputmode: "decimal", spellcheck: "false" });
      input.addEventListener("change", () => { memberSlider(f.name, false); memberChanged(); });
      input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") input.blur(); });
    }
    row.append(label, input);
    if (!f.choices) {
      const sl = el("input", { type: "range", id: "m-s-" + f.name, "aria-label": f.label + " slider" });
      sl.addEventListener("input", () => { input.value = sl.value; memberChanged(); });
      row.append(sl);
    }
    row.append(el("div", { class: "err", id: "m-err-" + f.name, role: "alert" }));
    box.append(row);
  }
  const given = { ...meta.defaults, ...values, crane };
  for (const f of fields) { $("m-f-" + f.name).value = given[f.name] ?? ""; memberSlider(f.name, true); }
  const overhead = meta.type === "overhead";
  $("m-persp").hidden = !overhead; $("m-top").hidden = !overhead;
  $("m-view-title").textContent = overhead ? "The crane: side view (x–z), perspective, top view (x–y)" : "The crane, side view";
  return true;
}

function memberSlider(name, recentre) {
  const s = $("m-s-" + name), f = $("m-f-" + name);
  if (!s) return;
  s.hidden = f.value.trim() === "";  // an empty band: the design's default, no slider
  if (s.hidden || !isFinite(Number(f.value))) return;
  const v = Number(f.value);
  const inside = v >= Number(s.min) && v <= Number(s.max) && s.dataset.ranged;
  if (recentre || !inside) {
    const r = v === 0 ? [0, 1] : [Math.abs(v) / 4, 4 * Math.abs(v)].map((x) => (v > 0 ? x : -x)).sort((p, q) => p - q);
    s.min = r[0]; s.max = r[1]; s.step = (r[1] - r[0]) / 400; s.dataset.ranged = "1";
  }
  s.value = v;
}

function memberSetup() {
  const out = {};
  for (const e of document.querySelectorAll("#mform [id^=m-f-]")) out[e.name] = e.value.trim();
  return out;
}

function memberChanged() {
  if (MB.pending === null) MB.pending = performance.now();
  runMember();
}

async function runMember() {
  if (!MB.meta) return;
  if (MB.busy) { MB.again = true; return; }
  MB.busy = true;
  const t0 = MB.pending;
  MB.pending = null;
  const setup = memberSetup();
  status("running the member's LQR…");
  let answer;
  const asked = performance.now();
  try {
    answer = await (await fetch("/api/member", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(setup) })).json();
  } catch (e) { answer = { ok: false, errors: { "": "the app's server does not answer: " + e } }; }
  MB.answerMs.push(performance.now() - asked);
  const errors = answer.ok ? {} : answer.errors || {};
  MB.errors = errors;
  for (const e of document.querySelectorAll("#mform .field")) {
    const name = e.id.slice("m-row-".length);
    $("m-err-" + name).textContent = errors[name] || "";
    e.classList.toggle("invalid", name in errors);
  }
  $("m-general-error").textContent = errors[""] || "";
  if (answer.ok) { MB.answer = answer; drawMember(answer); permalink(); status(`ran ${answer.setup.crane}: LQR on the compiled engine`); }
  else status("refused: the result shown is of the last accepted set-up", true);
  MB.runs += 1;
  requestAnimationFrame(() => {
    if (t0 !== null) MB.latencies.push(performance.now() - t0);
    MB.busy = false;
    if (MB.again || MB.pending !== null) { MB.again = false; if (MB.pending === null) MB.pending = performance.now(); runMember(); }
  });
}

const UNIT = { x: "m", y: "m", l: "m" };
function drawMember(a) {
  const t = a.t, s = a.signals;
  const travel = a.coordinates.filter((c) => !a.sway.includes(c));
  const tr = travel.map((c) => ({ name: c, y: s[c], color: TRAVEL_COLORS[c] || COLORS[0] }));
  tr.push({ name: "x*", y: s.x_ref, color: REF, dash: "5 3" });
  linePlot("m-plot-travel", travel.join(", "), travel.map((c) => UNIT[c]).join(", "), t, tr);
  const sw = a.sway.map((c, k) => ({ name: c, y: s[c].map((v) => v * DEG), color: SWAY_COLORS[k] }));
  sw.push({ name: "rope from vertical", y: s.sway.map((v) => v * DEG), color: REF, dash: "2 2" });
  linePlot("m-plot-sway", "sway " + a.sway.join(", "), "deg", t, sw);
  linePlot("m-plot-u", "inputs " + a.inputs.join(", "), "N", t, a.inputs.map((u, k) => ({ name: u, y: s[u], color: [COLORS[0], "#2e8b57", "#8e44ad"][k % 3] })));
  MB.plotted = { travel: G.plotted["m-plot-travel"], sway: G.plotted["m-plot-sway"], u: G.plotted["m-plot-u"] };
  const tab = $("m-metrics");
  tab.innerHTML = "";
  tab.append(el("tr", {}, el("th", { text: "metric" }), el("th", { class: "a", text: a.setup.crane })));
  const rows = METRICS.filter(([k]) => k !== "max_force_N").map(([k, n, u]) => [k, k.includes("sway") ? n + " (rope)" : n, k === "control_energy_N2s" ? "N² s, of F_x" : k === "mechanical_work_J" ? "J, of F_x" : u])
    .concat(a.inputs.map((u) => [`max_abs_${u}`, `max |${u} − ${u}(rest)|`, "N"]));
  for (const [key, name, unit] of rows) {
    const v = a.metrics[key];
    const td = el("td", { text: v === null ? "never" : fmt(v) });
    td.dataset.value = v === null || v === undefined ? "null" : JSON.stringify(v);
    tab.append(el("tr", { "data-metric": key }, el("td", { text: `${name} [${unit}]` }), td));
  }
  const rr = el("td", { text: fmt(a.max_real_part) }); rr.dataset.value = JSON.stringify(a.max_real_part);
  tab.append(el("tr", { "data-metric": "max_real_part" }, el("td", { text: "max Re λ [1/s]" }), rr));
  eigenPlot([a], "m-");
  mAnim.load(a);
  const q = new URLSearchParams(a.setup).toString();  // the shown run's set-up, not a refused edit
  for (const [id, route] of [["m-dl-csv", "run.csv"], ["m-dl-png", "figure.png"], ["m-dl-svg", "figure.svg"]]) $(id).href = `/api/member/${route}?${q}`;
}

// The member drawn at sample i of its points: side view (x against the vertical), and for an overhead
// crane a perspective view and the top view (x–y).
const mAnim = {
  a: null, i: 0, playing: false, last: 0,
  load(a) { this.a = a; this.i = Math.min(this.i, a.points.t.length - 1); this.paint(); },
  paint() {
    const a = this.a; if (!a) return;
    const P = a.points, n = P.t.length, i = Math.min(this.i, n - 1), up = a.type === "overhead" ? 2 : 1;
    const all = (k) => [...P.top, ...P.hook, ...P.payload].map((p) => p[k]);
    const xs = all(0).concat([0, a.path.d]), zs = all(up).concat([0]);
    const span = (v) => [Math.min(...v), Math.max(...v)];
    const [x0, x1] = span(xs), [z0, z1] = span(zs), reach = Math.max(z1 - z0, 1e-3);
    // side view
    { const cv = $("m-side"), c = cv.getContext("2d"), W = cv.width, H = cv.height;
      c.clearRect(0, 0, W, H);
      const lo = x0 - 0.3 * reach, hi = x1 + 0.3 * reach;
      const k = Math.min((W - 20) / (hi - lo), (H - 50) / reach);
      const X = (v) => 10 + (v - lo) * k, Z = (v) => 30 + (z1 - v) * k;
      c.strokeStyle = "#555"; c.lineWidth = 3; c.beginPath(); c.moveTo(0, Z(0)); c.lineTo(W, Z(0)); c.stroke();
      c.setLineDash([4, 4]); c.lineWidth = 1; c.strokeStyle = "#999"; c.beginPath(); c.moveTo(X(a.path.d), Z(0)); c.lineTo(X(a.path.d), H); c.stroke(); c.setLineDash([]);
      c.fillStyle = "#666"; c.font = "11px sans-serif"; c.fillText("target d", X(a.path.d) + 3, H - 6);
      c.fillText(a.type === "overhead" ? "side view: x (right), z (up)" : "side view", 6, 14);
      const tp = P.top[i], hk = P.hook[i], pl = P.payload[i];
      c.fillStyle = COLORS[0]; c.fillRect(X(tp[0]) - 18, Z(0) - 10, 36, 14);
      c.strokeStyle = COLORS[0]; c.lineWidth = 2; c.beginPath(); c.moveTo(X(tp[0]), Z(tp[up])); c.lineTo(X(hk[0]), Z(hk[up])); c.lineTo(X(pl[0]), Z(pl[up])); c.stroke();
      c.beginPath(); c.arc(X(hk[0]), Z(hk[up]), 3, 0, 2 * Math.PI); c.fill();
      c.fillStyle = COLORS[1]; c.beginPath(); c.arc(X(pl[0]), Z(pl[up]), 6, 0, 2 * Math.PI); c.fill(); }
    if (a.type === "overhead") {
      const ys = all(1).concat([0]), [y0, y1] = span(ys), wide = Math.max(y1 - y0, x1 - x0, reach) * 0.6;
      // top view
      { const cv = $("m-top"), c = cv.getContext("2d"), W = cv.width, H = cv.height;
        c.clearRect(0, 0, W, H);
        const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2, k = (Math.min(W, H) - 40) / (2 * wide);
        const X = (v) => W / 2 + (v - cx) * k, Y = (v) => H / 2 - (v - cy) * k;
        c.fillStyle = "#666"; c.font = "11px sans-serif"; c.fillText("top view: x (right), y (up)", 6, 14);
        c.strokeStyle = "#aaa"; c.lineWidth = 1; c.beginPath();
        for (let j = 0; j <= i; j++) { const p = P.payload[j]; j ? c.lineTo(X(p[0]), Y(p[1])) : c.moveTo(X(p[0]), Y(p[1])); } c.stroke();
        const tp = P.top[i], pl = P.payload[i];
        c.strokeStyle = "#555"; c.lineWidth = 3; c.beginPath(); c.moveTo(X(tp[0]), 24); c.lineTo(X(tp[0]), H - 10); c.stroke();
        c.fillStyle = COLORS[0]; c.fillRect(X(tp[0]) - 8, Y(tp[1]) - 8, 16, 16);
        c.fillStyle = COLORS[1]; c.beginPath(); c.arc(X(pl[0]), Y(pl[1]), 5, 0, 2 * Math.PI); c.fill(); }
      // perspective: azimuth 35°, elevation 25°
      { const cv = $("m-persp"), c = cv.getContext("2d"), W = cv.width, H = cv.height;
        c.clearRect(0, 0, W, H);
        const az = 35 * Math.PI / 180, el = 25 * Math.PI / 180;
        const proj = ([x, y, z]) => { const u = x * Math.cos(az) - y * Math.sin(az); const w = x * Math.sin(az) + y * Math.cos(az); return [u, z * Math.cos(el) + w * Math.sin(el)]; };
        const yl = [Math.min(y0, -0.2 * reach), Math.max(y1, 0.2 * reach)], xl = [x0 - 0.2 * reach, x1 + 0.2 * reach], zf = z0 - 0.1 * reach;
        const corners = [[xl[0], yl[0], 0], [xl[1], yl[0], 0], [xl[0], yl[1], 0], [xl[1], yl[1], 0], [xl[0], yl[0], zf], [xl[1], yl[1], zf]].map(proj);
        const us = corners.map((p) => p[0]), vs = corners.map((p) => p[1]);
        const ul = Math.min(...us), uh = Math.max(...us), vl = Math.min(...vs), vh = Math.max(...vs);
        const k = Math.min((W - 30) / (uh - ul), (H - 40) / (vh - vl));
        const S = (p) => { const [u, v] = proj(p); return [15 + (u - ul) * k, 28 + (vh - v) * k]; };
        const line = (pts, col, w) => { c.strokeStyle = col; c.lineWidth = w; c.beginPath(); pts.map(S).forEach(([u, v], j) => (j ? c.lineTo(u, v) : c.moveTo(u, v))); c.stroke(); };
        c.fillStyle = "#666"; c.font = "11px sans-serif"; c.fillText("perspective", 6, 14);
        line([[xl[0], yl[0], zf], [xl[1], yl[0], zf], [xl[1], yl[1], zf], [xl[0], yl[1], zf], [xl[0], yl[0], zf]], "#ddd", 1);
        line([[xl[0], yl[0], 0], [xl[1], yl[0], 0]], "#555", 3); line([[xl[0], yl[1], 0], [xl[1], yl[1], 0]], "#555", 3);
        const tp = P.top[i], hk = P.hook[i], pl = P.payload[i];
        line([[tp[0], yl[0], 0], [tp[0], yl[1], 0]], "#17324d", 4);
        line([tp, [tp[0], tp[1], zf]], "#bbb", 1);
        line([tp, hk, pl], COLORS[0], 2);
        const [su, sv] = S([pl[0], pl[1], zf]); c.fillStyle = "#ccc"; c.beginPath(); c.ellipse(su, sv, 6, 3, 0, 0, 2 * Math.PI); c.fill();
        const [tu, tv] = S(tp); c.fillStyle = COLORS[0]; c.fillRect(tu - 7, tv - 5, 14, 10);
        const [pu, pv] = S(pl); c.fillStyle = COLORS[1]; c.beginPath(); c.arc(pu, pv, 6, 0, 2 * Math.PI); c.fill(); }
    }
    $("m-clock").textContent = `t = ${P.t[i].toFixed(2)} s`;
    $("m-scrub").value = Math.round((1000 * i) / (n - 1));
  },
  toggle() {
    if (!this.a) return;
    this.playing = !this.playing; $("m-play").textContent = this.playing ? "pause" : "play";
    if (this.playing) { if (this.i >= this.a.points.t.length - 1) this.i = 0; this.last = performance.now(); requestAnimationFrame((n) => this.tick(n)); }
  },
  tick(now) {
    if (!this.playing || !this.a) return;
    const t = this.a.points.t, dt = t[1] - t[0], steps = Math.floor((now - this.last) / 1000 / dt);
    if (steps > 0) { this.i = Math.min(t.length - 1, this.i + steps); this.last += steps * dt * 1000; this.paint(); }
    if (this.i >= t.length - 1) { this.toggle(); return; }
    requestAnimationFrame((n) => this.tick(n));
  },
};

// ---------- the page Modes ----------
const O = { answer: null, busy: false, runs: 0, again: false };
G.modes = O;
const MODE_FIELDS = [["crane", "crane preset", "", ["paper", "light", "industrial"]], ["mode", "released on mode", "", ["1", "2"]],
  ["amplitude", "its angle amplitude", "rad"], ["t_end", "end time", "s"]];

function startModes() {
  const box = document.querySelector('fieldset[data-group="modes"]');
  const d = { crane: "paper", mode: "1", amplitude: "0.05", t_end: "10.0" };
  for (const [name, label, unit, choices] of MODE_FIELDS) {
    const row = el("div", { class: "field", id: "o-row-" + name });
    const lab = el("label", { for: "o-f-" + name });
    lab.append(label, unit ? el("span", { class: "unit", text: ` [${unit}]` }) : "");
    let input;
    if (choices) { input = el("select", { id: "o-f-" + name, name }); for (const c of choices) input.append(el("option", { value: c, text: c })); }
    else input = el("input", { type: "text", id: "o-f-" + name, name, inputmode: "decimal", spellcheck: "false" });
    input.value = d[name];
    input.addEventListener("change", runModes);
    row.append(lab, input, el("div", { class: "err", id: "o-err-" + name, role: "alert" }));
    box.append(row);
  }
  $("oform").addEventListener("submit", (ev) => ev.preventDefault());
}

async function runModes() {
  if (O.busy) { O.again = true; return; }
  O.busy = true;
  const setup = {};
  for (const [name] of MODE_FIELDS) setup[name] = $("o-f-" + name).value.trim();
  let answer;
  try {
    answer = await (await fetch("/api/modes", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(setup) })).json();
  } catch (e) { answer = { ok: false, errors: { "": "the app's server does not answer: " + e } }; }
  const errors = answer.ok ? {} : answer.errors || {};
  for (const [name] of MODE_FIELDS) { $("o-err-" + name).textContent = errors[name] || ""; $("o-row-" + name).classList.toggle("invalid", name in errors); }
  $("o-general-error").textContent = errors[""] || "";
  if (answer.ok) {
    O.answer = answer;
    const m = answer.modes, tab = $("o-table");
    tab.innerHTML = "";
    tab.append(el("tr", {}, el("th", { text: "" }), el("th", { text: "mode 1" }), el("th", { text: "mode 2" })));
    const rows = [["omega_rad_s", "ω [rad/s]", (v) => v], ["frequency_hz", "f [Hz]", (v) => v], ["period_s", "period [s]", (v) => v]];
    for (const [key, name, f] of rows) {
      const tr = el("tr", { "data-metric": key }, el("td", { text: name }));
      m[key].forEach((v) => { const td = el("td", { text: fmt(f(v)) }); td.dataset.value = JSON.stringify(v); tr.append(td); });
      tab.append(tr);
    }
    ["θ", "x"].forEach((c, j) => {
      const tr = el("tr", { "data-metric": "shape_" + j }, el("td", { text: `shape: ${c} [${j ? "m" : "rad"}, largest 1]` }));
      m.mode_shapes.forEach((sh) => tr.append(el("td", { text: fmt(sh[j]) })));
      tab.append(tr);
    });
    const t = answer.t, s = answer.signals;
    linePlot("o-plot-eta", "θ and x", "rad, m", t, [{ name: "θ", y: s.theta, color: COLORS[0] }, { name: "x", y: s.x, color: COLORS[1] }]);
    linePlot("o-plot-xi", "modal coordinates ξ1, ξ2", "√kg m", t, [{ name: "ξ1", y: s.xi1, color: "#2e8b57" }, { name: "ξ2", y: s.xi2, color: "#8e44ad" }]);
    status(`released on mode ${answer.setup.mode}`);
    permalink();
  } else status("refused: the result shown is of the last accepted set-up", true);
  O.runs += 1;
  O.busy = false;
  if (O.again) { O.again = false; runModes(); }
}

// ---------- open in report ----------
// Starts gantrylab reproduce for the page's set-up on the server, then shows its progress and where it is.
const REPORT = { status: null };
G.report = REPORT;
async function openReport(page) {
  const note = $(page === "member" ? "m-report-note" : "report-note");
  const setup = page === "member" ? memberSetup() : readSetup();
  let answer;
  try {
    answer = await (await fetch("/api/report", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ page, setup }) })).json();
  } catch (e) { answer = { ok: false, errors: { "": "the app's server does not answer: " + e } }; }
  if (!answer.ok) { note.textContent = "not started: " + Object.values(answer.errors).join(" "); return; }
  const poll = async () => {
    const st = await (await fetch("/api/report")).json();
    REPORT.status = st;
    const last = st.lines.length ? st.lines[st.lines.length - 1] : "starting";
    if (st.state === "running") { note.textContent = `writing the report of ${st.what} into ${st.folder}: ${last}`; setTimeout(poll, 1000); }
    else if (st.state === "done") note.textContent = `written: ${st.report}` + (st.exit_code ? " (a check failed: see the report)" : "");
    else note.textContent = `the report failed: ${st.error}`;
  };
  poll();
}

// ---------- pages ----------
function showPage() {
  const page = (location.hash || "#loop").slice(1);
  for (const a of document.querySelectorAll("#pages a")) a.classList.toggle("active", a.dataset.page === page);
  for (const s of document.querySelectorAll(".page")) s.hidden = s.id !== "page-" + page;
  if (page === "designs" && D.meta && !D.answer && !D.busy) runDesigns();
  if (page === "free" && !F.answer && !F.busy) loadContours().then(runFree);
  if (page === "member" && !MB.meta && !MB.loading) {
    MB.loading = true;
    loadMember(MB.given.crane || "inteco-3dcrane", MB.given).then(() => { MB.loading = false; memberChanged(); });
  } else if (page === "member" && MB.meta && !MB.answer && !MB.busy) memberChanged();
  if (page === "modes" && !O.answer && !O.busy) runModes();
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
  startModes();
  // the page Family is built when first shown (a member's fields need its model)
  MB.given = Object.fromEntries(Object.entries(given).filter(([k]) => k.startsWith("m_")).map(([k, v]) => [k.slice(2), v]));
  $("mform").addEventListener("submit", (ev) => ev.preventDefault());
  $("m-play").addEventListener("click", () => mAnim.toggle());
  $("m-scrub").addEventListener("input", () => { if (mAnim.a) { mAnim.i = Math.round((Number($("m-scrub").value) / 1000) * (mAnim.a.points.t.length - 1)); mAnim.paint(); } });
  for (const [k, v] of Object.entries(given)) {
    const id = k.startsWith("d_") ? "d-f-" + k.slice(2) : k.startsWith("f_") ? "f-f-" + k.slice(2) : k.startsWith("o_") ? "o-f-" + k.slice(2) : null;
    if (id && $(id)) $(id).value = v;
  }
  $("permalink").addEventListener("click", (ev) => {
    ev.preventDefault();
    if (navigator.clipboard) navigator.clipboard.writeText(location.href).catch(() => {});
    status("permalink: " + location.href);
  });
  $("save").addEventListener("click", save);
  $("report").addEventListener("click", () => openReport("loop"));
  $("m-report").addEventListener("click", () => openReport("member"));
  window.addEventListener("hashchange", () => { showPage(); permalink(); });
  showPage();
  G.ready = true;
  changed();
}

start();
