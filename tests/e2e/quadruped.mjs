// End-to-end test of the page driving the quadruped (telerun serve --robot quadruped) in
// headless Chromium. Usage: node quadruped.mjs URL [SCREENSHOT.png]; tests/it/server.rs starts
// the server, runs this and checks the JSON it prints last (exit 1 on the first step that
// does not happen).
//
// Steps: load the page; the side view and the top view are drawn, the CPG presets offered;
// record; drag the one handle 3 cm forwards (three quarters of full speed) and hold it while
// the robot walks; stop; fit; replay (its ghost drawn); play the slow trot preset (its ghost).
import { args, drawnPixels, fail, open, run } from "./browser.mjs";

const [url, screenshot] = args("quadruped.mjs");

await run(async (browser, result) => {
  const { page, errors: pageErrors } = await open(browser, url, 1000);
  result.kind = await page.evaluate(() => window.telerun.hello.kind);
  result.legs = await page.evaluate(() => window.telerun.hello.legs);
  await page
    .waitForFunction(() => window.telerun.topFrames > 10, null, { timeout: 5000 })
    .catch(() => fail("top", "the top view is not drawn"));
  result.view_pixels = await drawnPixels(page, "view");
  result.top_pixels = await drawnPixels(page, "top");
  result.presets_shown = await page.isVisible("#cpg-preset");

  await page.click('button[data-action="record"]');
  await page
    .waitForFunction(() => window.telerun.state.recording.active, null, { timeout: 5000 })
    .catch(() => fail("record", "the recording did not start"));
  // A pointer displacement d in the view moves the hand by d / K_S: 3 cm of handle is K_S × 3 cm
  // in the view's metres, at the view's scale (CSS px per m).
  const [origin, perMetre, kS, x0] = await page.evaluate(() => {
    const t = window.telerun;
    const c = document.getElementById("view");
    const cssPerCanvas = c.getBoundingClientRect().width / c.width;
    return [t.view.toClient(t.state.devices[0].handle_w), t.view.scale() * cssPerCanvas, t.hello.mapping.k_s, t.state.base[0]];
  });
  await page.mouse.move(origin[0], origin[1]);
  await page.mouse.down();
  for (let k = 1; k <= 10; k++) {
    await page.mouse.move(origin[0] + (perMetre * kS[0] * 0.03 * k) / 10, origin[1]);
  }
  await page.mouse.up();
  await page.waitForTimeout(8000);
  result.handle_target_x = await page.evaluate(() => window.telerun.state.devices[0].target[0]);
  result.walked_m = (await page.evaluate(() => window.telerun.state.base[0])) - x0;
  if (result.walked_m < 0.1) fail("walk", `the quadruped moved ${result.walked_m} m`);

  await page.click('button[data-action="stop"]');
  await page
    .waitForFunction(() => !window.telerun.state.recording.active && window.telerun.lists.recordings.length > 0, null, { timeout: 5000 })
    .catch(() => fail("stop", "no recording in the list"));
  await page.click('button[data-action="fit"]');
  await page
    .waitForFunction(() => document.getElementById("fit-summary").textContent.includes("ω0"), null, { timeout: 30000 })
    .catch(async () => fail("fit", await page.evaluate(() => document.getElementById("log").textContent)));
  result.fitted = await page.evaluate(() => window.telerun.fitted);

  const replayed = async (step) => {
    await page
      .waitForFunction(() => document.getElementById("replay-metrics").textContent.includes("CoT") && window.telerun.replayed, null, { timeout: 60000 })
      .catch(async () => fail(step, await page.evaluate(() => document.getElementById("log").textContent)));
    const before = await page.evaluate(() => window.telerun.ghostFrames);
    await page
      .waitForFunction((n) => window.telerun.ghostFrames > n + 10, before, { timeout: 5000 })
      .catch(() => fail(`${step} ghost`, "the ghost is not drawn"));
    return page.evaluate(() => {
      const r = window.telerun.replayed;
      return { trajectory: r.trajectory, v_m_s: r.metrics.v_m_s, frames: r.ghost.frames.length };
    });
  };
  await page.click('button[data-action="replay"]');
  result.replay = await replayed("replay");
  await page.evaluate(() => { window.telerun.replayed = null; document.getElementById("replay-metrics").textContent = "–"; });
  await page.selectOption("#cpg-preset", "trot-slow");
  await page.click('button[data-action="play-cpg"]');
  result.preset = await replayed("preset");

  if (screenshot) await page.screenshot({ path: screenshot });
  result.page_errors = pageErrors;
});
