// Unit tests of web/protocol.js under node's own runner (`node --test web/tests/`), no browser:
// a stand-in window gives the location, a recording WebSocket and a timer queue. The expected
// values come from web/README.md's telerun.ws/1: the socket at /ws with the page's query
// string, one JSON object with a "type" per text frame, the fields each message carries.

import { test } from "node:test";
import assert from "node:assert/strict";
import { mount, socketUrl } from "../protocol.js";

// A window whose WebSocket records what the page does with each socket, and whose setTimeout
// queues the callback until the test runs it.
function fakeWindow(location = { protocol: "http:", host: "127.0.0.1:8080", search: "" }) {
  const sockets = [];
  const timers = [];
  class WebSocket {
    static CONNECTING = 0;
    static OPEN = 1;
    static CLOSING = 2;
    static CLOSED = 3;
    constructor(url) {
      this.url = url;
      this.readyState = WebSocket.CONNECTING;
      this.sent = [];
      sockets.push(this);
    }
    send(text) {
      this.sent.push(text);
    }
  }
  const window = { location, WebSocket, setTimeout: (fn, ms) => timers.push({ fn, ms }) };
  return { window, sockets, timers };
}

function open(socket) {
  socket.readyState = 1;
  socket.onopen();
}

function deliver(socket, message) {
  socket.onmessage({ data: JSON.stringify(message) });
}

// A connected page: its protocol handle, the open socket and the statuses it reported.
function connected(location) {
  const fake = fakeWindow(location);
  const protocol = mount(fake.window);
  const statuses = [];
  protocol.connect((text) => statuses.push(text));
  open(fake.sockets[0]);
  return { ...fake, protocol, socket: fake.sockets[0], statuses };
}

// Everything but `send` and `socket`, as plain data, to compare states.
function snapshot(telerun) {
  const { send, socket, ...data } = telerun;
  return structuredClone(data);
}

const HELLO = {
  type: "hello",
  protocol: "telerun.ws/1",
  client: 3,
  robot: "hopper",
  kind: "hopper",
  rate_hz: 1000,
  legs: 1,
  mapping: { k_s: [2, 2], x0: [0, -0.25], r_min: 0.12, r_max: 0.32 },
  device: { name: "virtual", workspace_min: [-0.1, -0.1, -0.1], workspace_max: [0.1, 0.1, 0.1], rated_force_n: 5 },
  controller: null,
};

function state(t, controller) {
  return {
    type: "state",
    t,
    tick_ns: 123456789,
    base: [0.5, 0.3, 0],
    feet: [[0.52, 0]],
    contacts: [true],
    devices: [{
      pos: [0, 0, -0.05], force: [0.1, 0, 0.2], target: [0, 0, -0.05], live: true,
      foot_target: [0.52, 0.01], handle_w: [0.5, 0.15], target_w: [0.5, 0.15], force_w: [0.1, 0.2],
    }],
    strips: [[[0.4, 0.3], [0.6, 0.3]], [[0.5, 0.3], [0.52, 0]]],
    q_da: [0.1, -0.2], q_a: [0.1, -0.2], tau_j: [0.5, -0.4],
    v: 0.2,
    cot: null,
    recording: { active: false, file: null, rows: 0 },
    loop: { ticks: 10, overruns: 0, stale: 0, rejected: 0, dropped: 0, period_us: 1000, compute_us: 40, error: null },
    controller,
    busy: null,
    study: null,
  };
}

test("socketUrl is /ws on the page's own host, ws under http", () => {
  assert.equal(socketUrl({ protocol: "http:", host: "127.0.0.1:8080", search: "" }), "ws://127.0.0.1:8080/ws");
});

test("socketUrl is wss under https and passes the query string (the token) on", () => {
  assert.equal(
    socketUrl({ protocol: "https:", host: "robot.example:8443", search: "?token=s3cret" }),
    "wss://robot.example:8443/ws?token=s3cret",
  );
});

test("mount touches nothing of the window and starts from an empty state", () => {
  const untouchable = new Proxy({}, { get: (_, key) => assert.fail(`mount read window.${String(key)}`) });
  const { telerun, on, isMine, connect } = mount(untouchable);
  assert.deepEqual(snapshot(telerun), {
    hello: null,
    state: null,
    states: 0,
    controller: null,
    lists: { recordings: [], trajectories: [] },
    selected: { recordings: null, trajectories: null },
    fitted: null,
    replayed: null,
    study: null,
    frames: 0,
    ghostFrames: 0,
    topFrames: 0,
  });
  assert.equal(telerun.socket, null);
  assert.equal(isMine(), false);
  assert.equal(typeof on, "function");
  assert.equal(typeof connect, "function");
  // Nothing to send on: dropped without touching the window.
  telerun.send({ type: "reset" });
});

