// The wheelplan page: a map, start and goal by mouse, a robot and a planner, the plan drawn and driven.
// Everything it uses comes from this service (no CDN); units are SI, poses [x m, y m, theta rad] in the map frame.
"use strict";

const $ = (id) => document.getElementById(id);
const S = {
  token: localStorage.getItem("wheelplan.token") || "",
  maps: [], map: null, image: null,
  view: { scale: 20, ox: 0, oy: 0 },
  start: null, goal: null, mode: "start",
  models: {}, planners: null,
  plan: null, planId: null, poll: null,
  anim: { t: 0, playing: false, last: 0 },
  drag: null, loading: null,
};
const COLORS = { forward: "#1f77b4", reverse: "#d62728", spin: "#ff7f0e", start: "#2ca02c", goal: "#9467bd" };
const OUTCOME_WORDS = {
  exact: "Path found",
  approximate: "Approximate: the path ends short of the goal",
  timeout: "No path found within the time limit",
  no_valid_path: "No valid path: the planner searched everything it could reach",
  start_outside_map: "The start is outside the map",
  goal_outside_map: "The goal is outside the map",
  invalid_start: "The robot collides at the start",
  invalid_goal: "The robot collides at the goal",
  cancelled: "Cancelled",
  crashed: "The planner crashed (the service goes on)",
  failed: "The plan failed",
};

// ---- the service ------------------------------------------------------------------------------------------

async function api(path, opts = {}, retried = false) {
  const used = S.token;
  const headers = Object.assign({}, opts.headers || {});
  if (used) headers["Authorization"] = "Bearer " + used;
  const r = await fetch(path, Object.assign({}, opts, { headers }));
  if (r.status === 401 && !retried) {
    if (S.token !== used) return api(path, opts, true);  // another request asked for the token meanwhile
    if (askToken()) return api(path, opts, true);
  }
  return r;
}

function askToken() {  // once: the answer is kept in this browser
  const t = window.prompt("This service needs its token (wheelplan serve --token):", "");
  if (!t) return false;
  S.token = t.trim();
  localStorage.setItem("wheelplan.token", S.token);
  return true;
}

async function json(path, opts) {
  const r = await api(path, opts);
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  if (!r.ok) {
    const msg = body && (body.detail || body.title) ? `${body.title || r.status}: ${body.detail || ""}` : `HTTP ${r.status}`;
    throw new Error(msg);
  }
  return body;
}

// ---- geometry ---------------------------------------------------------------------------------------------

function twistPose(q, tw, t) {  // the pose after time t under a constant body twist (exact)
  const [x, y, th] = q, [vx, vy, w] = tw;
  const a = w * t;
  const s = Math.abs(a) < 1e-9 ? t : Math.sin(a) / w;
  const c = Math.abs(a) < 1e-9 ? 0.5 * w * t * t : (1 - Math.cos(a)) / w;
  const dx = vx * s - vy * c, dy = vy * s + vx * c;
  return [x + Math.cos(th) * dx - Math.sin(th) * dy, y + Math.sin(th) * dx + Math.cos(th) * dy, th + a];
}

function footprintPoints(fp) {  // the footprint as a polygon in the robot frame
  if (!fp) return [];
  if (fp.type === "circle") {
    const r = +fp.radius || 0.1;
    return Array.from({ length: 32 }, (_, i) => [r * Math.cos(i * Math.PI / 16), r * Math.sin(i * Math.PI / 16)]);
  }
  if (fp.type === "box") {
    const l = +fp.length || 0.6, w = +fp.width || 0.4;
    const rear = fp.rear === undefined || fp.rear === null || fp.rear === "" ? l / 2 : +fp.rear;
    return [[-rear, -w / 2], [l - rear, -w / 2], [l - rear, w / 2], [-rear, w / 2]];
  }
  return (fp.points || []).map((p) => [+p[0], +p[1]]);
}

function placed(points, q) {
  const c = Math.cos(q[2]), s = Math.sin(q[2]);
  return points.map(([x, y]) => [q[0] + c * x - s * y, q[1] + s * x + c * y]);
}

// ---- the view ---------------------------------------------------------------------------------------------

