// The hobtwin live view: one hob's section maps, temperatures and doneness, pushed by the twin's
// process as Server-Sent Events (api/hobs/{id}/events), and the list of hobs (api/hobs).
//
// ?hob=ID opens a hob (default: the first one seen); ?updates=N closes the stream after N
// updates (the headless test). For a recording (api/recording answers) the page plays its steps. What is on the screen is also on <body> as data attributes, so a
// test reads the DOM instead of pixels.
"use strict";

const params = new URLSearchParams(location.search);
const stopAfter = params.has("updates") ? Number.parseInt(params.get("updates"), 10) : null;
let hob = params.get("hob");
const view = { points: [], latest: {}, section: null, updates: 0 };

// Colour maps as stops from the low end to the high end of the scale.
const HEAT = ["#000004", "#1b0c41", "#4a0c6b", "#781c6d", "#a52c60", "#cf4446", "#ed6925", "#fb9b06", "#f7d13d", "#fcffa4"];
const WATER = ["#f7fbff", "#deebf7", "#c6dbef", "#9ecae1", "#6baed6", "#4292c6", "#2171b5", "#08519c", "#08306b"];

const $ = (id) => document.getElementById(id);
const sleep = (ms) => new Promise((done) => setTimeout(done, ms));
const fmt = (x, digits = 1) => (x === null || x === undefined || Number.isNaN(x) ? "–" : Number(x).toFixed(digits));
const clock = (s) => {
  if (s === null || s === undefined || !Number.isFinite(s)) return "–";
  const whole = Math.round(s);
  const sign = whole < 0 ? "−" : "";
  const a = Math.abs(whole);
  return `${sign}${Math.floor(a / 60)}:${String(a % 60).padStart(2, "0")}`;
};

function hexRgb(hex) {
  const v = Number.parseInt(hex.slice(1), 16);
  return [(v >> 16) & 255, (v >> 8) & 255, v & 255];
}
const HEAT_RGB = HEAT.map(hexRgb);
const WATER_RGB = WATER.map(hexRgb);

// The colour of a fraction f in [0, 1] along `stops`, interpolated linearly.
function colour(stops, f) {
  const x = Math.min(Math.max(f, 0), 1) * (stops.length - 1);
  const k = Math.min(Math.floor(x), stops.length - 2);
  const t = x - k;
  const a = stops[k], b = stops[k + 1];
  return [0, 1, 2].map((c) => Math.round(a[c] + t * (b[c] - a[c])));
}

// Draws one field of the section on `canvas`: pixels with values coloured over [lo, hi],
// pixels without (outside, or the pan for water) light grey where `background` is set.
function drawMap(canvas, section, values, lo, hi, stops, background) {
  const w = section.width_px, h = section.height_px;
  const image = new ImageData(w, h);
  const span = hi > lo ? hi - lo : 1;
  for (let k = 0; k < w * h; k++) {
    const v = values[k];
    let rgb = null;
    if (v !== null) rgb = colour(stops, (v - lo) / span);
    else if (background && background[k] !== null) rgb = [196, 200, 207];
    if (rgb) {
      image.data.set(rgb, 4 * k);
      image.data[4 * k + 3] = 255;
    }
  }
  const raw = document.createElement("canvas");
  raw.width = w;
  raw.height = h;
  raw.getContext("2d").putImageData(image, 0, 0);
  const scale = Math.max(1, Math.floor(960 / w));
  canvas.width = w * scale;
  canvas.height = h * scale;
  const ctx = canvas.getContext("2d");
  ctx.imageSmoothingEnabled = false;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.drawImage(raw, 0, 0, canvas.width, canvas.height);
}

function drawScale(canvas, stops) {
  const ctx = canvas.getContext("2d");
  for (let x = 0; x < canvas.width; x++) {
    const [r, g, b] = colour(stops, x / (canvas.width - 1));
    ctx.fillStyle = `rgb(${r},${g},${b})`;
    ctx.fillRect(x, 0, 1, canvas.height);
  }
}

