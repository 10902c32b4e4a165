// telerun's page: a virtual haptic device (drag on the view), the robot live, and the controls.
// ES modules, no build step: protocol.js (the connection and the page's state), view.js (the
// canvas), panels.js (the text beside it), input.js (pointer and buttons). `window.telerun`
// exposes the state, and `window.telerun.view` the view's W → page mapping, for tests and the
// browser console.
//
// The entry, and the only module that acts when loaded: the others export `mount`, called here
// in this order (the view's handlers before the panels', as the page always ran them).

import { mount as mountProtocol } from "./protocol.js";
import { mount as mountView } from "./view.js";
import { mount as mountPanels } from "./panels.js";
import { mount as mountInput } from "./input.js";

const protocol = mountProtocol(window);
const view = mountView(document, protocol);
const panels = mountPanels(document, protocol);
mountInput(document, protocol, view);

protocol.telerun.view = { toClient: view.toClient, scale: view.scale };
window.telerun = protocol.telerun;
protocol.connect(panels.status);
view.start();