const canvas = $("map-canvas");
const ctx = canvas.getContext("2d");
const toScreen = (x, y) => [S.view.ox + x * S.view.scale, S.view.oy - y * S.view.scale];
const toWorld = (px, py) => [(px - S.view.ox) / S.view.scale, (S.view.oy - py) / S.view.scale];

function resize() {
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(100, Math.round(r.width));
  canvas.height = Math.max(100, Math.round(r.height));
  draw();
}

function fit() {
  if (!S.map) return;
  const [x0, y0, x1, y1] = S.map.bounds;
  const sc = 0.94 * Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
  S.view.scale = sc;
  S.view.ox = canvas.width / 2 - sc * (x0 + x1) / 2;
  S.view.oy = canvas.height / 2 + sc * (y0 + y1) / 2;
}

function polyline(pts, color, width, close = false, fill = null) {
  if (!pts.length) return;
  ctx.beginPath();
  pts.forEach(([x, y], i) => { const [sx, sy] = toScreen(x, y); i ? ctx.lineTo(sx, sy) : ctx.moveTo(sx, sy); });
  if (close) ctx.closePath();
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.stroke();
}

function arrow(q, color) {
  const len = Math.max(0.3, 40 / S.view.scale);
  const tip = [q[0] + len * Math.cos(q[2]), q[1] + len * Math.sin(q[2])];
  polyline([[q[0], q[1]], tip], color, 2.5);
  const [sx, sy] = toScreen(q[0], q[1]);
  ctx.beginPath(); ctx.arc(sx, sy, 4, 0, 2 * Math.PI); ctx.fillStyle = color; ctx.fill();
  const back = 0.35 * len;
  for (const side of [1, -1]) {
    const a = q[2] + Math.PI - side * 0.45;
    polyline([tip, [tip[0] + back * Math.cos(a), tip[1] + back * Math.sin(a)]], color, 2.5);
  }
}

function scaleBar() {
  const target = 120 / S.view.scale;  // metres in about 120 px
  const p = Math.pow(10, Math.floor(Math.log10(target)));
  const m = [1, 2, 5, 10].map((k) => k * p).filter((v) => v <= target).pop() || p;
  const px = m * S.view.scale, x = canvas.width - px - 16, y = canvas.height - 14;
  ctx.fillStyle = "rgba(255,255,255,0.85)"; ctx.fillRect(x - 6, y - 18, px + 12, 24);
  ctx.strokeStyle = "#000"; ctx.lineWidth = 2;
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + px, y); ctx.moveTo(x, y - 4); ctx.lineTo(x, y + 2);
  ctx.moveTo(x + px, y - 4); ctx.lineTo(x + px, y + 2); ctx.stroke();
  ctx.fillStyle = "#000"; ctx.font = "11px system-ui"; ctx.textAlign = "center";
  ctx.fillText(`${m >= 1 ? m : m.toPrecision(1)} m`, x + px / 2, y - 6);
}

function robotOutline() {  // the plan's footprint once there is a plan, else the form's
  if (S.plan && S.plan.robot && S.plan.robot.footprint) return footprintPoints(S.plan.robot.footprint);
  return footprintPoints(footprintFromForm());
}

function drawPath() {
  const doc = S.plan;
  if (!doc || !doc.segments || !doc.segments.length) return;
  const fp = footprintPoints(doc.robot && doc.robot.footprint);
  let radius = 0;
  for (const [x, y] of fp) radius = Math.max(radius, Math.hypot(x, y));
  const spacing = Math.max(0.5, 2 * radius);
  let travelled = 0, next = 0, last = null;
  for (const seg of doc.segments) {
    const tw = [seg.controls.v_x, seg.controls.v_y, seg.controls.omega];
    const spin = seg.length === 0;
    const color = spin ? COLORS.spin : (seg.direction > 0 ? COLORS.forward : COLORS.reverse);
    const n = Math.max(2, Math.ceil(Math.max(seg.length, Math.abs(seg.angle) * radius) / 0.02) + 1);
    const pts = [];
    for (let i = 0; i < n; i++) pts.push(twistPose(seg.start, tw, seg.duration * i / (n - 1)));
    polyline(pts, color, 2.2);
    for (let i = 1; i < pts.length; i++) {
      travelled += Math.hypot(pts[i][0] - pts[i - 1][0], pts[i][1] - pts[i - 1][1]);
      if (travelled >= next) { polyline(placed(fp, pts[i]), color, 0.7, true); next = travelled + spacing; }
    }
    if (spin) polyline(placed(fp, pts[pts.length - 1]), color, 0.7, true);
    if (!spin) {
      if (last && last.direction !== seg.direction) {  // a cusp
        const [sx, sy] = toScreen(seg.start[0], seg.start[1]);
        ctx.strokeStyle = "#000"; ctx.lineWidth = 2.5; ctx.beginPath();
        ctx.moveTo(sx - 6, sy - 6); ctx.lineTo(sx + 6, sy + 6); ctx.moveTo(sx + 6, sy - 6); ctx.lineTo(sx - 6, sy + 6);
        ctx.stroke();
      }
      last = seg;
    }
  }
}

