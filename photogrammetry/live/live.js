// stereotrack live: the site in plan (east right, north up, equal scale) with each person's last window_s seconds
// of trajectory, the latest point's 1-sigma error ellipse, and the cameras' overlay images, updated from the
// server's event stream (Server-Sent Events: EventSource reconnects by itself and resumes with Last-Event-ID).
// Coordinates are the site's local ENU metres. Plain JavaScript on a canvas, no framework and no library: nothing
// to install or vendor, and a plan view, a few ellipses and an EventSource are a few hundred lines that a library
// would not shorten.
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const canvas = document.getElementById("canvas");
const ctx = canvas.getContext("2d");
const connLine = document.getElementById("conn");
const statusLine = document.getElementById("status");
const tracksBody = document.querySelector("#tracks tbody");
const PALETTE = ["#ff5c8a", "#4cc2ff", "#c38bff", "#ffe14d", "#3ddbd9", "#ff4040", "#b4f05a", "#9aa5ff"];
const CAMERA_COLOUR = "#e6edf3";
const ROLE_COLOUR = { control: "#7ee787", check: "#ffa657" };
const BACKGROUND = "#15161a";
const MARGIN_PX = 40;
const OVERLAY_MIN_MS = 200;  // an overlay image is fetched at most 5 times a second
const RECONNECT_MS = 2000;  // after the browser gives up (a refused stream): a fresh EventSource
const SEQS_KEPT = 100000;  // received seq numbers kept for the page's own checks (and the tests')
const ELLIPSE_STEPS = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000];
const ELLIPSE_MIN_PX = 6;
const ELLIPSE_MAX_PX = 40;

const live = {
  ready: false, scene: null, source: null, stream: null,
  received: 0,  // distinct updates received
  drawn: 0,  // updates whose positions reached the canvas (redraws are coalesced to animation frames)
  redraws: 0, pending: 0, scheduled: false,
  lastSeq: 0, seqs: [], duplicates: 0, missed: 0, errors: 0, state: "connecting",
  tracks: new Map(),  // id -> {colour, points: [{t, e, n}], last: the latest position}
  colours: new Map(), now: null, utc: null, latency: null, status: {},
  ellipseScale: 1, view: null, overlays: new Map(),
  ids() { return [...live.tracks.keys()].sort(); },
  colour(id) { return colourOf(id); },
  latest(id) { const t = live.tracks.get(id); return t ? t.last : null; },
  // canvas (backing-store) pixel of a local ENU point, as drawn by the last redraw
  pixel(e, n) {
    const q = toCanvas(e, n), r = window.devicePixelRatio || 1;
    return { x: q.x * r, y: q.y * r };
  },
};
window.livePage = live;

function colourOf(id) {
  if (!live.colours.has(id)) live.colours.set(id, PALETTE[live.colours.size % PALETTE.length]);
  return live.colours.get(id);
}

function setState(state, text) {
  live.state = state;
  connLine.textContent = text || state;
  connLine.className = state;
}

// ---- the stream ----------------------------------------------------------------------------------------------
function connect() {
  // last=0 on the first connection: the server replays its ring, so a page opened late shows the trails at once;
  // the browser's own reconnects send Last-Event-ID, which the server prefers to the query.
  const url = `/api/events?token=${encodeURIComponent(TOKEN)}&last=${live.lastSeq}`;
  const source = new EventSource(url);
  live.source = source;
  source.onopen = () => { setState("live"); live.ready = live.scene !== null; };
  source.addEventListener("hello", (event) => {
    const hello = JSON.parse(event.data);
    if (live.stream !== null && hello.stream !== live.stream) restarted();
    live.stream = hello.stream;
  });
  source.onmessage = (event) => receive(JSON.parse(event.data));
  source.onerror = () => {
    live.errors += 1;
    if (source.readyState === EventSource.CLOSED) {  // refused (403, 503): the browser does not retry by itself
      setState("closed", "disconnected, retrying");
      source.close();
      setTimeout(() => { if (live.source === source) connect(); }, RECONNECT_MS);
    } else {
      setState("reconnecting");
    }
  };
}

