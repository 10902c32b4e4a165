// What the operator does: drag on the view to move a virtual device's hand, and the buttons.
//
// A drag sends the pointer's displacement in the view, in W's metres, since the last pointer
// event (`drag` in telerun.ws/1); the server moves the hand by it over K_S and stops it at the
// device's workspace, as a handle's stops would. Relative and in screen space, like a real
// device on a desk: neither the robot nor the view following it moves the hand.
//
// Importing this does nothing: `mount` adds the listeners.

// Listens to `document`'s view canvas, buttons and robot choice, and sends through `protocol`;
// `view` (view.js's handle) maps the pointer to W.
export function mount(document, protocol, view) {
  const { telerun, isMine } = protocol;
  const { canvasPoint, ready, scale, toWorld } = view;
  const canvas = document.getElementById("view");
  let drag = null; // {device, last: canvas point}

  canvas.addEventListener("pointerdown", (event) => {
    if (!ready()) return;
    if (!isMine()) telerun.send({ type: "take_control" });
    const point = canvasPoint(event);
    const p = toWorld(...point);
    // The nearest handle (the biped has two).
    let best = 0, bestDistance = Infinity;
    telerun.state.devices.forEach((d, i) => {
      const distance = Math.hypot(d.handle_w[0] - p[0], d.handle_w[1] - p[1]);
      if (distance < bestDistance) { best = i; bestDistance = distance; }
    });
    drag = { device: best, last: point };
    canvas.setPointerCapture(event.pointerId);
  });

  canvas.addEventListener("pointermove", (event) => {
    if (!drag) return;
    const point = canvasPoint(event), s = scale();
    const delta = [(point[0] - drag.last[0]) / s, -(point[1] - drag.last[1]) / s];
    drag.last = point;
    telerun.send({ type: "drag", device: drag.device, delta });
  });

  for (const end of ["pointerup", "pointercancel"]) {
    canvas.addEventListener(end, () => { drag = null; });
  }

  // The Θ changes typed as NAME=VALUE pairs (A1…An, d1…dn, omega, phi2…phin: any trajectory's
  // names; the server names the ones it does not know).
  function theta() {
    const out = {};
    for (const pair of document.querySelector('#theta input[name="theta"]').value.split(",")) {
      const [name, value] = pair.split("=").map((s) => s.trim());
      if (name && value !== undefined && value !== "" && Number.isFinite(Number(value))) out[name] = Number(value);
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
    "play-cpg": () => telerun.send({ type: "replay", trajectory: `cpg:${document.getElementById("cpg-preset").value}` }),
  };

  for (const button of document.querySelectorAll("button[data-action]")) {
    button.addEventListener("click", () => actions[button.dataset.action]());
  }
  const robot = document.getElementById("robot");
  robot.addEventListener("change", () => telerun.send({ type: "switch_robot", robot: robot.value }));
}