function draw() {
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#dfe3e8"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (S.map && S.image) {
    const [x0, y0, x1, y1] = S.map.bounds;
    const [sx, sy] = toScreen(x0, y1);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(S.image, sx, sy, (x1 - x0) * S.view.scale, (y1 - y0) * S.view.scale);
    polyline([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], "#000", 1, true);
  }
  drawPath();
  const fp = robotOutline();
  if (S.start) { polyline(placed(fp, S.start), COLORS.start, 1.5, true, "rgba(44,160,44,0.15)"); arrow(S.start, COLORS.start); }
  if (S.goal) { polyline(placed(fp, S.goal), COLORS.goal, 1.5, true, "rgba(148,103,189,0.15)"); arrow(S.goal, COLORS.goal); }
  const q = animPose();
  if (q) polyline(placed(footprintPoints(S.plan.robot.footprint), q), "#111", 2, true, "rgba(40,200,120,0.55)");
  if (S.drag && S.drag.kind !== "pan" && S.drag.to) {
    polyline([S.drag.from, S.drag.to], "#444", 1.5);
  }
  if (S.map) scaleBar();
}

// ---- mouse ------------------------------------------------------------------------------------------------

function setMode(m) {
  S.mode = m;
  for (const k of ["start", "goal", "pan"]) $("mode-" + k).classList.toggle("active", k === m);
  canvas.style.cursor = m === "pan" ? "grab" : "crosshair";
}

canvas.addEventListener("contextmenu", (e) => e.preventDefault());
canvas.addEventListener("mousedown", (e) => {
  const p = toWorld(e.offsetX, e.offsetY);
  const pan = e.button !== 0 || S.mode === "pan";
  S.drag = { kind: pan ? "pan" : S.mode, from: p, px: [e.offsetX, e.offsetY], to: null };
});
canvas.addEventListener("mousemove", (e) => {
  const p = toWorld(e.offsetX, e.offsetY);
  $("mouse-pos").textContent = `x ${p[0].toFixed(2)} m, y ${p[1].toFixed(2)} m`;
  if (!S.drag) return;
  if (S.drag.kind === "pan") {
    S.view.ox += e.offsetX - S.drag.px[0]; S.view.oy += e.offsetY - S.drag.px[1];
    S.drag.px = [e.offsetX, e.offsetY];
  } else {
    S.drag.to = p;
  }
  draw();
});
window.addEventListener("mouseup", (e) => {
  const d = S.drag;
  S.drag = null;
  if (!d || d.kind === "pan") return;
  const to = d.to || d.from;
  const dx = to[0] - d.from[0], dy = to[1] - d.from[1];
  const heading = Math.hypot(dx, dy) * S.view.scale > 4 ? Math.atan2(dy, dx) : (d.kind === "start" ? (S.start ? S.start[2] : 0) : (S.goal ? S.goal[2] : 0));
  const q = [d.from[0], d.from[1], heading];
  if (d.kind === "start") { S.start = q; setMode("goal"); } else { S.goal = q; setMode("pan"); }
  poseToInputs(); save(); draw();
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const f = Math.exp(-e.deltaY * 0.0015);
  const [wx, wy] = toWorld(e.offsetX, e.offsetY);
  S.view.scale = Math.min(1e5, Math.max(1e-3, S.view.scale * f));
  S.view.ox = e.offsetX - wx * S.view.scale; S.view.oy = e.offsetY + wy * S.view.scale;
  draw();
}, { passive: false });

