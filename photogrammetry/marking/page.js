// stereotrack mark: click control points in each camera's frame, see where the others should be, save the marks
// file; review a finished run's residuals. Pixels are OpenCV's (the centre of the top-left pixel is (0, 0)).
"use strict";

const TOKEN = new URLSearchParams(location.search).get("token") || "";
const canvas = document.getElementById("canvas");
const ctx = canvas.getContext("2d");
const statusLine = document.getElementById("status");
const ZOOM_STEP = 1.25;
const PAN_THRESHOLD_PX = 3;
const REVIEW_SCALE = 20;  // residual vectors drawn this many times their length

const page = {
  state: null, camera: null, selected: 0, marks: [], undo: [], images: {}, view: {}, predictions: {},
  review: null, reviewOn: false, boxes: [], drag: null, dirty: false,
};

async function api(path, body) {
  const init = { headers: { "X-Token": TOKEN } };
  if (body !== undefined) {
    init.method = "POST";
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const response = await fetch(path, init);
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

function say(text, error = false) {
  statusLine.textContent = text;
  statusLine.className = error ? "error" : "";
}

function cam() { return page.state.cameras.find((c) => c.name === page.camera); }
function boxMode() { return page.state.mode === "box"; }
function pointId() { return page.state.points ? page.state.points[page.selected].id : null; }
function markOf(id, camera) { return page.marks.find((m) => m.id === id && m.camera === camera); }

// ---- view transform: canvas x = ox + (u + 0.5) s ------------------------------------------------------------
function fit() {
  const c = cam();
  const s = Math.min(canvas.width / c.width, canvas.height / c.height);
  page.view[page.camera] = { s, ox: (canvas.width - c.width * s) / 2, oy: (canvas.height - c.height * s) / 2 };
}
function toImage(x, y) {
  const v = page.view[page.camera];
  return { u: (x - v.ox) / v.s - 0.5, v: (y - v.oy) / v.s - 0.5 };
}
function toCanvas(u, v) {
  const t = page.view[page.camera];
  return { x: t.ox + (u + 0.5) * t.s, y: t.oy + (v + 0.5) * t.s };
}
function inside(p) {
  const c = cam();
  return p.u >= -0.5 && p.v >= -0.5 && p.u < c.width - 0.5 && p.v < c.height - 0.5;
}
function zoomAt(x, y, factor) {
  const t = page.view[page.camera];
  t.ox = x - (x - t.ox) * factor;
  t.oy = y - (y - t.oy) * factor;
  t.s *= factor;
  draw();
}

// ---- drawing -------------------------------------------------------------------------------------------------
function resize() {
  const box = document.getElementById("viewer").getBoundingClientRect();
  canvas.width = Math.max(200, Math.floor(box.width));
  canvas.height = Math.max(200, Math.floor(box.height));
  if (page.camera) { fit(); draw(); }
}

function cross(x, y, size, colour) {
  ctx.strokeStyle = colour;
  ctx.beginPath();
  ctx.moveTo(x - size, y); ctx.lineTo(x + size, y);
  ctx.moveTo(x, y - size); ctx.lineTo(x, y + size);
  ctx.stroke();
}
function label(text, x, y, colour) {
  ctx.fillStyle = colour;
  ctx.fillText(text, x + 6, y - 6);
}

function draw() {
  const t = page.view[page.camera];
  const c = cam();
  canvas.dataset.scale = t.s; canvas.dataset.ox = t.ox; canvas.dataset.oy = t.oy; canvas.dataset.camera = page.camera;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#15161a";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const img = page.images[page.camera];
  if (img && img.complete) {
    ctx.imageSmoothingEnabled = t.s < 2;
    ctx.drawImage(img, t.ox, t.oy, c.width * t.s, c.height * t.s);
  }
  ctx.font = "12px system-ui";
  ctx.lineWidth = 1.5;
  if (boxMode()) return drawBoxes();
  const pred = page.predictions[page.camera] || {};
  const flagged = new Set(pred.flagged || []);
  for (const p of page.state.points) {
    const m = markOf(p.id, page.camera);
    const selected = p.id === pointId();
    if (m) {
      const q = toCanvas(m.u, m.v);
      const colour = flagged.has(p.id) ? "#ff5555" : selected ? "#ffd866" : "#7ee787";
      cross(q.x, q.y, selected ? 10 : 7, colour);
      label(p.id, q.x, q.y, colour);
    } else if (pred.predicted && pred.predicted[p.id]) {
      const [u, v] = pred.predicted[p.id];
      const q = toCanvas(u, v);
      ctx.strokeStyle = selected ? "#ffd866" : "#56d4dd";
      ctx.beginPath(); ctx.arc(q.x, q.y, selected ? 12 : 8, 0, 2 * Math.PI); ctx.stroke();
      label(p.id + "?", q.x, q.y, ctx.strokeStyle);
    }
  }
  if (page.reviewOn && page.review && page.review.available) drawReview();
}

function drawReview() {
  const r = page.review.cameras[page.camera];
  if (!r) return;
  ctx.strokeStyle = "#d2a8ff";
  ctx.beginPath();
  r.trajectory_px.forEach(([u, v], k) => {
    const q = toCanvas(u, v);
    if (k === 0) ctx.moveTo(q.x, q.y); else ctx.lineTo(q.x, q.y);
  });
  ctx.stroke();
  for (const e of r.residuals) {
    const a = toCanvas(e.u, e.v);
    const b = toCanvas(e.u + REVIEW_SCALE * e.du, e.v + REVIEW_SCALE * e.dv);
    ctx.strokeStyle = e.role === "check" ? "#ffa657" : "#7ee787";
    ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.stroke();
    ctx.beginPath(); ctx.arc(a.x, a.y, 3, 0, 2 * Math.PI); ctx.stroke();
  }
  const t = page.view[page.camera];  // scale bar: 1 px of residual
  const y = canvas.height - 20;
  ctx.strokeStyle = "#eee";
  ctx.beginPath(); ctx.moveTo(20, y); ctx.lineTo(20 + REVIEW_SCALE * t.s, y); ctx.stroke();
  ctx.fillStyle = "#eee";
  ctx.fillText(`1 px residual (vectors ×${REVIEW_SCALE}); green control, orange check; trajectory violet`, 24, y - 6);
}

function drawBoxes() {
  ctx.strokeStyle = "#ffd866";
  const all = page.drag && page.drag.box ? page.boxes.concat([page.drag.box]) : page.boxes;
  all.forEach((b, k) => {
    const a = toCanvas(b[0] - 0.5, b[1] - 0.5);
    ctx.strokeRect(a.x, a.y, b[2] * page.view[page.camera].s, b[3] * page.view[page.camera].s);
    label(`object ${k}`, a.x, a.y, "#ffd866");
  });
  document.getElementById("bbox").textContent = page.boxes.length
    ? "eval-trackers " + page.boxes.map((b) => `--bbox ${b.join(",")}`).join(" ") : "drag a box over the object";
}

function drawPlan() {
  const plan = document.getElementById("plan");
  plan.hidden = !(page.reviewOn && page.review && page.review.available);
  if (plan.hidden) return;
  const pc = document.getElementById("plan-canvas");
  const g = pc.getContext("2d");
  const r = page.review;
  const pts = r.points.map((p) => [p.e, p.n]).concat(r.trajectory_en_m,
    Object.values(r.cameras).map((c) => c.centre_m.slice(0, 2)));
  const es = pts.map((p) => p[0]), ns = pts.map((p) => p[1]);
  const e0 = Math.min(...es), e1 = Math.max(...es), n0 = Math.min(...ns), n1 = Math.max(...ns);
  const s = 0.9 * Math.min(pc.width / Math.max(e1 - e0, 1e-3), pc.height / Math.max(n1 - n0, 1e-3));
  const X = (e) => pc.width / 2 + (e - (e0 + e1) / 2) * s;
  const Y = (n) => pc.height / 2 - (n - (n0 + n1) / 2) * s;
  g.clearRect(0, 0, pc.width, pc.height);
  g.strokeStyle = "#d2a8ff";
  g.beginPath();
  r.trajectory_en_m.forEach(([e, n], k) => (k ? g.lineTo(X(e), Y(n)) : g.moveTo(X(e), Y(n))));
  g.stroke();
  g.font = "11px system-ui";
  for (const p of r.points) {
    g.fillStyle = p.role === "check" ? "#ffa657" : "#7ee787";
    g.fillRect(X(p.e) - 3, Y(p.n) - 3, 6, 6);
    g.fillText(p.id, X(p.e) + 5, Y(p.n) - 5);
  }
  for (const [name, c] of Object.entries(r.cameras)) {
    g.fillStyle = "#56d4dd";
    g.beginPath(); g.arc(X(c.centre_m[0]), Y(c.centre_m[1]), 5, 0, 2 * Math.PI); g.fill();
    g.fillText(name, X(c.centre_m[0]) + 7, Y(c.centre_m[1]) + 4);
  }
  const bar = Math.pow(10, Math.floor(Math.log10((e1 - e0) / 3 || 1)));
  g.strokeStyle = "#eee";
  g.beginPath(); g.moveTo(10, pc.height - 12); g.lineTo(10 + bar * s, pc.height - 12); g.stroke();
  g.fillStyle = "#eee";
  g.fillText(`${bar} m`, 12, pc.height - 16);
  document.getElementById("plan-caption").textContent =
    "plan view (local ENU, north up): cameras, control (green) and check (orange) points, trajectory";
}

// ---- the point list ------------------------------------------------------------------------------------------
function renderTable() {
  if (boxMode()) { document.getElementById("points").hidden = true; return; }
  const body = document.querySelector("#points tbody");
  body.innerHTML = "";
  const pred = page.predictions[page.camera] || {};
  const flagged = new Set(pred.flagged || []);
  page.state.points.forEach((p, k) => {
    const n = page.state.cameras.filter((c) => markOf(p.id, c.name)).length;
    const here = markOf(p.id, page.camera) ? (flagged.has(p.id) ? "flagged" : "marked")
      : pred.predicted && pred.predicted[p.id] ? "predicted" : "";
    const tr = document.createElement("tr");
    tr.dataset.id = p.id;
    if (k === page.selected) tr.className = "selected";
    if (flagged.has(p.id)) tr.className += " flagged";
    for (const text of [p.id, p.role, `${n}/${page.state.cameras.length}`, here]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.appendChild(td);
    }
    tr.addEventListener("click", () => { page.selected = k; refresh(); });
    body.appendChild(tr);
  });
  const sel = page.state.points[page.selected];
  const fmt = (xs) => xs.map((x) => (Math.abs(x) > 1000 ? x.toFixed(3) : x.toFixed(6).replace(/0+$/, "0"))).join(", ");
  document.getElementById("point-info").textContent = sel
    ? `${sel.id} (${sel.role}): ${fmt(sel.surveyed)} in ${sel.crs}; local ENU ${sel.enu_m.map((x) => x.toFixed(3)).join(", ")} m`
    : "";
  const c = cam();
  const have = page.marks.filter((m) => m.camera === page.camera).length;
  document.getElementById("model").textContent = pred.model
    ? `${pred.model}; RMS ${pred.rms_px.toFixed(2)} px` + (pred.swap ? `; ids swapped? ${pred.swap.join(" ↔ ")}` : "")
    : `${have} of ${c.marks_needed} marks before the other points are predicted here`;
}

function refresh() { renderTable(); draw(); drawPlan(); }

// ---- actions -------------------------------------------------------------------------------------------------
function remember() { page.undo.push(JSON.stringify({ marks: page.marks, boxes: page.boxes })); }

async function predict(camera) {
  const mine = page.marks.filter((m) => m.camera === camera);
  try {
    page.predictions[camera] = await api("/api/predict", { camera, marks: mine });
  } catch (err) {
    page.predictions[camera] = {};
    say(err.message, true);
  }
}

function nextUnmarked() {
  const n = page.state.points.length;
  for (let k = 1; k <= n; k++) {
    const j = (page.selected + k) % n;
    if (!markOf(page.state.points[j].id, page.camera)) { page.selected = j; return; }
  }
}

async function markAt(x, y) {
  const p = toImage(x, y);
  if (!inside(p)) { say(`outside the image of ${page.camera}: not marked`, true); return; }
  const id = pointId();
  let refined;
  try {
    refined = await api("/api/refine", { camera: page.camera, u: p.u, v: p.v });
  } catch (err) { say(err.message, true); return; }
  remember();
  page.marks = page.marks.filter((m) => !(m.id === id && m.camera === page.camera));
  page.marks.push({ id, camera: page.camera, u: refined.u, v: refined.v, frame: -1,
    sigma_px: refined.target ? page.state.refined_sigma_px : page.state.manual_sigma_px });
  page.dirty = true;
  say(`${id} marked in ${page.camera} at (${refined.u.toFixed(2)}, ${refined.v.toFixed(2)}): ${refined.reason}`);
  await predict(page.camera);
  nextUnmarked();
  refresh();
}

async function save() {
  try {
    const out = boxMode() ? await api("/api/boxes", { boxes: page.boxes })
      : await api("/api/save", { marks: page.marks });
    page.dirty = false;
    say(`saved ${out.marks ?? out.boxes} to ${out.written}`);
  } catch (err) { say(`not saved: ${err.message}`, true); }
}

async function undo() {
  if (!page.undo.length) { say("nothing to undo"); return; }
  const last = JSON.parse(page.undo.pop());
  page.marks = last.marks; page.boxes = last.boxes;
  page.dirty = true;
  if (!boxMode()) await predict(page.camera);
  say("undone");
  refresh();
}

async function removeMark() {
  const id = pointId();
  if (!markOf(id, page.camera)) return;
  remember();
  page.marks = page.marks.filter((m) => !(m.id === id && m.camera === page.camera));
  page.dirty = true;
  await predict(page.camera);
  say(`${id}: mark removed in ${page.camera}`);
  refresh();
}

async function selectCamera(name) {
  page.camera = name;
  document.querySelectorAll("#tabs button").forEach((b) => b.classList.toggle("active", b.textContent === name));
  if (!page.view[name]) fit();
  if (!boxMode() && !page.predictions[name]) await predict(name);
  refresh();
}

async function toggleReview(on) {
  page.reviewOn = on;
  if (on && !page.review) page.review = await api("/api/review");
  if (on && !page.review.available) say(page.review.why, true);
  refresh();
  resize();  // the plan view took or gave back room
}

// ---- events --------------------------------------------------------------------------------------------------
canvas.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  zoomAt(ev.offsetX, ev.offsetY, ev.deltaY < 0 ? ZOOM_STEP : 1 / ZOOM_STEP);
}, { passive: false });

