// telerun's page: a virtual haptic device (drag on the view), the robot live, and the controls.
// ES modules, no build step: protocol.js (the connection and the page's state), view.js (the
// canvas), panels.js (the text beside it), input.js (pointer and buttons). `window.telerun`
// exposes the state, and `window.telerun.view` the view's W → page mapping, for tests and the
// browser console.

import { telerun, connect } from "./protocol.js";
import { start, toClient, scale } from "./view.js";
import { status } from "./panels.js";
import "./input.js";

telerun.view = { toClient, scale };
window.telerun = telerun;
connect(status);
start();
