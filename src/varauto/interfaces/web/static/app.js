// The page: one WebSocket to the server, state frames in, commands out (docs/web.md).
import { MapView } from "./mapview.js";
import { drawCurve } from "./curve.js";
import { resetEvents, resyncZones, updateActions, updateEvents, updateZones } from "./panel.js";

const $ = (id) => document.getElementById(id);
const view = new MapView($("map"));
const state = {
  frame: null, hello: null, lastVerdict: null, lastError: null, connected: false, opening: null,
};
const PARTS = ["path", "policy", "actions", "curve"]; // frames.PARTS on the server
let socket = null;
let sessionId = new URLSearchParams(location.search).get("session");
let token = new URLSearchParams(location.search).get("token");

// ------------------------------------------------------------------ connection
function connect() {
  const params = new URLSearchParams();
  if (sessionId) params.set("session", sessionId);
  if (token) params.set("token", token);
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${proto}//${location.host}/ws?${params}`);
  socket.onopen = () => setConnection(true);
  socket.onclose = (ev) => {
    setConnection(false);
    if (ev.code === 4401) askToken(); // the server wants its access token: ask, not retry
    else setTimeout(connect, 1000);
  };
  socket.onmessage = (ev) => receive(JSON.parse(ev.data));
}

// Code 4401: no token, or not this server's (it was restarted with another): ask for it.
function askToken() {
  $("connection").textContent = "needs the access token";
  $("token-refused").classList.toggle("hidden", !token);
  $("token-box").classList.remove("hidden");
  $("token-input").focus();
}

$("token-box").addEventListener("submit", (ev) => {
  ev.preventDefault();
  const value = $("token-input").value.trim();
  if (!value) return;
  token = value;
  const url = new URL(location.href); // a reload keeps it, like the URL serve printed
  url.searchParams.set("token", value);
  history.replaceState(null, "", url);
  $("token-box").classList.add("hidden");
  $("token-input").value = "";
  connect();
});

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

function setConnection(ok) {
  state.connected = ok;
  const badge = $("connection");
  badge.textContent = ok ? "live" : "disconnected: reconnecting…";
  badge.className = `badge ${ok ? "good" : "bad"}`;
}

const handlers = {
  hello(msg) {
    if (state.hello && state.hello.session !== msg.session) $("toast").classList.add("hidden");
    state.hello = msg;
    sessionId = msg.session;
    $("session-id").textContent = `session ${msg.session}`;
    fillSelect($("map-select"), msg.maps, msg.map);
    fillSelect($("robot-select"), msg.robots, msg.robot);
    view.setScene(msg.scene);
    view.trail = msg.trail.slice();
    view.setField(null);
    fillSelect($("field-select"), ["", ...msg.scene.via_points.map((v) => v.name)], "",
      (v) => v || "(none)");
    lastCurve = "";
    resetEvents($("events"));
    $("field-scale").classList.add("hidden");
  },
  frame(msg) {
    const f = state.frame;
    // The slow parts come only when they changed (docs/web.md): keep the ones this tab has.
    if (f && f.session === msg.session) for (const k of PARTS) if (!(k in msg)) msg[k] = f[k];
    if (f && (msg.episode !== f.episode || msg.session !== f.session)) view.trail = [];
    const last = view.trail[view.trail.length - 1];
    if (!last || Math.hypot(last[0] - msg.pose.x, last[1] - msg.pose.y) > 0.01) {
      view.trail.push([msg.pose.x, msg.pose.y]);
      if (view.trail.length > 800) view.trail.shift();
    }
    state.frame = msg;
    view.frame = msg;
    updateEvents($("events"), msg.events); // each frame's events are new: take them now, not at 8 Hz
    scheduleDraw();
  },
  verdict(msg) {
    state.lastVerdict = msg;
    // an accepted subgoal says what its route costs and whether it will be kept (msg.cost)
    if (msg.accepted) toast(`${msg.command}: accepted${msg.cost ? `; ${msg.detail}` : ""}`, "accepted");
    else toast(`Refused: ${msg.command}: ${msg.detail} (${msg.reason})`, "refused");
  },
  error(msg) {
    state.lastError = msg;
    resyncZones($("zones")); // a refused toggle leaves its box as the server has it
    toast(`Error: ${msg.detail}`, "refused");
  },
  progress(msg) {
    // Opening another session is not a job of the session whose frames still arrive.
    if (msg.kind === "open") {
      state.opening = msg.finished ? null
        : { ...msg, since: state.opening ? state.opening.since : performance.now() };
    }
    showJob(msg.finished ? null : msg.kind === "open" ? state.opening : msg);
  },
  field(msg) { view.setField(msg.field); showFieldScale(msg.via, msg.field); },
  scene(msg) {
    view.setScene(msg.scene);
    // A zone toggle changes every controller's field: the overlay is stale, ask again.
    const via = $("field-select").value;
    if (via) { view.setField(null); showFieldScale(null, null); send({ type: "field", via }); }
  },
  trail(msg) { view.trail = msg.trail.slice(); },
};

