// What the browser tests share: headless Chromium as this machine runs it (playwright-core),
// and the failure that names the step.
import { chromium } from "playwright-core";

// Headless Chromium (TELERUN_CHROMIUM, else /usr/bin/chromium).
export function launch() {
  return chromium.launch({
    executablePath: process.env.TELERUN_CHROMIUM || "/usr/bin/chromium",
    headless: true,
    // This machine's network is closed: without these Chromium keeps trying to reach Google.
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
}

// Ends the test at `step`, saying why (exit 1).
export function fail(step, detail) {
  console.error(`e2e: ${step}: ${detail}`);
  process.exitCode = 1;
  throw new Error(step);
}

// The number of pixels of canvas `id` that are not the white background.
export function drawnPixels(page, id) {
  return page.evaluate((id) => {
    const c = document.getElementById(id);
    const data = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let drawn = 0;
    for (let i = 0; i < data.length; i += 4) if (data[i] < 240 || data[i + 1] < 240 || data[i + 2] < 240) drawn++;
    return drawn;
  }, id);
}
