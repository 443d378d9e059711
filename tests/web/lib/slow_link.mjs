// Measurements of the participant page on a (throttled) connection, with
// real input, shared by tests/web/slownet.test.mjs and bench/live's slow
// link benchmark:
//   - delivered frame rate while the arm moves all the time (the server
//     renders only when the scene changes): Shift+PageUp / Shift+PageDown on
//     the 3D view, alternating, so the arm never comes to rest;
//   - command -> frame latency: from the keydown of a head step (ArrowLeft /
//     ArrowRight, the page sends `head` at once) to the first camera frame
//     decoded after it, starting from a still scene, so that frame is the
//     command's effect (nothing else changes the scene).
import { until, sleep } from './harness.mjs';
import { gl } from './participant_steps.mjs';

export async function installKeyProbe(page) {
  await page.evaluate(() => {
    if (window.__keyProbe) return;
    window.__keyProbe = true;
    window.addEventListener('keydown', () => (window.__keyAt = performance.now()), { capture: true });
  });
}

// Frames per second the page decoded while the arm moved for `seconds`.
export async function measureMotionFps(page, seconds = 6) {
  await page.focus('#scene');
  const f0 = await gl(page, 'g.stats.cameraFrames');
  const t0 = Date.now();
  let up = true;
  while (Date.now() - t0 < seconds * 1000) {
    await page.keyboard.press(up ? 'Shift+PageUp' : 'Shift+PageDown');
    up = !up;
    await sleep(350);
  }
  const frames = (await gl(page, 'g.stats.cameraFrames')) - f0;
  return { frames, fps: frames / ((Date.now() - t0) / 1000) };
}

// Waits until no camera frame arrived for quietMs (the scene is at rest).
export async function waitStill(page, quietMs = 900, timeoutMs = 20000) {
  await until('a still scene', () => gl(page, `performance.now() - g.stats.lastFrameAt > ${quietMs}`), timeoutMs, 100);
}

// Command -> frame latencies (ms) of `count` head steps from a still scene.
export async function measureLatencies(page, count = 5) {
  await installKeyProbe(page);
  const out = [];
  for (let i = 0; i < count; ++i) {
    await waitStill(page);
    await page.focus('#camera');
    const before = await gl(page, 'g.stats.cameraFrames');
    await page.keyboard.press(i % 2 ? 'ArrowRight' : 'ArrowLeft');
    const ms = await until('the frame of a head step', () =>
      gl(page, `g.stats.cameraFrames > ${before} && g.stats.lastFrameAt > window.__keyAt ? g.stats.lastFrameAt - window.__keyAt : 0`), 15000, 10);
    out.push(ms);
  }
  return out;
}

export const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? s[Math.floor((s.length - 1) / 2)] : NaN;
};
