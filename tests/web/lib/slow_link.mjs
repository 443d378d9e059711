// Measurements of the participant page on a (throttled) connection, with
// real input, shared by tests/web/slownet.test.mjs and bench/live's slow
// link benchmark:
//   - delivered frame rate while the head turns all the time (the server
//     renders only when the scene changes): a head step every 40 ms,
//     alternating left and right;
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

// Frames per second the page decoded while the head turned for `seconds`:
// ArrowLeft / ArrowRight (one head step each, alternating) every `everyMs`,
// so the scene changes more often than any frame rate the test expects.
export async function measureMotionFps(page, seconds = 6, everyMs = 40) {
  await page.focus('#camera');
  const f0 = await gl(page, 'g.stats.cameraFrames');
  const t0 = Date.now();
  let left = true;
  while (Date.now() - t0 < seconds * 1000) {
    await page.keyboard.press(left ? 'ArrowLeft' : 'ArrowRight');
    left = !left;
    await sleep(everyMs);
  }
  const frames = (await gl(page, 'g.stats.cameraFrames')) - f0;
  return { frames, fps: frames / ((Date.now() - t0) / 1000) };
}

// Waits until neither a camera frame nor an object-cloud frame arrived for
// quietMs (the scene is at rest and its segmentation was delivered: a cloud
// frame on the link would delay the next camera frame by its whole size).
export async function waitStill(page, quietMs = 900, timeoutMs = 20000) {
  let last = null;
  let since = Date.now();
  await until('a still scene', async () => {
    const now = await gl(page, '[g.stats.cameraFrames, g.stats.cloudFrames].join()');
    if (now !== last) {
      last = now;
      since = Date.now();
    }
    return Date.now() - since > quietMs;
  }, timeoutMs, 50);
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