test("connect opens one socket at socketUrl and reports when it opens", () => {
  const { window, sockets } = fakeWindow({ protocol: "http:", host: "localhost:7000", search: "?token=abc" });
  const { telerun, connect } = mount(window);
  assert.equal(sockets.length, 0);
  const statuses = [];
  connect((text) => statuses.push(text));
  assert.equal(sockets.length, 1);
  assert.equal(sockets[0].url, "ws://localhost:7000/ws?token=abc");
  assert.equal(telerun.socket, sockets[0]);
  assert.deepEqual(statuses, []);
  open(sockets[0]);
  assert.deepEqual(statuses, ["connected"]);
});

test("send writes each request as one JSON text frame, only while the socket is open", () => {
  const { window, sockets } = fakeWindow();
  const { telerun, connect } = mount(window);
  connect(() => {});
  telerun.send({ type: "take_control" });
  assert.deepEqual(sockets[0].sent, [], "sent while connecting");
  open(sockets[0]);
  telerun.send({ type: "take_control" });
  telerun.send({ type: "drag", device: 0, delta: [0.01, -0.02] });
  telerun.send({ type: "switch_robot", robot: "biped" });
  telerun.send({ type: "replay", trajectory: "a.json", theta: { A1: 1.1, omega: 12 } });
  assert.deepEqual(sockets[0].sent, [
    '{"type":"take_control"}',
    '{"type":"drag","device":0,"delta":[0.01,-0.02]}',
    '{"type":"switch_robot","robot":"biped"}',
    '{"type":"replay","trajectory":"a.json","theta":{"A1":1.1,"omega":12}}',
  ]);
  sockets[0].readyState = 3;
  telerun.send({ type: "reset" });
  assert.equal(sockets[0].sent.length, 4, "sent on a closed socket");
});

test("send leaves an undefined field out: fit and replay without a file mean the newest", () => {
  const { protocol, socket } = connected();
  protocol.telerun.send({ type: "fit", recording: undefined });
  protocol.telerun.send({ type: "optimize", trajectory: undefined });
  assert.deepEqual(socket.sent, ['{"type":"fit"}', '{"type":"optimize"}']);
});

test("hello is kept whole and sets the controller", () => {
  const { protocol, socket } = connected();
  deliver(socket, { ...HELLO, controller: 7 });
  assert.deepEqual(protocol.telerun.hello, { ...HELLO, controller: 7 });
  assert.equal(protocol.telerun.hello.protocol, "telerun.ws/1");
  assert.equal(protocol.telerun.controller, 7);
  assert.equal(protocol.isMine(), false);
  assert.equal(protocol.telerun.states, 0);
});

test("state is kept as the newest, counted, and carries the controller", () => {
  const { protocol, socket } = connected();
  deliver(socket, HELLO);
  deliver(socket, state(0.1, null));
  deliver(socket, state(0.2, 3));
  assert.equal(protocol.telerun.states, 2);
  assert.deepEqual(protocol.telerun.state, state(0.2, 3));
  assert.equal(protocol.telerun.controller, 3);
  assert.equal(protocol.isMine(), true);
});

test("control changes who controls, and isMine compares it with hello's client", () => {
  const { protocol, socket } = connected();
  deliver(socket, { type: "control", controller: 3 });
  assert.equal(protocol.telerun.controller, 3);
  assert.equal(protocol.isMine(), false, "mine before any hello");
  deliver(socket, HELLO);
  assert.equal(protocol.telerun.controller, null);
  deliver(socket, { type: "control", controller: 3 });
  assert.equal(protocol.isMine(), true);
  deliver(socket, { type: "control", controller: 4 });
  assert.equal(protocol.isMine(), false);
  deliver(socket, { type: "control", controller: null });
  assert.equal(protocol.telerun.controller, null);
  assert.equal(protocol.isMine(), false);
});

test("lists replaces the recordings and trajectories", () => {
  const { protocol, socket } = connected();
  deliver(socket, { type: "lists", recordings: ["a.csv", "b.csv"], trajectories: ["a.json"] });
  assert.deepEqual(protocol.telerun.lists.recordings, ["a.csv", "b.csv"]);
  assert.deepEqual(protocol.telerun.lists.trajectories, ["a.json"]);
  deliver(socket, { type: "lists", recordings: [], trajectories: [] });
  assert.deepEqual(protocol.telerun.lists.recordings, []);
});