canvas.addEventListener("mousedown", (ev) => {
  page.drag = { x: ev.offsetX, y: ev.offsetY, moved: false, pan: !boxMode() || ev.shiftKey, box: null };
});
canvas.addEventListener("mousemove", (ev) => {
  const d = page.drag;
  if (!d) return;
  const dx = ev.offsetX - d.x, dy = ev.offsetY - d.y;
  if (!d.moved && Math.hypot(dx, dy) < PAN_THRESHOLD_PX) return;
  d.moved = true;
  if (d.pan) {
    const t = page.view[page.camera];
    t.ox += dx; t.oy += dy; d.x = ev.offsetX; d.y = ev.offsetY;
  } else {
    const a = toImage(d.x, d.y), b = toImage(ev.offsetX, ev.offsetY);
    const c = cam();
    const x0 = Math.max(0, Math.round(Math.min(a.u, b.u))), y0 = Math.max(0, Math.round(Math.min(a.v, b.v)));
    const x1 = Math.min(c.width, Math.round(Math.max(a.u, b.u))), y1 = Math.min(c.height, Math.round(Math.max(a.v, b.v)));
    d.box = [x0, y0, Math.max(1, x1 - x0), Math.max(1, y1 - y0)];
  }
  draw();
});
canvas.addEventListener("mouseup", async (ev) => {
  const d = page.drag;
  page.drag = null;
  if (!d) return;
  if (d.box) { remember(); page.boxes.push(d.box); page.dirty = true; say(`box ${d.box.join(",")}`); draw(); return; }
  if (!d.moved && !boxMode()) await markAt(ev.offsetX, ev.offsetY);
});

