// mjx-swarm live page: the scenario form, the WebSocket to the simulator, the canvas view.
// Plain JS, no build step, nothing fetched from elsewhere. The drawing follows mjx_swarm/render.py.
"use strict";

const S = {
  vars: [],            // config.describe() from /api/variables
  colours: {},         // behaviour name -> [r, g, b]
  behaviours: [],      // behaviour index -> name
  serverErrors: {},    // field -> the simulator's message
  ws: null,
  scene: null,         // {arenas: [geometry], rows, cols, seeds}
  frame: null,         // the latest frame message
  trails: [],          // per arena: [[x, y], ...] object positions so far
  results: null,       // per arena: results or null
  state: "connecting",
  validateTimer: null,
};

const $ = (id) => document.getElementById(id);
const BG = "#ffffff", FLOOR = "#f6f6f2", WALL = "#2d2d2d", GOAL_FILL = "#c8deff",
  GOAL_EDGE = "#2850a0", OBJ_FILL = "#466ebe", OBJ_EDGE = "#192d5f", TRAIL = "#785aaa",
  EDGE = "#141414", TEXT = "#141414", GAP = "#c8c8c8";

// ---------------------------------------------------------------- form

function buildForm(vars) {
  const root = $("fields");
  root.textContent = "";
  let fs = null, group = null;
  for (const v of vars) {
    if (v.group !== group) {
      group = v.group;
      fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = group;
      fs.appendChild(lg);
      root.appendChild(fs);
    }
    const row = document.createElement("div");
    row.className = "row";
    row.id = "row-" + v.name;
    const label = document.createElement("label");
    label.htmlFor = "f-" + v.name;
    label.textContent = v.name;
    const range = v.lo !== null && v.lo !== undefined ? ` Allowed: ${v.lo} to ${v.hi}.` : "";
    const choices = v.choices ? ` One of: ${v.choices.join(", ")}.` : "";
    label.title = `${v.doc}${v.unit ? " [" + v.unit + "]" : ""}. Default ${v.default}.` +
      `${range}${choices} ${v.source}`;
    let input;
    if (v.choices) {
      input = document.createElement("select");
      for (const c of v.choices) {
        const o = document.createElement("option");
        o.value = o.textContent = c;
        input.appendChild(o);
      }
    } else if (v.type === "bool") {
      input = document.createElement("input");
      input.type = "checkbox";
    } else if (v.type === "int" || v.type === "float") {
      input = document.createElement("input");
      input.type = "number";
      input.required = true;
      input.step = v.type === "int" ? "1" : "any";
      if (v.lo !== null && v.lo !== undefined) { input.min = v.lo; input.max = v.hi; }
    } else {
      input = document.createElement("input");
      input.type = "text";
      if (v.name === "object_vertices") input.placeholder = "[[0,0],[1,0],[0,1]] (polygon only)";
    }
    input.id = "f-" + v.name;
    input.name = v.name;
    input.dataset.type = v.type;
    setValue(input, v);
    const unit = document.createElement("span");
    unit.className = "unit";
    unit.textContent = v.unit;
    const err = document.createElement("p");
    err.className = "err";
    err.id = "err-" + v.name;
    err.setAttribute("aria-live", "polite");
    input.addEventListener("input", () => { delete S.serverErrors[v.name]; showError(v.name); scheduleValidate(); });
    input.addEventListener("change", () => { showError(v.name); scheduleValidate(); });
    row.append(label, input, unit, err);
    fs.appendChild(row);
  }
}

function setValue(input, v) {
  if (input.type === "checkbox") input.checked = !!v.default;
  else input.value = v.default === null || v.default === undefined ? "" : String(v.default);
}

function inputs() { return S.vars.map((v) => $("f-" + v.name)); }

function formValues() {
  const out = {};
  for (const el of inputs()) out[el.name] = el.type === "checkbox" ? el.checked : el.value;
  return out;
}

// The browser's own message (range, required, integer) first, else the simulator's.
function showError(name) {
  const el = $("f-" + name), err = $("err-" + name);
  if (!el || !err) return;
  const msg = !el.validity.valid ? el.validationMessage : (S.serverErrors[name] || "");
  err.textContent = msg;
  $("row-" + name).classList.toggle("bad", !!msg);
}

function showAllErrors() { for (const v of S.vars) showError(v.name); }

function scheduleValidate() {
  clearTimeout(S.validateTimer);
  S.validateTimer = setTimeout(() => send({type: "validate", values: formValues()}), 250);
}

function applyServerErrors(msg) {
  S.serverErrors = msg.errors || {};
  showAllErrors();
  $("form-error").textContent = msg.error || "";
  const first = Object.keys(S.serverErrors)[0];
  if (first && msg.type === "invalid") $("f-" + first).scrollIntoView({block: "nearest"});
}