function restarted() {  // a new server on the same address: its seqs start again
  live.tracks.clear();
  live.lastSeq = 0;
  live.now = null;
  schedule();
}

function receive(update) {
  live.seqs.push(update.seq);
  if (live.seqs.length > SEQS_KEPT) live.seqs.splice(0, live.seqs.length - SEQS_KEPT / 2);
  if (update.seq <= live.lastSeq) { live.duplicates += 1; return; }
  if (live.lastSeq > 0 && update.seq > live.lastSeq + 1) live.missed += update.seq - live.lastSeq - 1;
  live.lastSeq = update.seq;
  live.received += 1;
  live.utc = update.utc || null;
  live.latency = update.latency_ms;
  live.status = update.status || {};
  apply(update);
  for (const name of update.overlays || []) refreshOverlay(name);
}

function apply(update) {
  let now = live.now === null ? -Infinity : live.now;
  if (Number.isFinite(update.t_s)) now = Math.max(now, update.t_s);
  for (const p of update.positions || []) {
    if (!Number.isFinite(p.e_m) || !Number.isFinite(p.n_m)) continue;
    let track = live.tracks.get(p.id);
    if (!track) { track = { colour: colourOf(p.id), points: [], last: null }; live.tracks.set(p.id, track); }
    const t = Number.isFinite(p.t_s) ? p.t_s : update.t_s;
    track.points.push({ t, e: p.e_m, n: p.n_m });
    track.last = p;
    if (Number.isFinite(t)) now = Math.max(now, t);
  }
  if (Number.isFinite(now)) live.now = now;
  const window_s = (live.scene && live.scene.window_s) || 30;
  for (const [id, track] of live.tracks) {
    const oldest = live.now - window_s;
    let k = 0;
    while (k < track.points.length && track.points[k].t < oldest) k += 1;
    if (k) track.points.splice(0, k);
    if (!track.points.length) live.tracks.delete(id);  // not seen for a whole window
  }
  live.pending += 1;
  schedule();
}

// ---- overlays --------------------------------------------------------------------------------------------------
function overlayOf(name) {
  if (!live.overlays.has(name)) {
    const figure = document.createElement("figure");
    const img = document.createElement("img");
    const caption = document.createElement("figcaption");
    img.alt = `overlay of ${name}`;
    img.dataset.camera = name;
    img.id = `overlay-${name}`;
    caption.textContent = name;
    figure.append(img, caption);
    document.getElementById("overlays").append(figure);
    const o = { img, pending: false, loading: false, timer: null, requested: -Infinity, count: 0, loaded: 0 };
    const done = (ok) => {
      o.loading = false;
      if (ok) o.loaded += 1;
      if (o.pending) refreshOverlay(name);
    };
    img.onload = () => done(true);
    img.onerror = () => done(false);
    live.overlays.set(name, o);
  }
  return live.overlays.get(name);
}

function refreshOverlay(name) {
  const o = overlayOf(name);
  o.pending = true;
  if (o.loading || o.timer) return;
  const wait = OVERLAY_MIN_MS - (performance.now() - o.requested);
  if (wait > 0) {
    o.timer = setTimeout(() => { o.timer = null; refreshOverlay(name); }, wait);
    return;
  }
  o.pending = false;
  o.loading = true;
  o.requested = performance.now();
  o.count += 1;
  o.img.src = `/api/overlay?camera=${encodeURIComponent(name)}&token=${encodeURIComponent(TOKEN)}&n=${o.count}`;
}

// ---- the plan view ---------------------------------------------------------------------------------------------
function schedule() {
  if (live.scheduled) return;
  live.scheduled = true;
  requestAnimationFrame(draw);
  setTimeout(draw, 250);  // animation frames pause in a hidden tab: draw anyway, at the timers' pace
}

function toCanvas(e, n) {
  const v = live.view;
  return { x: v.ox + e * v.s, y: v.oy - n * v.s };
}