function renderSection() {
  const s = view.section;
  if (!s) return;
  const tLo = s.temperature_min_c, tHi = s.temperature_max_c;
  const wLo = s.water_min_kg_m3, wHi = s.water_max_kg_m3;
  if (tLo !== null) drawMap($("map-temperature"), s, s.temperature_c, tLo, tHi, HEAT_RGB, null);
  if (wLo !== null) drawMap($("map-water"), s, s.water_kg_m3, wLo, wHi, WATER_RGB, s.temperature_c);
  $("t-scale-min").textContent = `${fmt(tLo)} °C`;
  $("t-scale-max").textContent = `${fmt(tHi)} °C`;
  $("w-scale-min").textContent = `${fmt(wLo, 0)} kg/m³`;
  $("w-scale-max").textContent = `${fmt(wHi, 0)} kg/m³`;
  $("section-time").textContent = `at ${clock(s.time_s)} · ${s.width_px}×${s.height_px} px of ${fmt(s.pixel_m * 1000, 2)} mm`;
  const d = document.body.dataset;
  d.sectionTime = String(s.time_s);
  d.scaleMin = String(tLo);
  d.scaleMax = String(tHi);
  d.waterScaleMin = String(wLo);
  d.waterScaleMax = String(wHi);
}

// The chart: the cook's temperatures, the target and the forecast of the core drawn ahead.
function renderChart() {
  const canvas = $("chart");
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height;
  const pad = { l: 46, r: 14, t: 10, b: 30 };
  ctx.clearRect(0, 0, W, H);
  const pts = view.points;
  const d = view.latest.doneness || {};
  const target = d.target_c;
  const ahead = [d.core_target_at_s, d.core_target_latest_s].filter(Number.isFinite);
  const now = pts.length ? pts[pts.length - 1].time_s : 0;
  const tMax = Math.max(60, now, ...ahead) * 1.05;
  let yMax = Number.isFinite(target) ? target + 10 : 80;
  let yMin = 0;
  for (const p of pts) {
    for (const v of [p.core_c, p.z2mm_c, p.top_c, p.pan_c]) {
      if (Number.isFinite(v)) {
        yMax = Math.max(yMax, v);
        yMin = Math.min(yMin, v);
      }
    }
  }
  yMax = Math.ceil(yMax / 20) * 20;
  const x = (t) => pad.l + (t / tMax) * (W - pad.l - pad.r);
  const y = (v) => H - pad.b - ((v - yMin) / (yMax - yMin)) * (H - pad.t - pad.b);
  // Grid and axes.
  ctx.strokeStyle = "#e3e7ed";
  ctx.fillStyle = "#5d6878";
  ctx.font = "12px system-ui, sans-serif";
  ctx.lineWidth = 1;
  for (let v = yMin; v <= yMax; v += 20) {
    ctx.beginPath();
    ctx.moveTo(pad.l, y(v));
    ctx.lineTo(W - pad.r, y(v));
    ctx.stroke();
    ctx.fillText(String(v), 8, y(v) + 4);
  }
  const tick = tMax > 900 ? 300 : tMax > 300 ? 120 : 30;
  for (let t = 0; t <= tMax; t += tick) {
    ctx.fillText(clock(t), x(t) - 12, H - 10);
  }
  // The forecast: the band of the core's arrival at the target, the line drawn ahead.
  if (Number.isFinite(target)) {
    const lo = d.core_target_earliest_s, hi = d.core_target_latest_s ?? tMax;
    if (Number.isFinite(lo)) {
      ctx.fillStyle = "rgba(22, 163, 74, 0.15)";
      ctx.fillRect(x(lo), y(target + 4), Math.max(2, x(hi) - x(lo)), y(target - 4) - y(target + 4));
    }
    ctx.setLineDash([4, 4]);
    ctx.strokeStyle = "#16a34a";
    ctx.beginPath();
    ctx.moveTo(pad.l, y(target));
    ctx.lineTo(W - pad.r, y(target));
    ctx.stroke();
    const at = d.core_target_at_s;
    if (Number.isFinite(at) && pts.length && at > now) {
      const last = pts[pts.length - 1];
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(x(now), y(last.core_c));
      ctx.lineTo(x(at), y(target));
      ctx.stroke();
      ctx.fillStyle = "#16a34a";
      ctx.fillText(`core at target ${clock(at)}`, Math.min(x(at) + 4, W - 150), y(target) - 8);
    }
    ctx.setLineDash([]);
    ctx.lineWidth = 1;
  }
  const series = [["core_c", "#b91c1c"], ["z2mm_c", "#ea580c"], ["top_c", "#2563eb"], ["pan_c", "#6b7280"]];
  for (const [key, c] of series) {
    ctx.strokeStyle = c;
    ctx.lineWidth = key === "core_c" ? 2.5 : 1.5;
    ctx.beginPath();
    let drawing = false;
    for (const p of pts) {
      const v = p[key];
      if (!Number.isFinite(v)) {
        drawing = false;
        continue;
      }
      if (drawing) ctx.lineTo(x(p.time_s), y(v));
      else ctx.moveTo(x(p.time_s), y(v));
      drawing = true;
    }
    ctx.stroke();
  }
  ctx.lineWidth = 1;
}