function poseToInputs() {
  for (const [name, q] of [["start", S.start], ["goal", S.goal]]) {
    $(name + "-x").value = q ? q[0].toFixed(3) : "";
    $(name + "-y").value = q ? q[1].toFixed(3) : "";
    $(name + "-theta").value = q ? (q[2] * 180 / Math.PI).toFixed(1) : "";
  }
}
function inputsToPose() {
  for (const name of ["start", "goal"]) {
    const v = ["x", "y", "theta"].map((k) => $(`${name}-${k}`).value);
    if (v.every((s) => s !== "" && isFinite(+s))) S[name] = [+v[0], +v[1], +v[2] * Math.PI / 180];
  }
  save(); draw();
}
for (const name of ["start", "goal"]) for (const k of ["x", "y", "theta"]) $(`${name}-${k}`).addEventListener("change", inputsToPose);
for (const m of ["start", "goal", "pan"]) $("mode-" + m).addEventListener("click", () => setMode(m));

// ---- maps -------------------------------------------------------------------------------------------------

async function loadMaps(select) {
  const body = await json("/v1/maps");
  S.maps = body.maps || [];
  const ul = $("map-list");
  ul.innerHTML = "";
  for (const m of S.maps) {
    const li = document.createElement("li");
    li.dataset.id = m.id;
    li.dataset.testid = "map-item";
    li.innerHTML = `<span></span> <small></small>`;
    li.querySelector("span").textContent = m.name;
    const w = (m.bounds[2] - m.bounds[0]).toFixed(1), h = (m.bounds[3] - m.bounds[1]).toFixed(1);
    li.querySelector("small").textContent = `${w} x ${h} m${m.resolution ? `, ${m.resolution} m cells` : ""}`;
    li.addEventListener("click", () => selectMap(m.id));
    ul.appendChild(li);
  }
  const want = select || (S.map && S.map.id) || localStorage.getItem("wheelplan.map");
  if (want && S.maps.some((m) => m.id === want)) await selectMap(want);
}

function selectMap(id) {  // one load at a time for a map (a click during the first load waits for it)
  if (S.map && S.map.id === id && S.image) return Promise.resolve();
  if (S.loading && S.loading.id === id) return S.loading.promise;
  const promise = loadMap(id).finally(() => { if (S.loading && S.loading.id === id) S.loading = null; });
  S.loading = { id, promise };
  return promise;
}

async function loadMap(id) {
  const info = S.maps.find((m) => m.id === id) || await json(`/v1/maps/${id}`);
  const r = await api(`/v1/maps/${id}/cells.png`);
  if (!r.ok) { $("map-note").textContent = `the map's image: HTTP ${r.status}`; return; }
  const url = URL.createObjectURL(await r.blob());
  const img = new Image();
  await new Promise((ok, bad) => { img.onload = ok; img.onerror = bad; img.src = url; });
  const changed = !S.map || S.map.id !== id;
  S.map = info; S.image = img;
  localStorage.setItem("wheelplan.map", id);
  for (const li of $("map-list").children) li.classList.toggle("selected", li.dataset.id === id);
  $("map-note").textContent = `${info.name}: ${info.kind}, ${(100 * info.occupancy).toFixed(1)} % occupied`;
  if (changed) {
    const saved = JSON.parse(localStorage.getItem("wheelplan.poses." + id) || "null");
    S.start = saved ? saved.start : null; S.goal = saved ? saved.goal : null;
    S.plan = null; showPlan(null);
    poseToInputs();
    setMode(S.start ? (S.goal ? "pan" : "goal") : "start");
  }
  fit(); draw();
}