document.addEventListener("keydown", async (ev) => {
  if (ev.target.tagName === "INPUT" && ev.key !== "r") return;
  const k = ev.key.toLowerCase();
  const n = page.state.points ? page.state.points.length : 0;
  if ((k === "n" || k === "arrowdown") && n) { page.selected = (page.selected + 1) % n; refresh(); }
  else if ((k === "p" || k === "arrowup") && n) { page.selected = (page.selected + n - 1) % n; refresh(); }
  else if (k === "z") await undo();
  else if (k === "s") { ev.preventDefault(); await save(); }
  else if (k === "0") { fit(); draw(); }
  else if (k === "+" || k === "=") zoomAt(canvas.width / 2, canvas.height / 2, ZOOM_STEP);
  else if (k === "-") zoomAt(canvas.width / 2, canvas.height / 2, 1 / ZOOM_STEP);
  else if (k === "delete" || k === "backspace") await removeMark();
  else if (k === "r" && !boxMode()) {
    const box = document.getElementById("review");
    box.checked = !box.checked;
    await toggleReview(box.checked);
  } else if (k === "tab" || /^[1-9]$/.test(k)) {
    ev.preventDefault();
    const names = page.state.cameras.map((c) => c.name);
    const j = k === "tab" ? (names.indexOf(page.camera) + 1) % names.length : Number(k) - 1;
    if (j < names.length) await selectCamera(names[j]);
  }
});
document.getElementById("save").addEventListener("click", save);
document.getElementById("undo").addEventListener("click", undo);
document.getElementById("review").addEventListener("change", (ev) => toggleReview(ev.target.checked));
window.addEventListener("resize", resize);
window.addEventListener("beforeunload", (ev) => { if (page.dirty) { ev.preventDefault(); ev.returnValue = ""; } });