const STATES = {
  idle: "idle", placed: "placed", heating: "heating", predicting: "predicting",
  target_reached: "target reached", safe: "safe", resting: "resting",
};

function card(label, value, sub) {
  return `<div class="card"><div class="label">${label}</div><div class="value">${value}</div><div class="sub">${sub || ""}</div></div>`;
}

function renderCards() {
  const d = view.latest.doneness || {};
  const w = view.latest.weight_loss || {};
  const s = view.latest.shrinkage || {};
  const m = view.latest.moisture || {};
  const c = view.latest.core_temperature || {};
  const now = c.time_s;
  const state = d.state || "–";
  const range = (a, b) => (Number.isFinite(a) ? `range ${clock(a)} – ${Number.isFinite(b) ? clock(b) : "beyond"}` : "");
  const toGo = Number.isFinite(d.core_target_at_s) && Number.isFinite(now) ? `in ${clock(Math.max(0, d.core_target_at_s - now))}` : d.message || "no forecast yet";
  $("cards").innerHTML = [
    card("State", `<span class="state ${state}">${STATES[state] || state}</span>`, `${fmt(d.percent_to_target_pct, 0)} % of ${fmt(d.target_c)} °C`),
    card("Core", `${fmt(c.core_c)} °C`, `2 mm: ${fmt(c.z2mm_c)} °C · top ${fmt(c.top_c)} °C`),
    card("Cold spot", `${fmt(d.cold_spot_c)} °C`, `at r ${fmt(d.cold_spot_r_m * 1000)} mm, z ${fmt(d.cold_spot_z_m * 1000)} mm`),
    card("Core reaches target", clock(d.core_target_at_s), `${toGo} · ${range(d.core_target_earliest_s, d.core_target_latest_s)}`),
    card("Food safety", `${fmt(d.log_reduction)} log`, `of ${fmt(d.lethality_target_log, 0)} · safe at ${clock(d.safe_at_s ?? d.lethality_target_at_s)}`),
    card("Remove at", clock(d.remove_at_s), Number.isFinite(d.rest_core_peak_c) ? `rest peak ${fmt(d.rest_core_peak_c)} °C` : ""),
    card("Weight loss", `${fmt(w.weight_loss_pct, 2)} %`, `evaporated ${fmt(w.evap_loss_pct, 2)} · dripped ${fmt(w.drip_loss_pct, 2)} %`),
    card("Shrinkage", `${fmt(s.shrinkage_pct, 2)} %`, `top radius ${fmt(s.top_radius_m * 1000)} mm · thickness ${fmt(s.mean_thickness_m * 1000)} mm`),
    card("Moisture", `${fmt(m.center_pct)} %`, `lower ${fmt(m.lower_pct)} · upper ${fmt(m.upper_pct)} % (wet basis)`),
    card("Energy supplied", `${fmt((d.energy_supplied_j ?? NaN) / 1000, 1)} kJ`, `absorbed ${fmt((d.energy_absorbed_j ?? NaN) / 1000, 1)} kJ · flips ${d.flips ?? "–"}`),
  ].join("");
}

function render() {
  const status = view.latest.status || {};
  const c = view.latest.core_temperature || {};
  $("hob-name").textContent = `hob ${hob}`;
  const health = document.body.dataset.mode === "recording" ? "recorded session" : status.health || "–";
  $("hob-meta").textContent = [status.scene, health, `${clock(c.time_s)} since placement`].filter(Boolean).join(" · ");
  renderSection();
  renderChart();
  renderCards();
  const d = document.body.dataset;
  d.hob = hob;
  d.updates = String(view.updates);
  if (view.points.length) {
    d.coreFirst = String(view.points[0].core_c);
    d.coreLast = String(view.points[view.points.length - 1].core_c);
    d.timeLast = String(view.points[view.points.length - 1].time_s);
  }
}

async function listHobs() {
  const answer = await fetch("api/hobs");
  if (!answer.ok) throw new Error(`api/hobs: ${answer.status}`);
  return answer.json();
}

