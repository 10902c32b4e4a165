// telerun's page: a virtual haptic device (drag on the view), the robot live, and the controls.
// The protocol (telerun.ws/1) is in web/README.md. `window.telerun` exposes the page's state
// for tests and for the browser console.
"use strict";

const telerun = {
  hello: null,      // the server's hello
  state: null,      // the newest state message
  states: 0,        // state messages received
  controller: null, // who holds control
  lists: { recordings: [], trajectories: [] },
  selected: { recordings: null, trajectories: null },
  fitted: null,
  replayed: null,
  study: null,      // the newest study progress or result
  frames: 0,        // frames drawn
  socket: null,
  send(message) {
    if (this.socket && this.socket.readyState === WebSocket.OPEN) {
      this.socket.send(JSON.stringify(message));
    }
  },
};
window.telerun = telerun;

const $ = (id) => document.getElementById(id);
const view = $("view");
const ctx = view.getContext("2d");
const HISTORY_S = 5;
const history = []; // {t, q_da, q_a, tau_j}
let camera = null;  // world x at the view's centre
let drag = null;    // {device, pointerId}

function log(text, isError) {
  const li = document.createElement("li");
  li.textContent = text;
  if (isError) li.className = "error";
  $("log").prepend(li);
  while ($("log").children.length > 50) $("log").lastChild.remove();
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  telerun.socket = socket;
  socket.onopen = () => { $("status").textContent = "connected"; };
  socket.onclose = () => {
    $("status").textContent = "disconnected — retrying";
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => receive(JSON.parse(event.data));
}

function receive(m) {
  switch (m.type) {
    case "hello":
      telerun.hello = m;
      telerun.controller = m.controller;
      history.length = 0;
      camera = null;
      $("robot").value = m.kind;
      showControl();
      log(`connected as client ${m.client}: ${m.robot}, ${m.rate_hz} Hz, device ${m.device.name}`);
      break;
    case "state":
      telerun.state = m;
      telerun.states += 1;
      telerun.controller = m.controller;
      history.push({ t: m.t, q_da: m.q_da, q_a: m.q_a, tau_j: m.tau_j });
      while (history.length && m.t - history[0].t > HISTORY_S) history.shift();
      if (history.length && m.t < history[history.length - 1].t) history.length = 0;
      showReadout(m);
      showControl();
      if (m.study && JSON.stringify(m.study) !== JSON.stringify(telerun.study)) showStudy(m.study);
      break;
    case "optimizing":
    case "optimized":
      showStudy(m);
      if (m.type === "optimized") log(`optimised ${m.trajectory} → ${m.best}`);
      break;
    case "control":
      telerun.controller = m.controller;
      showControl();
      break;
    case "lists":
      telerun.lists = m;
      showList("recordings");
      showList("trajectories");
      break;
    case "recording":
      log(m.active ? `recording ${m.file}` : `recorded ${m.file} (${m.rows} rows)`);
      break;
    case "fitted":
      telerun.fitted = m;
      telerun.selected.trajectories = m.trajectory;
      showList("trajectories");
      $("fit-summary").textContent =
        `${m.recording} → ${m.trajectory}\n` +
        `ω0 ${m.omega0.toFixed(4)} rad/s (${(m.omega0 / 2 / Math.PI).toFixed(4)} Hz), φ0 ${m.phi0.toFixed(4)} s\n` +
        `window ${m.window[0].toFixed(2)}–${m.window[1].toFixed(2)} s, ${m.periods} periods\n` +
        `RMSE vs mean ${m.rmse_mean.map((v) => v.toFixed(4)).join(", ")} rad\n` +
        `RMSE vs recording ${m.rmse_raw.map((v) => v.toFixed(4)).join(", ")} rad`;
      log(`fitted ${m.recording}`);
      break;
    case "replayed": {
      telerun.replayed = m;
      const r = m.metrics;
      $("replay-metrics").textContent =
        `${m.trajectory}\n` +
        `v ${r.v_m_s.toFixed(3)} m/s over ${r.distance_m.toFixed(2)} m in ${r.time_s.toFixed(2)} s\n` +
        `E ${r.energy_j.toFixed(2)} J, CoT ${r.cot.toFixed(3)}, CoT_v0 ${r.cot_v0.toFixed(3)} (v0 ${r.v0_m_s.toFixed(3)})\n` +
        `clearance ${(r.clearance_m * 100).toFixed(1)} cm, ${r.hops} hops`;
      log(`replayed ${m.trajectory}`);
      break;
    }
    case "reply":
      if (m.re !== "take_control" && m.re !== "release_control") log(`${m.re}: ok`);
      break;
    case "error":
      log(`${m.re ? m.re + ": " : ""}${m.message}`, true);
      break;
  }
}

function showStudy(m) {
  telerun.study = m;
  const bar = $("study-progress");
  if (!m.done) {
    bar.max = m.total;
    bar.value = m.trial;
    const best = m.best_cost === null || m.best_cost === undefined ? "–" : m.best_cost.toFixed(4);
    $("study").textContent = `${m.trajectory}: trial ${m.trial}/${m.total}, best CoT_v0 ${best}`;
    return;
  }
  const r = m.report;
  bar.max = 1;
  bar.value = 1;
  const base = r.baseline.cost === null ? "–" : r.baseline.cost.toFixed(4);
  const best = r.best ? r.best.cost.toFixed(4) : "–";
  const gain = r.improvement === null ? "" : ` (${(100 * r.improvement).toFixed(1)} % better)`;
  $("study").textContent =
    `${m.trajectory} → ${m.best}\n${r.trials} trials in ${r.wall_s.toFixed(1)} s\n` +
    `CoT_v0: fitted gait ${base}, best ${best}${gain}`;
}

function showReadout(m) {
  $("v").textContent = `${m.v.toFixed(3)} m/s`;
  $("cot").textContent = m.cot === null ? "– (not moving)" : m.cot.toFixed(3);
  $("t").textContent = `${m.t.toFixed(1)} s`;
  const l = m.loop;
  $("loop").textContent = l.error
    ? l.error
    : `${l.ticks} ticks, period ${l.period_us.toFixed(0)} µs, compute ${l.compute_us.toFixed(0)} µs, ${l.overruns} overruns`;
  $("recording").textContent = m.recording.active ? `${m.recording.file} (${m.recording.rows} rows)` : "off";
}

function isMine() {
  return telerun.hello && telerun.controller === telerun.hello.client;
}

function showControl() {
  const c = telerun.controller;
  $("control").textContent = isMine() ? "release control" : "take control";
  $("status").textContent = c === null ? "nobody controls" : isMine() ? "you control" : `client ${c} controls`;
}

function showList(kind) {
  const ul = $(kind);
  ul.replaceChildren();
  for (const name of telerun.lists[kind]) {
    const li = document.createElement("li");
    li.textContent = name;
    if (name === telerun.selected[kind]) li.className = "selected";
    li.onclick = () => { telerun.selected[kind] = name; showList(kind); };
    ul.append(li);
  }
}

// --- the view -------------------------------------------------------------------------

function scale() {
  const rMax = telerun.hello ? telerun.hello.mapping.r_max : 0.3;
  return (0.55 * view.height) / (rMax * 1.6);
}

function toCanvas(p) {
  const s = scale();
  return [view.width / 2 + (p[0] - camera) * s, view.height * 0.88 - p[1] * s];
}

function toWorld(x, y) {
  const s = scale();
  return [(x - view.width / 2) / s + camera, (view.height * 0.88 - y) / s];
}

function rotate(v, a) {
  const c = Math.cos(a), s = Math.sin(a);
  return [c * v[0] - s * v[1], s * v[0] + c * v[1]];
}

// Device coordinates (Ω) → W: x_in = K_S (x, z) + x0 in B, then B → W at the base.
function deviceToWorld(pos, base) {
  const m = telerun.hello.mapping;
  const b = [m.k_s[0] * pos[0] + m.x0[0], m.k_s[1] * pos[2] + m.x0[1]];
  const w = rotate(b, base[2]);
  return [base[0] + w[0], base[1] + w[1]];
}

function line(points, color, width) {
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.beginPath();
  points.forEach((p, i) => {
    const [x, y] = toCanvas(p);
    if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
  });
  ctx.stroke();
}

function arrow(from, vector, color) {
  const [x0, y0] = toCanvas(from);
  const [x1, y1] = toCanvas([from[0] + vector[0], from[1] + vector[1]]);
  ctx.strokeStyle = ctx.fillStyle = color;
  ctx.lineWidth = 3;
  ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
  const a = Math.atan2(y1 - y0, x1 - x0);
  ctx.beginPath();
  ctx.moveTo(x1, y1);
  ctx.lineTo(x1 - 10 * Math.cos(a - 0.4), y1 - 10 * Math.sin(a - 0.4));
  ctx.lineTo(x1 - 10 * Math.cos(a + 0.4), y1 - 10 * Math.sin(a + 0.4));
  ctx.fill();
}

function circle(p, radius, color, filled) {
  const [x, y] = toCanvas(p);
  ctx.beginPath();
  ctx.arc(x, y, radius, 0, 2 * Math.PI);
  if (filled) { ctx.fillStyle = color; ctx.fill(); } else { ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.stroke(); }
}

const FORCE_M_PER_N = 0.01;

function draw() {
  telerun.frames += 1;
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(0, 0, view.width, view.height);
  const m = telerun.state;
  if (m && telerun.hello) {
    const base = m.base;
    if (camera === null || Math.abs(base[0] - camera) > 0.5) camera = base[0];
    camera += 0.1 * (base[0] - camera);
    // Ground with ticks every 10 cm, so that motion shows.
    const [left] = toWorld(0, 0), [right] = toWorld(view.width, 0);
    line([[left, 0], [right, 0]], "#5a6270", 2);
    for (let x = Math.floor(left * 10) / 10; x < right; x += 0.1) line([[x, 0], [x - 0.02, -0.03]], "#9aa1ad", 1);
    // Workspace: SAT's annulus about the hip.
    const s = scale();
    const [hx, hy] = toCanvas(base);
    ctx.strokeStyle = "#d6dae1";
    ctx.lineWidth = 1;
    for (const r of [telerun.hello.mapping.r_min, telerun.hello.mapping.r_max]) {
      ctx.beginPath(); ctx.arc(hx, hy, r * s, 0, 2 * Math.PI); ctx.stroke();
    }
    // The robot.
    m.strips.forEach((strip, i) => line(strip, i === 0 ? "#1d2330" : i === 1 ? "#2a62c9" : "#c9632a", 6));
    m.feet.forEach((f, i) => circle(f, 5, m.contacts[i] ? "#2e9d4f" : "#9aa1ad", true));
    // Devices: pointer target (ring), handle (disc), the force on the handle (arrow).
    m.devices.forEach((d) => {
      const handle = deviceToWorld(d.pos, base);
      const target = deviceToWorld(d.target, base);
      line([target, handle], "#c9a22a", 1);
      circle(target, 9, "#c9a22a", false);
      circle(handle, 6, d.live ? "#c9a22a" : "#9aa1ad", true);
      // Where the device commands the foot (x_sat): a cross.
      const [fx, fy] = toCanvas(d.foot_target);
      ctx.strokeStyle = "#2a62c9";
      ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(fx - 6, fy); ctx.lineTo(fx + 6, fy); ctx.moveTo(fx, fy - 6); ctx.lineTo(fx, fy + 6); ctx.stroke();
      arrow(handle, rotate([d.force[0] * FORCE_M_PER_N, d.force[2] * FORCE_M_PER_N], base[2]), "#b3261e");
    });
  } else {
    ctx.fillStyle = "#5a6270";
    ctx.font = "16px system-ui";
    ctx.fillText("waiting for the server…", 20, 30);
  }
  drawPlots();
  requestAnimationFrame(draw);
}

const COLORS = ["#2a62c9", "#c9632a", "#2e9d4f", "#8a2ac9", "#c92a7a", "#2ac9c0"];

function drawPlots() {
  for (const key of ["q_da", "q_a", "tau_j"]) {
    const c = $(`plot-${key}`);
    const g = c.getContext("2d");
    g.fillStyle = "#ffffff";
    g.fillRect(0, 0, c.width, c.height);
    if (history.length < 2) continue;
    let lo = Infinity, hi = -Infinity;
    for (const h of history) for (const v of h[key]) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const t0 = history[history.length - 1].t - HISTORY_S;
    const x = (t) => ((t - t0) / HISTORY_S) * c.width;
    const y = (v) => c.height - 4 - ((v - lo) / (hi - lo)) * (c.height - 8);
    const joints = history[history.length - 1][key].length;
    for (let j = 0; j < joints; j++) {
      g.strokeStyle = COLORS[j % COLORS.length];
      g.lineWidth = 1.5;
      g.beginPath();
      history.forEach((h, i) => { if (i === 0) g.moveTo(x(h.t), y(h[key][j])); else g.lineTo(x(h.t), y(h[key][j])); });
      g.stroke();
    }
    g.fillStyle = "#5a6270";
    g.font = "10px system-ui";
    g.fillText(hi.toFixed(2), 2, 10);
    g.fillText(lo.toFixed(2), 2, c.height - 2);
  }
}

// --- the virtual device: pointer drag ------------------------------------------------------

// The pointer in the canvas's own pixels.
function pointerCanvas(event) {
  const r = view.getBoundingClientRect();
  return [((event.clientX - r.left) / r.width) * view.width, ((event.clientY - r.top) / r.height) * view.height];
}

function pointerWorld(event) {
  return toWorld(...pointerCanvas(event));
}

// The drag moves the hand by as much as the pointer moves on the screen (in device
// coordinates: the view's metres divided by K_S), from where the hand was when the button went
// down. Relative and in screen space, like a real device on a desk: neither the robot nor the
// view following it moves the hand.
view.addEventListener("pointerdown", (event) => {
  const m = telerun.state;
  if (!m || !telerun.hello || camera === null) return;
  if (!isMine()) telerun.send({ type: "take_control" });
  const p = pointerWorld(event);
  // The nearest handle (the biped has two).
  let best = 0, bestDistance = Infinity;
  m.devices.forEach((d, i) => {
    const h = deviceToWorld(d.pos, m.base);
    const distance = Math.hypot(h[0] - p[0], h[1] - p[1]);
    if (distance < bestDistance) { best = i; bestDistance = distance; }
  });
  drag = { device: best, from: pointerCanvas(event), hand: m.devices[best].target.slice() };
  view.setPointerCapture(event.pointerId);
});

function moveTo(event) {
  if (!drag || !telerun.hello) return;
  const p = pointerCanvas(event), s = scale();
  const m = telerun.hello.mapping, d = telerun.hello.device;
  const clamp = (v, i) => Math.min(d.workspace_max[i], Math.max(d.workspace_min[i], v));
  const pos = [
    clamp(drag.hand[0] + (p[0] - drag.from[0]) / s / m.k_s[0], 0),
    drag.hand[1],
    clamp(drag.hand[2] - (p[1] - drag.from[1]) / s / m.k_s[1], 2),
  ];
  telerun.send({ type: "target", device: drag.device, pos });
}

view.addEventListener("pointermove", moveTo);
for (const end of ["pointerup", "pointercancel"]) {
  view.addEventListener(end, () => { drag = null; });
}

// --- controls --------------------------------------------------------------------------

function theta() {
  const out = {};
  for (const input of $("theta").querySelectorAll("input")) {
    if (input.value !== "" && Number.isFinite(Number(input.value))) out[input.name] = Number(input.value);
  }
  return out;
}

const actions = {
  control: () => telerun.send({ type: isMine() ? "release_control" : "take_control" }),
  reset: () => telerun.send({ type: "reset" }),
  record: () => telerun.send({ type: "record" }),
  stop: () => telerun.send({ type: "stop" }),
  fit: () => telerun.send({ type: "fit", recording: telerun.selected.recordings ?? undefined }),
  replay: () => telerun.send({ type: "replay", trajectory: telerun.selected.trajectories ?? undefined, theta: theta() }),
  optimize: () => telerun.send({ type: "optimize", trajectory: telerun.selected.trajectories ?? undefined }),
};

for (const button of document.querySelectorAll("button[data-action]")) {
  button.addEventListener("click", () => actions[button.dataset.action]());
}
$("robot").addEventListener("change", () => telerun.send({ type: "switch_robot", robot: $("robot").value }));

connect();
requestAnimationFrame(draw);