// hooks for tests and screenshots: the canvas position (CSS px from its top-left) of an image pixel of the shown
// camera, and the page's own actions
window.markPage = { page, imageToCanvas: (u, v) => toCanvas(u, v), ready: false, predict, refresh, selectCamera,
  toggleReview, zoomAt, toCanvas };

async function start() {
  page.state = await api("/api/state");
  page.marks = page.state.marks || [];
  document.getElementById("project").textContent = boxMode()
    ? `box for eval-trackers: ${page.state.video} frame ${page.state.frame}` : `mark: ${page.state.project}`;
  if (boxMode()) document.getElementById("review-label").hidden = true;
  const tabs = document.getElementById("tabs");
  await Promise.all(page.state.cameras.map((c) => new Promise((resolve) => {
    const b = document.createElement("button");
    b.textContent = c.name;
    b.addEventListener("click", () => selectCamera(c.name));
    tabs.appendChild(b);
    const img = new Image();
    img.onload = resolve;
    img.onerror = resolve;
    img.src = `/api/frame?camera=${encodeURIComponent(c.name)}&token=${encodeURIComponent(TOKEN)}`;
    page.images[c.name] = img;
  })));
  resize();
  await selectCamera(page.state.cameras[0].name);
  say(boxMode() ? "drag a box over the object" : `${page.marks.length} marks loaded from ${page.state.marks_file}`);
  window.markPage.ready = true;
}
start().catch((err) => say(err.message, true));