// ---------------------------------------------------------------- socket

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  S.ws = ws;
  ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  ws.onclose = () => { setStatus("disconnected", "disconnected; reconnecting..."); setTimeout(connect, 1500); };
}

function send(msg) {
  if (S.ws && S.ws.readyState === WebSocket.OPEN) S.ws.send(JSON.stringify(msg));
}

function onMessage(msg) {
  switch (msg.type) {
    case "status": setStatus(msg.state, msg.message); break;
    case "validation": applyServerErrors(msg); break;
    case "invalid": applyServerErrors(msg); break;
    case "scene": newScene(msg); break;
    case "frame":
      S.frame = msg;
      msg.arenas.forEach((a, i) => { if (a.obj[0] !== null) S.trails[i].push([a.obj[0], a.obj[1]]); });
      draw();
      break;
    case "results": showResults(msg); break;
  }
}

function setStatus(state, message) {
  S.state = state;
  const el = $("status");
  el.dataset.state = state;
  const text = {idle: "idle", compiling: "compiling...", running: "running", paused: "paused",
    finished: "finished", error: "error", disconnected: "disconnected", refused: "not started"}[state] || state;
  el.textContent = message ? `${text}: ${message}` : text;
  const live = state === "running" || state === "paused" || state === "compiling";
  $("pause").disabled = !(state === "running" || state === "paused");
  $("pause").textContent = state === "paused" ? "Resume" : "Pause";
  $("reset").disabled = !(live || state === "finished" || state === "error");
}

// ---------------------------------------------------------------- controls

function start() {
  const bad = inputs().filter((el) => !el.checkValidity());
  showAllErrors();
  if (bad.length) {
    setStatus("refused", `fix ${bad.map((el) => el.name).join(", ")}`);
    bad[0].focus();
    return;
  }
  $("results").hidden = true;
  S.results = null;
  send({type: "start", values: formValues(), arenas: +$("arenas").value, seed: +$("seed").value || 0,
    speed: +$("speed").value});
}

function resetForm() {
  for (const v of S.vars) setValue($("f-" + v.name), v);
  S.serverErrors = {};
  showAllErrors();
  $("form-error").textContent = "";
}

// ---------------------------------------------------------------- drawing (as render.py)

function layoutOf(g, tw) {
  const margin = Math.max(6, Math.floor(tw / 60));
  const font = Math.max(10, Math.min(18, Math.floor(tw / 42)));
  const pad = Math.max(3, Math.floor(tw / 160));
  const header = 2 * font + 3 * pad;
  const scale = (tw - 2 * margin) / g.arena_width_m;
  const h = header + Math.ceil(scale * g.arena_height_m) + 2 * margin;
  return {margin, font, pad, header, scale, w: tw, h, ox: tw / 2, oy: header + margin + 0.5 * scale * g.arena_height_m};
}

function newScene(msg) {
  S.scene = msg;
  S.trails = msg.arenas.map(() => []);
  S.frame = null;
  S.results = msg.arenas.map(() => null);
  const gap = 4, cv = $("arena");
  const tw = Math.floor((900 - (msg.cols - 1) * gap) / msg.cols);
  const L = layoutOf(msg.arenas[0], tw);
  cv.width = msg.cols * tw + (msg.cols - 1) * gap;
  cv.height = msg.rows * L.h + (msg.rows - 1) * gap;
  S.layout = {tw, th: L.h, gap};
}

function rgb(c, a) { return a === undefined ? `rgb(${c[0]},${c[1]},${c[2]})` : `rgba(${c[0]},${c[1]},${c[2]},${a})`; }

function colourOf(b) { return S.colours[S.behaviours[b]] || [128, 128, 128]; }

function draw() {
  const cv = $("arena"), ctx = cv.getContext("2d");
  ctx.fillStyle = GAP;
  ctx.fillRect(0, 0, cv.width, cv.height);
  if (!S.scene) return;
  const {tw, th, gap} = S.layout;
  for (let i = 0; i < S.scene.rows * S.scene.cols; i++) {
    const x0 = (i % S.scene.cols) * (tw + gap), y0 = Math.floor(i / S.scene.cols) * (th + gap);
    ctx.save();
    ctx.translate(x0, y0);
    ctx.beginPath();
    ctx.rect(0, 0, tw, th);
    ctx.clip();
    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, tw, th);
    if (i < S.scene.arenas.length && S.frame) {
      drawArena(ctx, S.scene.arenas[i], layoutOf(S.scene.arenas[i], tw), S.frame.arenas[i],
        S.trails[i], S.results ? S.results[i] : null, S.scene.arenas.length > 1 ? `arena ${i + 1}` : "");
    }
    ctx.restore();
  }
}

