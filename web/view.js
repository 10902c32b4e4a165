// The robot view and the joint plots, drawn from the state messages. Everything drawn comes in
// world coordinates W from the server (the robot's strips, feet, each device's handle, target,
// force and commanded foot); the view only places W on the canvas, following the base.
//
// After a replay the replayed robot walks beside the live one as a ghost: the `replayed`
// message's frames played in a loop at their own pace, each moved so that its hip stands
// GHOST_BESIDE leg reaches (r_max) ahead of the live hip (the ghost walks on the spot; its legs
// show the gait).
//
// The quadruped also comes seen from above (`state.top`, W's x–y plane): its feet, the support
// polygon of those down, the CoM and the ZMP, drawn on #top around the CoM.
//
// Importing this does nothing: `mount` finds the canvases and registers the handlers, and the
// handle's `start` begins drawing.

const HISTORY_S = 5;
const FORCE_M_PER_N = 0.01;
const COLORS = ["#2a62c9", "#c9632a", "#2e9d4f", "#8a2ac9", "#c92a7a", "#2ac9c0"];
const GHOST_BESIDE = 2.2;
const TOP_PX_PER_M = 500;

// The view on `document`'s canvases (#view, #plot-…), drawn from `protocol`'s messages.
export function mount(document, protocol) {
  const { telerun, on } = protocol;
  const view = document.getElementById("view");
  const ctx = view.getContext("2d");
  const history = []; // {t, q_da, q_a, tau_j}
  let camera = null;  // world x at the view's centre
  let ghost = null;   // {dt_s, frames, since: ms}

  on("hello", () => {
    history.length = 0;
    camera = null;
    ghost = null;
  });
  on("replayed", (m) => {
    ghost = m.ghost.frames.length ? { ...m.ghost, since: performance.now() } : null;
  });
  on("state", (m) => {
    history.push({ t: m.t, q_da: m.q_da, q_a: m.q_a, tau_j: m.tau_j });
    while (history.length && m.t - history[0].t > HISTORY_S) history.shift();
    if (history.length && m.t < history[history.length - 1].t) history.length = 0;
  });

  // Canvas pixels per metre: the leg's reach fills about half the view's height.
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

  // The pointer of `event` in the canvas's own pixels.
  function canvasPoint(event) {
    const r = view.getBoundingClientRect();
    return [((event.clientX - r.left) / r.width) * view.width, ((event.clientY - r.top) / r.height) * view.height];
  }

  // A point of W in the page's CSS pixels (for tests driving the pointer), or null before the
  // first state.
  function toClient(p) {
    if (camera === null) return null;
    const [cx, cy] = toCanvas(p);
    const r = view.getBoundingClientRect();
    return [r.left + (cx / view.width) * r.width, r.top + (cy / view.height) * r.height];
  }

  function ready() {
    return camera !== null && telerun.state !== null && telerun.hello !== null;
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

  function cross(p, color) {
    const [x, y] = toCanvas(p);
    ctx.strokeStyle = color;
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x - 6, y); ctx.lineTo(x + 6, y); ctx.moveTo(x, y - 6); ctx.lineTo(x, y + 6); ctx.stroke();
  }

  function drawRobot(m) {
    const base = m.base;
    if (camera === null || Math.abs(base[0] - camera) > 0.5) camera = base[0];
    camera += 0.1 * (base[0] - camera);
    // Ground with ticks every 10 cm, so that motion shows.
    const [left] = toWorld(0, 0), [right] = toWorld(view.width, 0);
    line([[left, 0], [right, 0]], "#5a6270", 2);
    for (let x = Math.floor(left * 10) / 10; x < right; x += 0.1) line([[x, 0], [x - 0.02, -0.03]], "#9aa1ad", 1);
    // Workspace: SAT's annulus about the hip.
    const [hx, hy] = toCanvas(base);
    ctx.strokeStyle = "#d6dae1";
    ctx.lineWidth = 1;
    for (const r of [telerun.hello.mapping.r_min, telerun.hello.mapping.r_max]) {
      ctx.beginPath(); ctx.arc(hx, hy, r * scale(), 0, 2 * Math.PI); ctx.stroke();
    }
    if (ghost) drawGhost(base);
    m.strips.forEach((strip, i) => line(strip, i === 0 ? "#1d2330" : i === 1 ? "#2a62c9" : "#c9632a", 6));
    m.feet.forEach((f, i) => circle(f, 5, m.contacts[i] ? "#2e9d4f" : "#9aa1ad", true));
    // Devices: the hand (ring), the handle (disc), the force on the handle (arrow) and where
    // the device commands the foot, x_sat (cross).
    for (const d of m.devices) {
      line([d.target_w, d.handle_w], "#c9a22a", 1);
      circle(d.target_w, 9, "#c9a22a", false);
      circle(d.handle_w, 6, d.live ? "#c9a22a" : "#9aa1ad", true);
      cross(d.foot_target, "#2a62c9");
      arrow(d.handle_w, [d.force_w[0] * FORCE_M_PER_N, d.force_w[1] * FORCE_M_PER_N], "#b3261e");
    }
  }

  // The ghost's current frame, its hip GHOST_BESIDE leg reaches ahead of the live `base`.
  function drawGhost(base) {
    const k = Math.floor((performance.now() - ghost.since) / 1000 / ghost.dt_s) % ghost.frames.length;
    const frame = ghost.frames[k];
    const hip = frame[0].reduce((sum, p) => sum + p[0], 0) / frame[0].length;
    const dx = base[0] + GHOST_BESIDE * telerun.hello.mapping.r_max - hip;
    frame.forEach((strip) => line(strip.map((p) => [p[0] + dx, p[1]]), "rgba(90, 98, 112, 0.35)", 6));
    telerun.ghostFrames += 1;
  }

  function drawPlots() {
    for (const key of ["q_da", "q_a", "tau_j"]) {
      const c = document.getElementById(`plot-${key}`);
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

  // The quadruped from above, TOP_PX_PER_M, the CoM at the canvas's centre, x to the right
  // and y up.
  function drawTop(top) {
    const c = document.getElementById("top");
    const g = c.getContext("2d");
    g.fillStyle = "#ffffff";
    g.fillRect(0, 0, c.width, c.height);
    const at = (p) => [c.width / 2 + (p[0] - top.com[0]) * TOP_PX_PER_M, c.height / 2 - (p[1] - top.com[1]) * TOP_PX_PER_M];
    if (top.support.length > 1) {
      g.fillStyle = "rgba(46, 157, 79, 0.18)";
      g.strokeStyle = "#2e9d4f";
      g.lineWidth = 2;
      g.beginPath();
      top.support.forEach((p, i) => { const [x, y] = at(p); if (i === 0) g.moveTo(x, y); else g.lineTo(x, y); });
      g.closePath();
      g.fill();
      g.stroke();
    }
    top.feet.forEach((f, i) => {
      const [x, y] = at(f);
      g.fillStyle = telerun.state.contacts[i] ? "#2e9d4f" : "#9aa1ad";
      g.beginPath(); g.arc(x, y, 6, 0, 2 * Math.PI); g.fill();
    });
    const [cx, cy] = at(top.com);
    g.strokeStyle = "#1d2330";
    g.lineWidth = 2;
    g.beginPath(); g.moveTo(cx - 8, cy); g.lineTo(cx + 8, cy); g.moveTo(cx, cy - 8); g.lineTo(cx, cy + 8); g.stroke();
    if (top.zmp) {
      const [zx, zy] = at(top.zmp);
      g.fillStyle = "#b3261e";
      g.beginPath(); g.arc(zx, zy, 4, 0, 2 * Math.PI); g.fill();
    }
    g.fillStyle = "#5a6270";
    g.font = "11px system-ui";
    g.fillText(top.margin === null ? "margin –" : `margin ${(1000 * top.margin).toFixed(0)} mm`, 6, 14);
    telerun.topFrames += 1;
  }

  function draw() {
    telerun.frames += 1;
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, view.width, view.height);
    if (telerun.state && telerun.hello) {
      drawRobot(telerun.state);
      if (telerun.state.top) drawTop(telerun.state.top);
    } else {
      ctx.fillStyle = "#5a6270";
      ctx.font = "16px system-ui";
      ctx.fillText("waiting for the server…", 20, 30);
    }
    drawPlots();
    requestAnimationFrame(draw);
  }

  function start() {
    requestAnimationFrame(draw);
  }

  return { scale, toWorld, canvasPoint, toClient, ready, start };
}
