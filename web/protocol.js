// The connection to telerun serve (protocol telerun.ws/1, in web/README.md): the page's state
// as the server last described it, and the one way to send a request. Other modules register
// what to do with each message type through `on`.
//
// Importing this does nothing: `mount(window)` makes the state, and its `connect` opens the
// socket, so that the state starts fresh per mount and node's tests can pass a stand-in window.

// The WebSocket URL of the page at `location`: its own server (wss under https), with its query
// string, the token, passed on.
export function socketUrl(location) {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${location.host}/ws${location.search}`;
}

// The page's state and connection; `window` gives `location`, `WebSocket` and `setTimeout`.
export function mount(window) {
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
    ghostFrames: 0,   // frames drawn with the replayed robot's ghost
    topFrames: 0,     // frames drawn with the quadruped's top view
    socket: null,
    send(message) {
      if (telerun.socket && telerun.socket.readyState === window.WebSocket.OPEN) {
        telerun.socket.send(JSON.stringify(message));
      }
    },
  };

  const handlers = new Map(); // message type → functions of the message

  // Calls `handler(message)` for every message of `type`, after the state above is updated.
  function on(type, handler) {
    if (!handlers.has(type)) handlers.set(type, []);
    handlers.get(type).push(handler);
  }

  function isMine() {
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

  // Connects, telling `onStatus` how the connection goes, and reconnects a second after it drops.
  function connect(onStatus) {
    const socket = new window.WebSocket(socketUrl(window.location));
    telerun.socket = socket;
    socket.onopen = () => onStatus("connected");
    socket.onclose = () => {
      onStatus("disconnected — retrying");
      window.setTimeout(() => connect(onStatus), 1000);
    };
    socket.onmessage = (event) => receive(JSON.parse(event.data));
  }

  return { telerun, on, isMine, connect };
}
