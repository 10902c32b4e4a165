// End-to-end test of telerun serve's page in headless Chromium, driven by playwright-core.
// Usage: node e2e.mjs URL [SCREENSHOT.png]. tests/it/server.rs starts the server, runs this and
// checks the JSON it prints last; it fails (exit 1) on the first step that does not happen.
//
// Steps: load the page; check the canvas is drawn; click record; drag the device handle back
// and forth at 2 Hz for 8 s and watch the foot move in the state messages; stop; fit; replay; read
// the fit summary and the replay metrics off the page.
import { args, drawnPixels, fail, open, run } from "./browser.mjs";

const [url, screenshot] = args("e2e.mjs");

await run(async (browser, result) => {
  const { page, errors: pageErrors } = await open(browser, url, 900);

  // The canvas is drawn: count pixels that are not the white background.
  await page.waitForTimeout(300);
  result.canvas_pixels = await drawnPixels(page, "view");
  if (result.canvas_pixels < 1000) fail("canvas", `only ${result.canvas_pixels} pixels drawn`);
  // Frames drawn per second (requestAnimationFrame: the display's rate in a real browser).
  const framesBefore = await page.evaluate(() => window.telerun.frames);
  await page.waitForTimeout(2000);
  result.frames_per_s = ((await page.evaluate(() => window.telerun.frames)) - framesBefore) / 2;

  await page.click('button[data-action="record"]');
  await page
    .waitForFunction(() => window.telerun.state.recording.active, null, { timeout: 5000 })
    .catch(() => fail("record", "the recording did not start"));

  // The page draws in W and the server maps: a pointer displacement d in the view moves the
  // hand by d / K_S in Ω. So a hand path (x, z) in Ω, from where the hand is, is the pointer
  // path K_S (x, z) in the view's metres from the handle, at the view's scale (CSS px per m).
  const [origin, perMetre, kS] = await page.evaluate(() => {
    const t = window.telerun;
    const c = document.getElementById("view");
    const cssPerCanvas = c.getBoundingClientRect().width / c.width;
    return [t.view.toClient(t.state.devices[0].handle_w), t.view.scale() * cssPerCanvas, t.hello.mapping.k_s];
  });
  const footInBase = () =>
    page.evaluate(() => window.telerun.state.feet[0][0] - window.telerun.state.base[0]);
  const toPage = (x, z) => [origin[0] + perMetre * kS[0] * x, origin[1] - perMetre * kS[1] * z];
  await page.mouse.move(origin[0], origin[1]);
  await page.mouse.down();
  let lo = Infinity, hi = -Infinity, steps = 0;
  const t0 = Date.now();
  while (Date.now() - t0 < 8000) {
    const phase = 2 * Math.PI * 2.0 * ((Date.now() - t0) / 1000);
    const [x, y] = toPage(0.04 * Math.sin(phase), -0.01 + 0.03 * Math.sin(phase));
    await page.mouse.move(x, y);
    if (++steps % 10 === 0) {
      const foot = await footInBase();
      lo = Math.min(lo, foot);
      hi = Math.max(hi, foot);
    }
  }
  result.drag_steps_per_s = steps / 8;
  await page.mouse.up();
  result.foot_range_m = hi - lo;
  result.controller_is_page = await page.evaluate(() => window.telerun.controller === window.telerun.hello.client);
  if (result.foot_range_m < 0.02) fail("drag", `the foot moved only ${result.foot_range_m} m`);

  await page.click('button[data-action="stop"]');
  await page
    .waitForFunction(() => !window.telerun.state.recording.active && window.telerun.lists.recordings.length > 0, null, { timeout: 5000 })
    .catch(() => fail("stop", "no recording in the list"));
  result.recording = await page.evaluate(() => window.telerun.lists.recordings.at(-1));

  await page.click('button[data-action="fit"]');
  await page
    .waitForFunction(() => document.getElementById("fit-summary").textContent.includes("ω0"), null, { timeout: 30000 })
    .catch(async () => fail("fit", await page.evaluate(() => document.getElementById("log").textContent)));
  result.fit_summary = await page.textContent("#fit-summary");
  result.fitted = await page.evaluate(() => window.telerun.fitted);

  await page.click('button[data-action="replay"]');
  await page
    .waitForFunction(() => document.getElementById("replay-metrics").textContent.includes("CoT"), null, { timeout: 60000 })
    .catch(async () => fail("replay", await page.evaluate(() => document.getElementById("log").textContent)));
  result.replay_metrics = await page.textContent("#replay-metrics");
  // The ghost's frames summed up (all of them would overflow the pipe the test reads).
  result.replayed = await page.evaluate(() => {
    const r = window.telerun.replayed;
    const strips = [...new Set(r.ghost.frames.map((f) => f.length))];
    return { ...r, ghost: { dt_s: r.ghost.dt_s, frames: r.ghost.frames.length, strips } };
  });
  // The replayed robot walks beside the live one as a ghost.
  await page
    .waitForFunction(() => window.telerun.ghostFrames > 10, null, { timeout: 5000 })
    .catch(() => fail("ghost", "the replay's ghost is not drawn"));
  result.ghost_frames_drawn = await page.evaluate(() => window.telerun.ghostFrames);
  result.trajectories = await page.evaluate(() => window.telerun.lists.trajectories);

  if (screenshot) await page.screenshot({ path: screenshot });

  // Optimise the fitted gait (a study of 50 trials), reload the page while it runs: the new page
  // shows the same study, and its result when it ends.
  await page.click('button[data-action="optimize"]');
  await page
    .waitForFunction(() => window.telerun.study && window.telerun.study.trial >= 1, null, { timeout: 60000 })
    .catch(async () => fail("optimize", await page.evaluate(() => document.getElementById("log").textContent)));
  await page.reload();
  await page
    .waitForFunction(() => window.telerun.study !== null, null, { timeout: 15000 })
    .catch(() => fail("reload", "the reloaded page does not show the study"));
  result.study_after_reload = await page.textContent("#study");
  await page
    .waitForFunction(() => window.telerun.study && window.telerun.study.done, null, { timeout: 150000 })
    .catch(async () => fail("optimized", await page.evaluate(() => JSON.stringify([window.telerun.study, window.telerun.state && window.telerun.state.study, document.getElementById("log").textContent]))));
  result.study = await page.textContent("#study");
  result.optimized = await page.evaluate(() => window.telerun.study);
  result.seconds = (Date.now() - t0) / 1000;
  result.page_errors = pageErrors;
});