function receive(msg) {
  const handler = handlers[msg.type];
  if (handler) handler(msg);
}

// ------------------------------------------------------------------ drawing
let drawPending = false;
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { drawPending = false; view.draw(); });
}

let lastCurve = "";
function updatePanel() {
  const f = state.frame;
  if (!f) return;
  $("status-where").textContent = f.at ? "at" : "left";
  $("status-at").textContent = f.at || f.last_via || "–";
  $("status-doing").textContent = f.heading_to ? "going to" : "";
  $("status-heading").textContent = f.heading_to
    ? (f.pattern && f.pattern !== "harmonic" ? `${f.heading_to} (${f.pattern})` : f.heading_to)
    : f.steering ? "steered by you"
    : f.waiting_s !== null && f.waiting_s !== undefined
      ? `waiting for your command: it decides itself in ${f.waiting_s.toFixed(1)} s` : "–";
  $("status-task").textContent = `${f.start} → ${f.goal}`;
  $("status-episode").textContent = f.episode + 1; // the one running now
  $("status-done").textContent = `(${f.episode} done)`;
  $("status-epsilon").textContent = f.epsilon.toFixed(3);
  $("status-pose").textContent =
    `(${f.pose.x.toFixed(2)}, ${f.pose.y.toFixed(2)}) m, ${(f.pose.theta * 180 / Math.PI).toFixed(0)}°`;
  $("status-time").textContent = f.t.toFixed(1);
  $("pause").textContent = f.paused ? "Run" : "Pause";
  $("speed-value").textContent = `×${fmtSpeed(f.speed)}`;
  if (document.activeElement !== $("speed")) $("speed").value = Math.log2(f.speed);
  for (const r of document.querySelectorAll("input[name=autonomy]")) r.checked = r.value === f.autonomy;
  showJob(f.job || state.opening);
  $("actions-at").textContent = f.decision_at || "–";
  updateActions($("actions").tBodies[0], f, send);
  updateZones($("zones"), f.zones, !!(f.job && f.job.kind === "zone"), send);
  const curveKey = `${f.session} ${f.curve.episodes} ${$("curve").clientWidth}`;
  if (curveKey !== lastCurve) { lastCurve = curveKey; drawCurve($("curve"), f.curve); }
  showHint(f);
  const problem = f.task_problem;
  $("task-problem").classList.toggle("hidden", !problem);
  if (problem) setBanner(`This task cannot be done, so no episode will end: ${problem.replace(/\.$/, "")}.`);
}

// Before the first episode ends the curve is empty for half a minute or more at ×1 (Q starts
// optimistic, so the robot tries every controller first): say so, and offer Train.
function showHint(f) {
  const hint = $("learn-hint");
  const show = f.curve.episodes === 0 && !f.job && !state.opening && !f.task_problem;
  hint.classList.toggle("hidden", !show);
  if (show) $("hint-train").textContent = `Train ${$("train-n").value} episodes`;
}