async function upload(files) {
  if (!files.length) return;
  const form = new FormData();
  for (const f of files) form.append("file", f, f.name);
  $("map-note").textContent = `uploading ${[...files].map((f) => f.name).join(", ")} ...`;
  try {
    const m = await json("/v1/maps", { method: "POST", body: form });
    $("map-note").textContent = `stored ${m.name}`;
    await loadMaps(m.id);
  } catch (e) {
    $("map-note").textContent = `upload refused: ${e.message}`;
  }
}
$("map-upload").addEventListener("change", (e) => upload(e.target.files));
document.addEventListener("dragover", (e) => { e.preventDefault(); document.body.classList.add("dragging"); });
document.addEventListener("dragleave", () => document.body.classList.remove("dragging"));
document.addEventListener("drop", (e) => {
  e.preventDefault(); document.body.classList.remove("dragging");
  upload(e.dataTransfer.files);
});

// ---- robot and planner forms ------------------------------------------------------------------------------

function field(parent, name, label, value, testid, opts = {}) {
  const l = document.createElement("label");
  l.textContent = label + " ";
  let input;
  if (opts.choices) {
    input = document.createElement("select");
    for (const c of opts.choices) { const o = document.createElement("option"); o.value = o.textContent = c; input.appendChild(o); }
  } else {
    input = document.createElement("input");
    input.type = opts.text ? "text" : "number";
    input.step = "any";
    if (opts.placeholder) input.placeholder = opts.placeholder;
  }
  input.id = testid; input.dataset.testid = testid; input.dataset.name = name;
  if (value !== null && value !== undefined) input.value = value;
  input.addEventListener("change", () => { save(); draw(); });
  l.appendChild(input); parent.appendChild(l);
  return input;
}

function buildParams(model, saved) {
  const box = $("robot-params");
  box.innerHTML = "";
  const spec = S.models[model];
  if (!spec) return;
  $("robot-summary").textContent = spec.summary || "";
  for (const [name, p] of Object.entries(spec.parameters)) {
    const v = saved && saved[name] !== undefined ? saved[name] : p.default;
    field(box, name, `${name} (${p.unit})`, v, "param-" + name,
          { choices: p.choices, placeholder: p.default === null ? "optional" : "" }).title = p.help || "";
  }
}

function buildFootprint(fp) {
  const box = $("fp-params");
  box.innerHTML = "";
  $("fp-type").value = fp.type;
  if (fp.type === "circle") field(box, "radius", "radius (m)", fp.radius ?? 0.3, "fp-radius");
  else if (fp.type === "box") {
    field(box, "length", "length (m)", fp.length ?? 0.6, "fp-length");
    field(box, "width", "width (m)", fp.width ?? 0.4, "fp-width");
    field(box, "rear", "rear (m)", fp.rear ?? "", "fp-rear", { placeholder: "centre" });
  } else {
    field(box, "points", "points x,y;x,y;...", (fp.points || [[0.3, 0.2], [-0.3, 0.2], [-0.3, -0.2], [0.3, -0.2]])
      .map((p) => p.join(",")).join(";"), "fp-points", { text: true });
  }
}

function footprintFromForm() {
  const type = $("fp-type").value;
  const fp = { type };
  for (const input of $("fp-params").querySelectorAll("input")) {
    const n = input.dataset.name;
    if (n === "points") fp.points = input.value.split(";").filter((s) => s.trim()).map((s) => s.split(",").map(Number));
    else if (input.value !== "") fp[n] = +input.value;
  }
  return fp;
}

function robotFromForm() {
  const robot = { model: $("robot-model").value };
  for (const input of $("robot-params").querySelectorAll("input, select")) {
    if (input.value === "") continue;
    robot[input.dataset.name] = input.tagName === "SELECT" ? input.value : +input.value;
  }
  robot.footprint = footprintFromForm();
  return robot;
}

function save() {
  localStorage.setItem("wheelplan.form", JSON.stringify({
    robot: robotFromForm(), planner: $("planner").value, time_limit: $("time-limit").value,
  }));
  if (S.map) localStorage.setItem("wheelplan.poses." + S.map.id, JSON.stringify({ start: S.start, goal: S.goal }));
}