function drawArena(ctx, g, L, f, trail, res, label) {
  const P = (x, y) => [L.ox + L.scale * x, L.oy - L.scale * y];
  const hw = g.arena_width_m / 2, hh = g.arena_height_m / 2;
  const [x0, y0] = P(-hw, hh), [x1, y1] = P(hw, -hh);
  ctx.fillStyle = WALL;
  ctx.fillRect(x0 - 2.5, y0 - 2.5, x1 - x0 + 5, y1 - y0 + 5);
  ctx.fillStyle = FLOOR;
  ctx.fillRect(x0, y0, x1 - x0, y1 - y0);
  const [gx, gy] = P(g.goal_pos[0], g.goal_pos[1]);
  disc(ctx, gx, gy, g.goal_radius_m * L.scale, GOAL_FILL, GOAL_EDGE, 1);
  // cones of sight, clipped to the arena
  ctx.save();
  ctx.beginPath();
  ctx.rect(x0, y0, x1 - x0, y1 - y0);
  ctx.clip();
  const R = g.camera_range_m * L.scale;
  for (const [x, y, h, b] of f.robots) {
    if (x === null) continue;
    const [cx, cy] = P(x, y);
    ctx.beginPath();
    if (g.half_fov_rad >= Math.PI - 1e-3) ctx.arc(cx, cy, R, 0, 2 * Math.PI);
    else { ctx.moveTo(cx, cy); ctx.arc(cx, cy, R, -h - g.half_fov_rad, -h + g.half_fov_rad); ctx.closePath(); }
    ctx.fillStyle = rgb(colourOf(b), 0.12);
    ctx.fill();
  }
  ctx.restore();
  // the object's path
  if (trail.length > 1) {
    ctx.beginPath();
    trail.forEach(([x, y], k) => { const [px, py] = P(x, y); k ? ctx.lineTo(px, py) : ctx.moveTo(px, py); });
    ctx.strokeStyle = TRAIL;
    ctx.lineWidth = 1.5;
    ctx.lineJoin = "round";
    ctx.stroke();
  }
  // the object and its orientation line
  const [ox, oy, ot] = f.obj;
  if (ox !== null && oy !== null && ot !== null) {
    const [cx, cy] = P(ox, oy);
    if (!g.object_polygon_m) disc(ctx, cx, cy, g.object_radius_m * L.scale, OBJ_FILL, OBJ_EDGE, 1);
    else {
      const c = Math.cos(ot), s = Math.sin(ot);
      ctx.beginPath();
      g.object_polygon_m.forEach(([vx, vy], k) => {
        const [px, py] = P(ox + c * vx - s * vy, oy + s * vx + c * vy);
        k ? ctx.lineTo(px, py) : ctx.moveTo(px, py);
      });
      ctx.closePath();
      ctx.fillStyle = OBJ_FILL;
      ctx.fill();
      ctx.strokeStyle = OBJ_EDGE;
      ctx.lineWidth = 1;
      ctx.stroke();
    }
    const [tx, ty] = P(ox + 0.85 * g.object_radius_m * Math.cos(ot), oy + 0.85 * g.object_radius_m * Math.sin(ot));
    line(ctx, cx, cy, tx, ty, "#ffffff", 1.5);
  }
  // robots coloured by behaviour, with heading lines
  const rr = g.robot_radius_m * L.scale;
  for (const [x, y, h, b] of f.robots) {
    if (x === null) continue;
    const [cx, cy] = P(x, y);
    disc(ctx, cx, cy, rr, rgb(colourOf(b)), EDGE, 0.7);
    const [hx, hy] = P(x + 1.5 * g.robot_radius_m * Math.cos(h), y + 1.5 * g.robot_radius_m * Math.sin(h));
    line(ctx, cx, cy, hx, hy, EDGE, 1);
  }
  // header: time and metrics
  ctx.fillStyle = BG;
  ctx.fillRect(0, 0, L.w, L.header);
  ctx.fillStyle = TEXT;
  ctx.font = `${L.font}px sans-serif`;
  ctx.textBaseline = "top";
  const t = `t = ${fmt(f.time_s, 1)} s`;
  ctx.fillText(label ? `${label}   ${t}` : t, L.pad, L.pad);
  ctx.fillText(`path ${fmt(f.path_length_m, 2)} m   ang. err ${fmt(f.angular_error_deg, 1)} deg`, L.pad, 2 * L.pad + L.font);
  if (res) drawResults(ctx, L, res);
}

