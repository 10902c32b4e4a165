// The text beside the view: status, the live readout, the file lists, fit, replay and study
// results, and the message log.
//
// Importing this does nothing: `mount` registers the handlers that fill the text in.

// The panels in `document`, filled from `protocol`'s messages; the handle's `status(text)` sets
// the status line.
export function mount(document, protocol) {
  const { telerun, on, isMine } = protocol;
  const $ = (id) => document.getElementById(id);

  function status(text) {
    $("status").textContent = text;
  }

  function log(text, isError) {
    const li = document.createElement("li");
    li.textContent = text;
    if (isError) li.className = "error";
    $("log").prepend(li);
    while ($("log").children.length > 50) $("log").lastChild.remove();
  }

  function showControl() {
    const c = telerun.controller;
    $("control").textContent = isMine() ? "release control" : "take control";
    status(c === null ? "nobody controls" : isMine() ? "you control" : `client ${c} controls`);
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

  on("hello", (m) => {
    $("robot").value = m.kind;
    // The quadruped's own controls: its top view and its CPG presets.
    for (const id of ["top-figure", "cpg"]) $(id).hidden = m.kind !== "quadruped";
    showControl();
    log(`connected as client ${m.client}: ${m.robot}, ${m.rate_hz} Hz, device ${m.device.name}`);
  });
  on("state", (m) => {
    showReadout(m);
    showControl();
    // A page loaded during or after a study sees it in the state.
    if (m.study && JSON.stringify(m.study) !== JSON.stringify(telerun.study)) showStudy(m.study);
  });
  on("control", showControl);
  on("lists", () => {
    showList("recordings");
    showList("trajectories");
  });
  on("optimizing", showStudy);
  on("optimized", (m) => {
    showStudy(m);
    log(`optimised ${m.trajectory} → ${m.best}`);
  });
  on("recording", (m) => log(m.active ? `recording ${m.file}` : `recorded ${m.file} (${m.rows} rows)`));
  on("fitted", (m) => {
    showList("trajectories");
    $("fit-summary").textContent =
      `${m.recording} → ${m.trajectory}\n` +
      `${m.channels.join(", ")}\n` +
      `ω0 ${m.omega0.toFixed(4)} rad/s (${(m.omega0 / 2 / Math.PI).toFixed(4)} Hz), ` +
      `phases ${m.phases.map((v) => v.toFixed(4)).join(", ")} s\n` +
      `window ${m.window[0].toFixed(2)}–${m.window[1].toFixed(2)} s, ${m.periods} periods\n` +
      `RMSE vs mean ${m.rmse_mean.map((v) => v.toFixed(4)).join(", ")} rad\n` +
      `RMSE vs recording ${m.rmse_raw.map((v) => v.toFixed(4)).join(", ")} rad`;
    log(`fitted ${m.recording}`);
  });
  on("replayed", (m) => {
    const r = m.metrics;
    $("replay-metrics").textContent =
      `${m.trajectory}\n` +
      `v ${r.v_m_s.toFixed(3)} m/s over ${r.distance_m.toFixed(2)} m in ${r.time_s.toFixed(2)} s\n` +
      `E ${r.energy_j.toFixed(2)} J, CoT ${r.cot.toFixed(3)}, CoT_v0 ${r.cot_v0.toFixed(3)} (v0 ${r.v0_m_s.toFixed(3)})\n` +
      `clearance ${(r.clearance_m * 100).toFixed(1)} cm, ${r.hops} steps or hops, ` +
      `step ${r.step_length_m.toFixed(3)} m, cadence ${r.cadence_per_min.toFixed(0)} /min, ` +
      `double support ${(r.double_support * 100).toFixed(0)} %, slip ${(r.slip_m * 100).toFixed(1)} cm`;
    log(`replayed ${m.trajectory}`);
  });
  on("reply", (m) => {
    if (m.re !== "take_control" && m.re !== "release_control") log(`${m.re}: ok`);
  });
  on("error", (m) => log(`${m.re ? m.re + ": " : ""}${m.message}`, true));

  return { status };
}