async function loadForms() {
  const [robots, planners] = await Promise.all([json("/v1/robots"), json("/v1/planners")]);
  const saved = JSON.parse(localStorage.getItem("wheelplan.form") || "null");
  const sel = $("robot-model");
  sel.innerHTML = "";
  for (const m of robots.models) {
    S.models[m.model] = m;
    const o = document.createElement("option"); o.value = o.textContent = m.model; sel.appendChild(o);
  }
  const model = saved && S.models[saved.robot.model] ? saved.robot.model : robots.models[0].model;
  sel.value = model;
  buildParams(model, saved && saved.robot.model === model ? saved.robot : null);
  buildFootprint(saved && saved.robot.footprint ? saved.robot.footprint : S.models[model].footprint);
  sel.addEventListener("change", () => {
    buildParams(sel.value, null); buildFootprint(S.models[sel.value].footprint); save(); draw();
  });
  $("fp-type").addEventListener("change", () => { buildFootprint({ type: $("fp-type").value }); save(); draw(); });
  const ps = $("planner");
  ps.innerHTML = "";
  for (const p of planners.planners) {
    const o = document.createElement("option"); o.value = p;
    o.textContent = p === planners.default ? `${p} (default)` : p; ps.appendChild(o);
  }
  ps.value = saved && planners.planners.includes(saved.planner) ? saved.planner : planners.default;
  if (saved && saved.time_limit) $("time-limit").value = saved.time_limit;
  ps.addEventListener("change", save);
  $("time-limit").addEventListener("change", save);
}

// ---- planning ---------------------------------------------------------------------------------------------

function status(text, kind) {
  const el = $("plan-status");
  el.textContent = text;
  el.className = "status " + (kind || "");
  el.dataset.state = kind || "";
}

async function planNow() {
  if (!S.map) return status("Pick a map first.", "bad");
  if (!S.start || !S.goal) return status("Set the start and the goal first (drag on the map).", "bad");
  const body = {
    map_id: S.map.id, robot: robotFromForm(), start: S.start, goal: S.goal, planner: $("planner").value,
    time_limit: +$("time-limit").value || 1, trajectory: { rate: 20 },
  };
  save();
  $("plan-button").disabled = true; $("cancel-button").disabled = false;
  status(`Planning with ${body.planner} (up to ${body.time_limit} s) ...`, "running");
  try {
    const r = await api("/v1/plans", {
      method: "POST", headers: { "Content-Type": "application/json", "Prefer": "respond-async" },
      body: JSON.stringify(body),
    });
    const doc = await r.json().catch(() => ({}));
    if (r.status !== 202) throw new Error(doc.detail ? `${doc.title}: ${doc.detail}` : `HTTP ${r.status}`);
    S.planId = doc.id;
    await pollPlan(doc.id);
  } catch (e) {
    status(`The request was refused: ${e.message}`, "bad");
  } finally {
    $("plan-button").disabled = false; $("cancel-button").disabled = true;
  }
}

async function pollPlan(id) {
  const t0 = performance.now();
  for (;;) {
    const doc = await json(`/v1/plans/${id}`);
    if (!["queued", "starting", "running"].includes(doc.state)) {
      showPlan(doc);
      loadHistory();
      return;
    }
    const waited = ((performance.now() - t0) / 1000).toFixed(1);
    status(`${doc.state === "starting" ? "Waiting for the planning workers to start" : "Planning"} ... ${waited} s`, "running");
    await new Promise((ok) => setTimeout(ok, 150));
  }
}

$("plan-button").addEventListener("click", planNow);
$("cancel-button").addEventListener("click", async () => {
  if (S.planId) await api(`/v1/plans/${S.planId}`, { method: "DELETE" });
});

function fmt(v, digits = 3) { return v === null || v === undefined ? "-" : (+v).toFixed(digits); }