function setBanner(text) { if ($("task-problem").textContent !== text) $("task-problem").textContent = text; }

// The colour scale of the field overlay: the ramp of mapview.js, its ends in field units.
function showFieldScale(via, field) {
  const box = $("field-scale");
  if (!field || field.min_positive === null) { box.classList.add("hidden"); return; }
  $("field-scale-via").textContent = via;
  $("field-scale-lo").textContent = fmtPower(field.min_positive);
  $("field-scale-hi").textContent = fmtPower(field.max);
  box.classList.remove("hidden");
}

function showJob(job) {
  const bar = $("job-progress"), text = $("job-text");
  if (!job) { bar.classList.add("hidden"); text.textContent = ""; $("train").disabled = false; return; }
  bar.classList.remove("hidden");
  if (job.total > 0) { bar.max = job.total; bar.value = job.done; }
  else bar.removeAttribute("value"); // a step that cannot count: the bar just moves
  const took = job.since === undefined ? ""
    : ` (${((performance.now() - job.since) / 1000).toFixed(0)} s)`; // a long step still moves
  text.textContent = (job.text || `${job.kind} ${job.done}/${job.total}`) + took;
  $("train").disabled = true;
}

let toastTimer = null;
function toast(text, kind) {
  const el = $("toast");
  el.textContent = text;
  el.className = kind;
  clearTimeout(toastTimer);
  const long = kind === "refused" || text.length > 80; // a sentence needs time to be read
  toastTimer = setTimeout(() => el.classList.add("hidden"), long ? 6000 : 2500);
}

// ------------------------------------------------------------------ controls
$("map").addEventListener("click", (ev) => {
  const via = view.viaAt(ev.clientX, ev.clientY);
  if (via) send({ type: "subgoal", via });
});
$("map").addEventListener("mousemove", (ev) => {
  const via = view.viaAt(ev.clientX, ev.clientY);
  if (via !== view.hover) { view.hover = via; $("map").classList.toggle("over-via", !!via); scheduleDraw(); }
});
$("pause").onclick = () => send({ type: "pause" });
$("step").onclick = () => send({ type: "step" });
$("reset").onclick = () => send({ type: "reset", learning: false });
$("forget").onclick = () => {
  if (confirm("Forget everything the robot has learned in this session?")) send({ type: "reset", learning: true });
};
$("speed").oninput = () => send({ type: "speed", speed: 2 ** Number($("speed").value) });
// The number is checked here, so a person reads what to type, not the schema's wording.
const MAX_TRAIN = Number($("train-n").max);
function train() {
  const raw = $("train-n").value.trim(), n = Number(raw);
  if (raw === "" || !Number.isInteger(n) || n < 1) toast("Train at least 1 episode (a whole number).", "refused");
  else if (n > MAX_TRAIN) toast(`Train at most ${MAX_TRAIN} episodes at once.`, "refused");
  else send({ type: "train", episodes: n });
}
$("train").onclick = train;
$("hint-train").onclick = train;
$("train-n").addEventListener("keydown", (ev) => { if (ev.key === "Enter") train(); });
for (const r of document.querySelectorAll("input[name=autonomy]")) {
  r.onchange = () => send({ type: "autonomy", level: r.value });
}
$("field-select").onchange = () => {
  const via = $("field-select").value || null;
  if (!via) { view.setField(null); showFieldScale(null, null); }
  send({ type: "field", via });
};
$("show-policy").onchange = () => { view.showPolicy = $("show-policy").checked; scheduleDraw(); };
$("map-select").onchange = () => send({ type: "choose", map: $("map-select").value });
$("robot-select").onchange = () => send({ type: "choose", robot: $("robot-select").value });