function fitView(width, height) {
  const es = [], ns = [];
  for (const c of live.scene.cameras || []) { es.push(c.e_m); ns.push(c.n_m); }
  for (const c of live.scene.control || []) { es.push(c.e_m); ns.push(c.n_m); }
  for (const track of live.tracks.values()) for (const p of track.points) { es.push(p.e); ns.push(p.n); }
  let e0 = Math.min(...es), e1 = Math.max(...es), n0 = Math.min(...ns), n1 = Math.max(...ns);
  if (!es.length) { e0 = -10; e1 = 10; n0 = -10; n1 = 10; }
  const pad = 0.06 * Math.max(e1 - e0, n1 - n0, 2);
  e0 -= pad; e1 += pad; n0 -= pad; n1 += pad;
  const s = Math.min((width - 2 * MARGIN_PX) / (e1 - e0), (height - 2 * MARGIN_PX) / (n1 - n0));
  live.view = { s, ox: width / 2 - s * (e0 + e1) / 2, oy: height / 2 + s * (n0 + n1) / 2 };
}

function niceLength(target) {  // 1, 2 or 5 times a power of ten, the largest not above target
  const p = Math.pow(10, Math.floor(Math.log10(target)));
  return [5, 2, 1].map((m) => m * p).find((l) => l <= target) || p;
}

function ellipseOf(cov) {  // the 1-sigma ellipse of a 2x2 covariance: semi-axes (m) and the major axis from east
  const a = cov[0][0], b = cov[0][1], d = cov[1][1];
  const mean = (a + d) / 2, r = Math.hypot((a - d) / 2, b);
  return { major: Math.sqrt(Math.max(mean + r, 0)), minor: Math.sqrt(Math.max(mean - r, 0)),
           theta: 0.5 * Math.atan2(2 * b, a - d) };
}

function chooseEllipseScale(ellipses) {  // magnify when 1 sigma would be too small to see; hysteresis, no flicker
  if (!ellipses.length) return;
  const sorted = ellipses.map((e) => e.major).sort((x, y) => x - y);
  const px = sorted[Math.floor(sorted.length / 2)] * live.view.s;
  if (!(px > 0)) return;
  const now = px * live.ellipseScale;
  if (now >= ELLIPSE_MIN_PX && now <= ELLIPSE_MAX_PX) return;
  live.ellipseScale = ELLIPSE_STEPS.find((k) => px * k >= ELLIPSE_MIN_PX * 2) || ELLIPSE_STEPS.at(-1);
}

function resize() {
  const box = document.getElementById("plan").getBoundingClientRect();
  const r = window.devicePixelRatio || 1;
  const w = Math.max(200, Math.floor(box.width)), h = Math.max(200, Math.floor(box.height));
  if (canvas.width !== Math.round(w * r) || canvas.height !== Math.round(h * r)) {
    canvas.width = Math.round(w * r); canvas.height = Math.round(h * r);
    canvas.style.width = `${w}px`; canvas.style.height = `${h}px`;
  }
  return { w, h, r };
}

function text(s, x, y, colour, align = "left") {
  ctx.textAlign = align;
  ctx.lineWidth = 3;
  ctx.strokeStyle = BACKGROUND;
  ctx.strokeText(s, x, y);
  ctx.fillStyle = colour;
  ctx.fillText(s, x, y);
}

function draw() {
  if (!live.scheduled || !live.scene) return;
  live.scheduled = false;
  const { w, h, r } = resize();
  ctx.setTransform(r, 0, 0, r, 0, 0);
  ctx.fillStyle = BACKGROUND;
  ctx.fillRect(0, 0, w, h);
  fitView(w, h);
  ctx.font = "12px system-ui, sans-serif";
  ctx.lineJoin = "round";
  ctx.lineCap = "round";
  const bar = niceLength(120 / live.view.s);
  drawGrid(w, h, bar);
  drawControl();
  drawCameras();
  drawTracks();
  drawScaleBar(h, bar);
  drawNorthArrow(w);
  live.drawn += live.pending;
  live.pending = 0;
  live.redraws += 1;
  showTable();
  showStatus();
}