test("fitted is kept and its trajectory becomes the chosen one for replay", () => {
  const { protocol, socket } = connected();
  const fitted = {
    type: "fitted", recording: "r.csv", trajectory: "r.json", omega0: 12.5, phases: [0, 0.01],
    channels: ["q1", "q2"], window: [1, 7], periods: 12, rmse_mean: [0.01, 0.02], rmse_raw: [0.03, 0.04],
  };
  deliver(socket, fitted);
  assert.deepEqual(protocol.telerun.fitted, fitted);
  assert.deepEqual(protocol.telerun.selected, { recordings: null, trajectories: "r.json" });
});

test("replayed is kept; optimizing and optimized are the study, newest first", () => {
  const { protocol, socket } = connected();
  const replayed = { type: "replayed", trajectory: "r.json", metrics: { v_m_s: 0.3, cot: 1.2 }, ghost: { dt_s: 0.02, frames: [] } };
  deliver(socket, replayed);
  assert.deepEqual(protocol.telerun.replayed, replayed);
  const trial = { type: "optimizing", trajectory: "r.json", trial: 1, total: 50, cost: 2.1, best_cost: 2.1, done: false };
  deliver(socket, trial);
  assert.deepEqual(protocol.telerun.study, trial);
  const done = { type: "optimized", trajectory: "r.json", best: "r-best.json", report: { trials: 50 }, done: true };
  deliver(socket, done);
  assert.deepEqual(protocol.telerun.study, done);
});

test("reply, error, recording and unknown types change no state but reach their handlers", () => {
  const { protocol, socket } = connected();
  deliver(socket, HELLO);
  const before = snapshot(protocol.telerun);
  const seen = [];
  for (const type of ["reply", "error", "recording", "surprise"]) protocol.on(type, (m) => seen.push(m));
  const messages = [
    { type: "reply", re: "record" },
    { type: "error", re: "fit", message: "no recording" },
    { type: "recording", active: true, file: "x.csv", rows: 0 },
    { type: "surprise", controller: 9 },
  ];
  for (const m of messages) deliver(socket, m);
  assert.deepEqual(seen, messages);
  assert.deepEqual(snapshot(protocol.telerun), before);
});

test("handlers run in registration order, once per message of their type, after the state", () => {
  const { protocol, socket } = connected();
  const calls = [];
  protocol.on("state", (m) => calls.push(["first", m.t, protocol.telerun.states, protocol.telerun.state.t]));
  protocol.on("state", (m) => calls.push(["second", m.t]));
  protocol.on("hello", (m) => calls.push(["hello", protocol.telerun.hello.client, m.client]));
  deliver(socket, HELLO);
  deliver(socket, state(0.5, null));
  deliver(socket, { type: "control", controller: 3 });
  assert.deepEqual(calls, [["hello", 3, 3], ["first", 0.5, 1, 0.5], ["second", 0.5]]);
});

test("a frame that is not JSON throws before it changes anything", () => {
  const { protocol, socket } = connected();
  deliver(socket, HELLO);
  const before = snapshot(protocol.telerun);
  let called = false;
  protocol.on("state", () => { called = true; });
  assert.throws(() => socket.onmessage({ data: '{"type":"state",' }), SyntaxError);
  assert.deepEqual(snapshot(protocol.telerun), before);
  assert.equal(called, false);
});

test("a dropped connection is reported and retried after a second, on the same URL and state", () => {
  const { protocol, socket, sockets, timers, statuses } = connected({ protocol: "http:", host: "h:1", search: "?token=t" });
  deliver(socket, HELLO);
  socket.readyState = 3;
  socket.onclose();
  assert.deepEqual(statuses, ["connected", "disconnected — retrying"]);
  assert.equal(sockets.length, 1, "reconnected before the timer");
  assert.deepEqual(timers.map((t) => t.ms), [1000]);
  timers.shift().fn();
  assert.equal(sockets.length, 2);
  assert.equal(sockets[1].url, "ws://h:1/ws?token=t");
  assert.equal(protocol.telerun.socket, sockets[1]);
  open(sockets[1]);
  assert.deepEqual(statuses, ["connected", "disconnected — retrying", "connected"]);
  deliver(sockets[1], state(1, null));
  assert.equal(protocol.telerun.states, 1);
  assert.equal(protocol.telerun.hello.client, 3, "the state before the drop is kept");
  protocol.telerun.send({ type: "reset" });
  assert.deepEqual(sockets[1].sent, ['{"type":"reset"}']);
  assert.deepEqual(socket.sent, []);
});

test("two mounts share no state and no handlers", () => {
  const a = connected();
  const b = connected();
  let bCalled = false;
  b.protocol.on("hello", () => { bCalled = true; });
  deliver(a.socket, HELLO);
  assert.equal(a.protocol.telerun.hello.client, 3);
  assert.equal(b.protocol.telerun.hello, null);
  assert.equal(bCalled, false);
});