// ------------------------------------------------- joystick: keyboard and gamepad
const KEYS = {
  ArrowUp: [0, 1], KeyW: [0, 1], ArrowDown: [0, -1], KeyS: [0, -1],
  ArrowLeft: [-1, 0], KeyA: [-1, 0], ArrowRight: [1, 0], KeyD: [1, 0],
};
const held = new Set();
const typing = (el) => el && (el.tagName === "INPUT" && ["text", "number", "password"].includes(el.type));

// Capture phase: arrow keys always steer, whatever control has the focus.
window.addEventListener("keydown", (ev) => {
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const isArrow = ev.code.startsWith("Arrow");
  if (KEYS[ev.code] && (isArrow || !typing(ev.target))) {
    ev.preventDefault();
    ev.stopPropagation();
    held.add(ev.code);
    return;
  }
  if (typing(ev.target)) return;
  if (ev.code === "Space" && ev.target.tagName !== "BUTTON") { ev.preventDefault(); send({ type: "pause" }); }
  else if (ev.key === ".") send({ type: "step" });
  else if (ev.key === "+" || ev.key === "=") send({ type: "speed", speed: Math.min(64, speedNow() * 2) });
  else if (ev.key === "-") send({ type: "speed", speed: Math.max(0.25, speedNow() / 2) });
  else if (ev.key === "Escape") {
    $("field-select").value = ""; view.setField(null); showFieldScale(null, null);
    send({ type: "field", via: null });
  }
}, true);
window.addEventListener("keyup", (ev) => {
  if (KEYS[ev.code]) { held.delete(ev.code); ev.preventDefault(); }
}, true);
window.addEventListener("blur", () => held.clear()); // dead-man: losing focus lets go

const DEAD_ZONE = 0.2;
let gamepadIndex = null;
window.addEventListener("gamepadconnected", (ev) => { gamepadIndex = ev.gamepad.index; $("gamepad").classList.remove("hidden"); });
window.addEventListener("gamepaddisconnected", () => { gamepadIndex = null; $("gamepad").classList.add("hidden"); });

function stick() {
  if (held.size) {
    let dx = 0, dy = 0;
    for (const code of held) { dx += KEYS[code][0]; dy += KEYS[code][1]; }
    const n = Math.hypot(dx, dy);
    return n ? [dx / n, dy / n] : null;
  }
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  const pad = gamepadIndex !== null ? pads[gamepadIndex] : null;
  if (!pad || pad.axes.length < 2) return null;
  const x = pad.axes[0], y = -pad.axes[1]; // the stick's y points down
  const m = Math.hypot(x, y);
  if (m < DEAD_ZONE) return null; // released (or resting): stop sending, the dead-man ends it
  const scale = Math.min(1, (m - DEAD_ZONE) / (1 - DEAD_ZONE)) / m;
  return [clamp(x * scale), clamp(y * scale)];
}

// ~20 Hz while a key is held or the stick is pushed; nothing otherwise.
setInterval(() => {
  const s = stick();
  if (s) send({ type: "joystick", dx: s[0], dy: s[1] });
}, 50);
setInterval(updatePanel, 125);

// ------------------------------------------------------------------ helpers
function fillSelect(select, values, current, label = (v) => v) {
  select.replaceChildren(...values.map((v) => {
    const o = document.createElement("option");
    o.value = v; o.textContent = label(v); o.selected = v === current;
    return o;
  }));
}
function speedNow() { return state.frame ? state.frame.speed : 1; }
function fmtSpeed(s) { return s >= 10 ? s.toFixed(0) : s >= 1 ? s.toFixed(1).replace(/\.0$/, "") : s.toFixed(2); }
function clamp(v) { return Math.max(-1, Math.min(1, v)); }
function fmtPower(v) { return v >= 0.01 && v < 1000 ? v.toPrecision(2) : v.toExponential(1); }

window.varauto = { state, view, send }; // for tests and the curious
connect();