function showPlan(doc) {
  S.plan = doc;
  const stats = $("plan-stats"), links = $("plan-links");
  stats.innerHTML = ""; links.innerHTML = "";
  S.anim.t = 0; S.anim.playing = false;
  const traj = doc && doc.trajectory;
  $("anim-play").disabled = !traj; $("anim-scrub").disabled = !traj;
  $("anim-play").textContent = "\u25b6 play";
  if (!doc) { plots(); draw(); return; }
  const words = OUTCOME_WORDS[doc.status] || doc.status;
  status(doc.status === "exact" ? words : `${words}: ${doc.reason || doc.error_msg || ""}`,
         doc.status === "exact" ? "ok" : "bad");
  $("plan-status").dataset.outcome = doc.status || "";
  const unit = doc.robot && ["diff-drive", "omni"].includes(doc.robot.model) ? "s" : "m";
  const rows = [["cost", doc.cost, unit, "plan-cost"], ["length", doc.length, "m"], ["duration", doc.duration, "s"],
                ["cusps", doc.cusps, ""], ["planning time", doc.stats ? doc.stats.planning_time : null, "s"],
                ["planner", doc.planner, ""]];
  if (doc.stats && doc.stats.suboptimality_bound) rows.push(["bound", doc.stats.suboptimality_bound, "x"]);
  const imp = (doc.stats && doc.stats.improvements) || [];
  if (imp.length) {  // the anytime planner's plans on the way: when the first came, how many better ones followed
    rows.push(["first plan", imp[0].time, "s"]);
    rows.push(["improvements", imp.length, ""]);
  }
  if (traj) rows.push(["trajectory", traj.duration, "s"]);
  for (const [k, v, u, testid] of rows) {
    if (v === null || v === undefined) continue;
    const dt = document.createElement("dt"); dt.textContent = k;
    const dd = document.createElement("dd");
    const num = document.createElement("span");
    num.textContent = typeof v === "number" ? (Number.isInteger(v) ? String(v) : fmt(v)) : v;
    if (testid) num.dataset.testid = testid;
    dd.appendChild(num); dd.append(u ? " " + u : "");
    stats.append(dt, dd);
  }
  for (const [label, href] of [["plan document", `/v1/plans/${doc.id}`], ["picture", `/v1/plans/${doc.id}/picture.png`]]) {
    const a = document.createElement("a"); a.href = href; a.target = "_blank"; a.textContent = label; links.appendChild(a);
  }
  plots(); draw();
}

// ---- the animation ----------------------------------------------------------------------------------------

function animPose() {
  const tr = S.plan && S.plan.trajectory;
  if (!tr || !tr.t.length || !(S.anim.playing || S.anim.t > 0)) return null;
  const t = S.anim.t, ts = tr.t;
  let lo = 0, hi = ts.length - 1;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (ts[mid] <= t) lo = mid; else hi = mid; }
  const a = tr.poses[lo], b = tr.poses[hi];
  const f = ts[hi] > ts[lo] ? Math.min(1, Math.max(0, (t - ts[lo]) / (ts[hi] - ts[lo]))) : 0;
  let dth = b[2] - a[2];
  dth = Math.atan2(Math.sin(dth), Math.cos(dth));
  return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * dth];
}

function setTime(t) {
  const tr = S.plan && S.plan.trajectory;
  if (!tr) return;
  S.anim.t = Math.max(0, Math.min(tr.duration, t));
  $("anim-scrub").value = Math.round(1000 * S.anim.t / Math.max(tr.duration, 1e-9));
  $("anim-time").textContent = `t = ${S.anim.t.toFixed(2)} s of ${tr.duration.toFixed(2)} s`;
  draw(); plots();
}

function frame(now) {
  if (!S.anim.playing) return;
  const dt = (now - S.anim.last) / 1000;
  S.anim.last = now;
  const tr = S.plan.trajectory;
  setTime(S.anim.t + dt * +$("anim-speed").value);
  if (S.anim.t >= tr.duration) { S.anim.playing = false; $("anim-play").textContent = "\u25b6 play"; return; }
  requestAnimationFrame(frame);
}

$("anim-play").addEventListener("click", () => {
  const tr = S.plan && S.plan.trajectory;
  if (!tr) return;
  S.anim.playing = !S.anim.playing;
  $("anim-play").textContent = S.anim.playing ? "\u275a\u275a pause" : "\u25b6 play";
  if (S.anim.playing) {
    if (S.anim.t >= tr.duration) S.anim.t = 0;
    S.anim.last = performance.now();
    requestAnimationFrame(frame);
  }
});
$("anim-scrub").addEventListener("input", (e) => {
  const tr = S.plan && S.plan.trajectory;
  if (tr) setTime(tr.duration * +e.target.value / 1000);
});

// ---- plots ------------------------------------------------------------------------------------------------