function drawResults(ctx, L, res) {
  const lines = resultLines(res);
  ctx.font = `${L.font}px sans-serif`;
  const pad = L.font / 2, lh = L.font + pad / 2;
  const bw = Math.max(...lines.map((s) => ctx.measureText(s).width)) + 2 * pad;
  const bh = lines.length * lh + 2 * pad;
  const x = L.w / 2 - bw / 2, y = L.header + (L.h - L.header) / 2 - bh / 2;
  const colour = {success: "#288c3c", timeout: "#aa6e14"}[res.status] || "#b42828";
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(x, y, bw, bh);
  ctx.strokeStyle = colour;
  ctx.lineWidth = 2;
  ctx.strokeRect(x, y, bw, bh);
  lines.forEach((s, k) => { ctx.fillStyle = k ? TEXT : colour; ctx.fillText(s, x + pad, y + pad + k * lh); });
}

function resultLines(r) {
  return [r.status.toUpperCase(), `time ${fmt(r.time_s, 1)} s`, `path efficiency ${fmt(r.path_efficiency, 3)}`,
    `angular error ${fmt(r.angular_error_deg, 1)} deg`];
}

function disc(ctx, x, y, r, fill, edge, w) {
  ctx.beginPath();
  ctx.arc(x, y, r, 0, 2 * Math.PI);
  ctx.fillStyle = fill;
  ctx.fill();
  ctx.strokeStyle = edge;
  ctx.lineWidth = w;
  ctx.stroke();
}

function line(ctx, x0, y0, x1, y1, colour, w) {
  ctx.beginPath();
  ctx.moveTo(x0, y0);
  ctx.lineTo(x1, y1);
  ctx.strokeStyle = colour;
  ctx.lineWidth = w;
  ctx.stroke();
}

function fmt(v, nd) { return v === null || v === undefined || !isFinite(v) ? "-" : Number(v).toFixed(nd); }

function drawIdle() {
  const cv = $("arena"), ctx = cv.getContext("2d");
  ctx.fillStyle = FLOOR;
  ctx.fillRect(0, 0, cv.width, cv.height);
  ctx.fillStyle = "#777";
  ctx.font = "16px sans-serif";
  ctx.textBaseline = "middle";
  ctx.fillText("Set the scenario and press Start.", 24, cv.height / 2);
}

// ---------------------------------------------------------------- results

function showResults(msg) {
  S.results = msg.arenas;
  draw();
  const body = $("results-body");
  body.textContent = "";
  msg.arenas.forEach((r, i) => {
    const tr = document.createElement("tr");
    const cells = r ? [i + 1, S.scene.seeds[i], r.status, fmt(r.time_s, 1), fmt(r.path_efficiency, 3), fmt(r.angular_error_deg, 1)]
      : [i + 1, S.scene.seeds[i], "running", "", "", ""];
    cells.forEach((c, k) => {
      const td = document.createElement("td");
      td.textContent = c;
      if (k === 2 && r) td.className = r.status;
      if (k >= 3) td.classList.add("num");
      tr.appendChild(td);
    });
    body.appendChild(tr);
  });
  $("results-title").textContent = msg.final ? "Results" : "Results so far";
  $("results").hidden = false;
}

function buildLegend(items) {
  const ul = $("legend");
  ul.textContent = "";
  for (const it of items) {
    const li = document.createElement("li");
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = rgb(it.colour);
    li.append(sw, document.createTextNode(it.label));
    ul.appendChild(li);
  }
  const li = document.createElement("li");
  li.textContent = "wedge: camera cone of sight; line on a robot: heading; purple line: object path; blue disc: goal";
  ul.appendChild(li);
}

// ---------------------------------------------------------------- start-up

async function init() {
  drawIdle();
  const meta = await (await fetch("/api/variables")).json();
  S.vars = meta.variables;
  S.colours = meta.colours;
  S.behaviours = meta.behaviours;
  buildForm(S.vars);
  buildLegend(meta.legend);
  const sel = $("arenas");
  for (const n of [1, 2, 4, 6, 9].filter((n) => n <= meta.max_arenas)) {
    const o = document.createElement("option");
    o.value = o.textContent = n;
    sel.appendChild(o);
  }
  $("start").addEventListener("click", start);
  $("pause").addEventListener("click", () => send({type: S.state === "paused" ? "resume" : "pause"}));
  $("reset").addEventListener("click", () => { send({type: "reset"}); S.scene = null; S.frame = null; $("results").hidden = true; drawIdle(); });
  $("speed").addEventListener("change", () => send({type: "speed", value: +$("speed").value}));
  $("defaults").addEventListener("click", () => { resetForm(); scheduleValidate(); });
  $("scenario").addEventListener("submit", (e) => { e.preventDefault(); start(); });
  connect();
  document.body.dataset.ready = "1";
}

init();