function drawGrid(w, h, step) {
  const v = live.view;
  ctx.strokeStyle = "#23252b";
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let e = Math.ceil(-v.ox / v.s / step) * step; v.ox + e * v.s < w; e += step) {
    const x = Math.round(v.ox + e * v.s) + 0.5;
    ctx.moveTo(x, 0); ctx.lineTo(x, h);
  }
  for (let n = Math.floor(v.oy / v.s / step) * step; v.oy - n * v.s < h; n -= step) {
    const y = Math.round(v.oy - n * v.s) + 0.5;
    ctx.moveTo(0, y); ctx.lineTo(w, y);
  }
  ctx.stroke();
}

function drawControl() {
  for (const c of live.scene.control || []) {
    const q = toCanvas(c.e_m, c.n_m);
    const colour = ROLE_COLOUR[c.role] || ROLE_COLOUR.control;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(q.x - 5, q.y); ctx.lineTo(q.x + 5, q.y);
    ctx.moveTo(q.x, q.y - 5); ctx.lineTo(q.x, q.y + 5);
    ctx.stroke();
    text(String(c.id), q.x + 6, q.y + 13, colour);
  }
}

function drawCameras() {
  for (const c of live.scene.cameras || []) {
    const q = toCanvas(c.e_m, c.n_m);
    const a = (c.heading_deg || 0) * Math.PI / 180;  // clockwise from north
    const dx = Math.sin(a), dy = -Math.cos(a);  // canvas y grows downward
    ctx.fillStyle = CAMERA_COLOUR;
    ctx.beginPath();
    ctx.moveTo(q.x + 12 * dx, q.y + 12 * dy);
    ctx.lineTo(q.x - 5 * dx - 6 * dy, q.y - 5 * dy + 6 * dx);
    ctx.lineTo(q.x - 5 * dx + 6 * dy, q.y - 5 * dy - 6 * dx);
    ctx.closePath();
    ctx.fill();
    text(String(c.name), q.x - 14 * dx, q.y - 14 * dy + 4, CAMERA_COLOUR, dx > 0.3 ? "right" : "left");
  }
}