function plot(id, xs, ys, cursor, color) {
  const c = $(id), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
  if (!xs || xs.length < 2) return;
  const L = 40, R = 16, T = 8, B = 18, W = c.width - L - R, H = c.height - T - B;
  const x0 = xs[0], x1 = xs[xs.length - 1] || 1;
  let y0 = Math.min(0, ...ys), y1 = Math.max(...ys);
  if (y1 - y0 < 1e-9) y1 = y0 + 1;
  const px = (x) => L + W * (x - x0) / (x1 - x0 || 1), py = (y) => T + H * (1 - (y - y0) / (y1 - y0));
  g.strokeStyle = "#999"; g.lineWidth = 1; g.strokeRect(L, T, W, H);
  g.fillStyle = "#444"; g.font = "10px system-ui"; g.textAlign = "right";
  g.fillText(y1.toFixed(2), L - 3, T + 8); g.fillText(y0.toFixed(2), L - 3, T + H);
  g.textAlign = "center"; g.fillText(x0.toFixed(1), L, c.height - 4); g.fillText(x1.toFixed(1), L + W, c.height - 4);
  if (y0 < 0) { g.strokeStyle = "#ccc"; g.beginPath(); g.moveTo(L, py(0)); g.lineTo(L + W, py(0)); g.stroke(); }
  g.strokeStyle = color; g.lineWidth = 1.5; g.beginPath();
  xs.forEach((x, i) => (i ? g.lineTo(px(x), py(ys[i])) : g.moveTo(px(x), py(ys[i]))));
  g.stroke();
  if (cursor !== null && cursor !== undefined) {
    g.strokeStyle = "#2a6"; g.beginPath(); g.moveTo(px(cursor), T); g.lineTo(px(cursor), T + H); g.stroke();
  }
}

function plots() {
  const doc = S.plan, tr = doc && doc.trajectory;
  const cursor = tr && (S.anim.playing || S.anim.t > 0) ? S.anim.t : null;
  plot("plot-speed", tr && tr.t, tr && tr.controls.map((c) => Math.hypot(c[0], c[1])), cursor, COLORS.forward);
  plot("plot-turn", tr && tr.t, tr && tr.controls.map((c) => c[2]), cursor, COLORS.spin);
  const cl = doc && doc.clearance;
  plot("plot-clearance", cl && cl.s, cl && cl.values, null, "#555");
}

// ---- history ----------------------------------------------------------------------------------------------

async function loadHistory() {
  let body;
  try { body = await json("/v1/plans?limit=15"); } catch (e) { return; }
  const ul = $("history");
  ul.innerHTML = "";
  for (const p of body.plans) {
    const li = document.createElement("li");
    li.dataset.testid = "history-item"; li.dataset.id = p.id;
    const when = (p.created || "").replace("T", " ").slice(5, 19);
    li.textContent = `${p.planner || "?"}: ${p.status || p.state}`;
    const small = document.createElement("small"); small.textContent = ` ${when}`; li.appendChild(small);
    li.addEventListener("click", async () => {
      const doc = await json(`/v1/plans/${p.id}`);
      if (p.map_id && (!S.map || S.map.id !== p.map_id)) await selectMap(p.map_id);
      if (doc.start && doc.goal) { S.start = doc.start; S.goal = doc.goal; poseToInputs(); }
      S.planId = p.id;
      showPlan(doc);
    });
    ul.appendChild(li);
  }
}

// hooks for tests and users' own automation (beside the data-testid attributes): map <-> canvas pixels, and
// whether the map's picture is drawn
window.wheelplan = {
  toScreen: (x, y) => toScreen(x, y),
  toWorld: (px, py) => toWorld(px, py),
  mapShown: () => Boolean(S.map && S.image && !S.loading),
  planId: () => S.planId,
};

// ---- start ------------------------------------------------------------------------------------------------

window.addEventListener("resize", resize);
(async () => {
  setMode("start");
  resize();
  try {
    const ready = await (await fetch("/readyz")).json();  // public: says whether the rest needs the token
    if (ready.token_required && !S.token) askToken();
    await loadForms();
    await loadMaps();
    await loadHistory();
    if (!S.map && S.maps.length) await selectMap(S.maps[0].id);
    plots();
  } catch (e) {
    status(`The service did not answer: ${e.message}`, "bad");
  }
})();