function renderHobs(rows) {
  const body = $("hobs").querySelector("tbody");
  body.innerHTML = rows
    .map((r) => {
      const selected = r.hob === hob ? ' class="selected"' : "";
      const link = `?hob=${encodeURIComponent(r.hob)}`;
      const name = r.hob.replace(/[&<>"]/g, (ch) => `&#${ch.charCodeAt(0)};`);
      return `<tr${selected}><td><a href="${link}">${name}</a></td><td>${fmt(r.core_c)} °C</td><td>${STATES[r.state] || r.state || r.health || ""}</td></tr>`;
    })
    .join("");
  document.body.dataset.hobs = String(rows.length);
}

function connect() {
  const query = stopAfter ? `?updates=${stopAfter}` : "";
  const stream = new EventSource(`api/hobs/${encodeURIComponent(hob)}/events${query}`);
  const take = (kind) => (message) => {
    const m = JSON.parse(message.data);
    if (kind === "snapshot") view.points = m.points;
    else view.points.push(...m.points);
    view.latest = m.latest;
    if (m.section) view.section = m.section;
    view.updates += 1;
    $("notice").textContent = "";
    render();
    if (stopAfter && view.updates >= stopAfter) {
      stream.close();
      document.body.dataset.done = "true";
    }
  };
  stream.addEventListener("snapshot", take("snapshot"));
  stream.addEventListener("update", take("update"));
  stream.onerror = () => {
    if (!document.body.dataset.done) $("notice").textContent = "connection lost; retrying…";
  };
}

// A recorded session (hobtwin view FILE.mcap): its steps played back here, with a slider,
// play/pause and speed (?speed=S, ?at=SECONDS, ?paused); each step's section fetched as shown.
function playRecording(timeline) {
  const frames = timeline.frames;
  const d = document.body.dataset;
  hob = timeline.hob;
  d.mode = "recording";
  d.frames = String(frames.length);
  $("player").hidden = false;
  const lastFrame = frames[frames.length - 1];
  renderHobs([{ hob, health: "recorded", core_c: lastFrame.point.core_c, state: (lastFrame.latest.doneness || {}).state }]);
  const seek = $("seek");
  seek.max = String(frames.length - 1);
  let speed = Number(params.get("speed") || 10);
  $("speed").value = String(speed);
  let playing = !params.has("paused");
  const at = Number(params.get("at") || 0);
  let k = Math.max(0, frames.findIndex((f) => f.point.time_s >= at));
  let t = frames[k].point.time_s;
  let drawnFor = -1, loading = false;
  const button = () => { $("play").textContent = playing ? "Pause" : "Play"; };
  const fetchSection = async () => {
    if (loading || drawnFor === k) return;
    loading = true;
    const want = k;
    try {
      const answer = await fetch(`api/recording/section/${want}`);
      if (answer.ok) {
        view.section = await answer.json();
        drawnFor = want;
        renderSection();
      }
    } finally {
      loading = false;
    }
    if (drawnFor !== k) fetchSection();
  };
  const show = (i) => {
    k = i;
    seek.value = String(i);
    view.points = frames.slice(0, i + 1).map((f) => f.point);
    view.latest = frames[i].latest;
    view.updates += 1;
    render();
    $("clock").textContent = `${clock(frames[i].point.time_s)} / ${clock(lastFrame.point.time_s)}`;
    d.frame = String(i);
    fetchSection();
    if ((stopAfter && view.updates >= stopAfter) || i === frames.length - 1) {
      playing = stopAfter ? false : playing && i < frames.length - 1;
      d.done = "true";
      button();
    }
  };
  $("play").onclick = () => {
    if (!playing && k === frames.length - 1) {
      k = 0;
      t = frames[0].point.time_s;
    }
    playing = !playing;
    button();
  };
  seek.oninput = () => {
    t = frames[Number(seek.value)].point.time_s;
    show(Number(seek.value));
  };
  $("speed").onchange = () => { speed = Number($("speed").value); };
  setInterval(() => {
    if (!playing) return;
    t += speed * 0.1;
    let i = k;
    while (i + 1 < frames.length && frames[i + 1].point.time_s <= t) i++;
    if (i !== k) show(i);
    if (k === frames.length - 1) {
      playing = false;
      button();
    }
  }, 100);
  button();
  show(k);
}

async function main() {
  drawScale($("t-scale"), HEAT_RGB);
  drawScale($("w-scale"), WATER_RGB);
  const recorded = await fetch("api/recording").catch(() => null);
  if (recorded && recorded.ok) {
    playRecording(await recorded.json());
    return;
  }
  for (;;) {
    let rows = [];
    try {
      rows = await listHobs();
    } catch (e) {
      $("notice").textContent = `the twin's process does not answer (${e.message}); retrying…`;
    }
    if (!hob && rows.length) hob = rows[0].hob;
    renderHobs(rows);
    if (hob && rows.some((r) => r.hob === hob)) break;
    $("hob-meta").textContent = hob ? `waiting for hob ${hob}…` : "waiting for a hob…";
    await sleep(1000);
  }
  setInterval(() => listHobs().then(renderHobs).catch(() => {}), 2000);
  connect();
}

main();
