// The connection to telerun serve (protocol telerun.ws/1, in web/README.md): the page's state
// as the server last described it, and the one way to send a request. Other modules register
// what to do with each message type through `on`.

export const telerun = {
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
  ghostFrames: 0,   // frames drawn with the replayed robot's ghost
  socket: null,
  send(message) {
    if (this.socket && this.socket.readyState === WebSocket.OPEN) {
      this.socket.send(JSON.stringify(message));
    }
  },
};

const handlers = new Map(); // message type → functions of the message

// Calls `handler(message)` for every message of `type`, after the state above is updated.
export function on(type, handler) {
  if (!handlers.has(type)) handlers.set(type, []);
  handlers.get(type).push(handler);
}

export function isMine() {
  return telerun.hello !== null && telerun.controller === telerun.hello.client;
}

function receive(m) {
  switch (m.type) {
    case "hello":
      telerun.hello = m;
      telerun.controller = m.controller;
      break;
    case "state":
      telerun.state = m;
      telerun.states += 1;
      telerun.controller = m.controller;
      break;
    case "control":
      telerun.controller = m.controller;
      break;
    case "lists":
      telerun.lists = m;
      break;
    case "fitted":
      telerun.fitted = m;
      telerun.selected.trajectories = m.trajectory;
      break;
    case "replayed":
      telerun.replayed = m;
      break;
    case "optimizing":
    case "optimized":
      telerun.study = m;
      break;
  }
  for (const handler of handlers.get(m.type) ?? []) handler(m);
}

// Connects to the page's own server (passing its query string, the token, on) and reconnects
// a second after the connection drops.
export function connect(onStatus) {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws${location.search}`);
  telerun.socket = socket;
  socket.onopen = () => onStatus("connected");
  socket.onclose = () => {
    onStatus("disconnected — retrying");
    setTimeout(() => connect(onStatus), 1000);
  };
  socket.onmessage = (event) => receive(JSON.parse(event.data));
}