function drawTracks() {
  const ellipses = [];
  for (const track of live.tracks.values()) {
    const cov = track.last && track.last.cov_en_m2;
    track.ellipse = Array.isArray(cov) && cov.length === 2 && cov.flat().every(Number.isFinite) ? ellipseOf(cov) : null;
    if (track.ellipse) ellipses.push(track.ellipse);
  }
  chooseEllipseScale(ellipses);
  ctx.lineWidth = 2;
  for (const track of live.tracks.values()) {  // trails
    ctx.strokeStyle = track.colour;
    ctx.beginPath();
    track.points.forEach((p, k) => {
      const q = toCanvas(p.e, p.n);
      if (k === 0) ctx.moveTo(q.x, q.y); else ctx.lineTo(q.x, q.y);
    });
    ctx.stroke();
  }
  for (const track of live.tracks.values()) {  // ellipses, then the latest points, then the labels
    const el = track.ellipse, q = toCanvas(track.last.e_m, track.last.n_m), k = live.ellipseScale * live.view.s;
    if (!el) continue;
    ctx.strokeStyle = track.colour;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.ellipse(q.x, q.y, Math.max(el.major * k, 0.5), Math.max(el.minor * k, 0.5), -el.theta, 0, 2 * Math.PI);
    ctx.stroke();
  }
  for (const track of live.tracks.values()) {
    const q = toCanvas(track.last.e_m, track.last.n_m);
    ctx.fillStyle = track.colour;
    ctx.strokeStyle = BACKGROUND;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.arc(q.x, q.y, 4.5, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
  }
  for (const [id, track] of live.tracks) {
    const q = toCanvas(track.last.e_m, track.last.n_m);
    const sigma = Number.isFinite(track.last.sigma_h_m) ? `σ ${(100 * track.last.sigma_h_m).toFixed(1)} cm` : "σ ?";
    text(`${id}  ${sigma}`, q.x + 9, q.y - 9, track.colour);
  }
  const k = live.ellipseScale;
  const caption = ellipses.length ? (k > 1 ? `1σ ellipses ×${k}` : "1σ ellipses, true size") : "";
  document.getElementById("ellipse-scale").textContent = caption;
  const window_s = live.scene.window_s || 30;
  text(`trails: last ${window_s} s${caption ? " · " + caption : ""}`, 10, 18, "#aaa");
}

function drawScaleBar(h, length) {
  const px = length * live.view.s, x = 14, y = h - 18;
  ctx.strokeStyle = "#ddd";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(x, y - 5); ctx.lineTo(x, y); ctx.lineTo(x + px, y); ctx.lineTo(x + px, y - 5);
  ctx.stroke();
  const label = length >= 1 ? `${length} m` : `${Math.round(length * 100)} cm`;
  text(label, x + px / 2, y - 7, "#ddd", "center");
}

function drawNorthArrow(w) {
  const x = w - 26, y = 16;
  ctx.fillStyle = "#ddd";
  ctx.beginPath();
  ctx.moveTo(x, y); ctx.lineTo(x + 7, y + 22); ctx.lineTo(x, y + 17); ctx.lineTo(x - 7, y + 22);
  ctx.closePath();
  ctx.fill();
  text("N", x, y + 36, "#ddd", "center");
}

function fixed(v, digits) { return Number.isFinite(v) ? v.toFixed(digits) : "–"; }

function showTable() {
  const rows = [];
  for (const id of live.ids()) {
    const track = live.tracks.get(id), p = track.last;
    const tr = document.createElement("tr");
    tr.dataset.id = id;
    const geo = Number.isFinite(p.lat) && Number.isFinite(p.lon);
    const latlon = geo ? `${p.lat.toFixed(7)}, ${p.lon.toFixed(7)}` : "–";
    const cells = [id, fixed(p.e_m, 2), fixed(p.n_m, 2), fixed(p.u_m, 2), fixed(100 * p.sigma_h_m, 1), latlon,
                   (p.cameras || []).join(" ")];
    cells.forEach((c, k) => {
      const td = document.createElement("td");
      if (k === 0) {
        const swatch = document.createElement("span");
        swatch.className = "swatch";
        swatch.style.background = track.colour;
        td.append(swatch);
      }
      td.append(String(c));
      tr.append(td);
    });
    rows.push(tr);
  }
  tracksBody.replaceChildren(...rows);
}

function showStatus() {
  const parts = [`${live.received} updates`];
  if (live.now !== null) parts.push(`t ${live.now.toFixed(2)} s`);
  if (live.utc) parts.push(live.utc);
  if (Number.isFinite(live.latency)) parts.push(`latency ${Math.round(live.latency)} ms`);
  for (const [k, v] of Object.entries(live.status)) {
    if (v === null || typeof v === "object") continue;
    parts.push(`${k} ${typeof v === "number" && !Number.isInteger(v) ? v.toFixed(2) : v}`);
  }
  if (live.missed) parts.push(`${live.missed} missed`);
  statusLine.textContent = parts.join(" · ");
}

// ---- start -----------------------------------------------------------------------------------------------------
async function start() {
  try {
    const response = await fetch("/api/scene", { headers: { "X-Token": TOKEN } });
    if (!response.ok) throw new Error(`the scene: ${response.status} ${response.statusText}`);
    live.scene = await response.json();
  } catch (err) {
    setState("closed", String(err.message || err));
    return;
  }
  document.getElementById("title").textContent = live.scene.title || "stereotrack live";
  document.title = `${live.scene.title || "stereotrack"} – live`;
  const crs = live.scene.crs ? `local ENU (m) of ${live.scene.crs}` : "local ENU (m)";
  document.getElementById("crs").textContent = crs;
  for (const name of live.scene.overlays || []) overlayOf(name);
  window.addEventListener("resize", schedule);
  live.scheduled = false;
  schedule();
  connect();
}

start();
