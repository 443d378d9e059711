// Slow-link benchmark (prints figures; never pass/fail): one participant in
// headless Chromium on the real participant page, connected to a real
// `grasplab serve` through a throttling TCP proxy on loopback
// (tests/web/lib/throttle_proxy.mjs: byte rate each way, added round trip,
// 64 KiB bottleneck queue), at 1, 2, 5 and 20 Mbit/s down (half that up,
// 100 ms round trip). For each rate it prints the frames per second the page
// decoded while the arm moved, the bitrate the link carried, the server's
// `stream` figures (delivered fps, kbit/s, its bottleneck-rate estimate,
// JPEG quality, frame-rate target, grade), the points of the newest object
// clouds the page got (thinned on slow links) and the command -> frame latency (keydown of a head step -> its
// first decoded frame, from a still scene; median and max of 7).
//
//   deploy/build-web.sh
//   GRASPLAB_BIN=build/server/grasplab node bench/live/bench_slow_link.mjs [--rates 1,2,5,20] [--rtt 100] [--no-adapt]
import { startServer, launchBrowser, Api, sleep } from '../../tests/web/lib/harness.mjs';
import * as P from '../../tests/web/lib/participant_steps.mjs';
import { startThrottleProxy } from '../../tests/web/lib/throttle_proxy.mjs';
import { measureMotionFps, measureLatencies, median } from '../../tests/web/lib/slow_link.mjs';

const args = process.argv.slice(2);
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
};
const rates = opt('--rates', '1,2,5,20').split(',').map(Number);
const rttMs = Number(opt('--rtt', '100'));
const adapt = !args.includes('--no-adapt');
const MBIT = 1e6 / 8;

const server = await startServer(adapt ? [] : ['--no-stream-adapt']);
const browser = await launchBrowser();
try {
  const api = new Api(server.base);
  await api.login();
  await api.post('/api/environments', { name: 'bench-lab', seed: 5 });
  const { study } = await api.post('/api/studies', { name: 'Slow link bench', session_length_s: 900, anonymous_allowed: true, repeatable: false, status: 'active' });
  const links = (await api.post(`/api/studies/${study.id}/links`, { count: rates.length })).links.map((l) => l.path);
  console.log(`slow link benchmark: one participant through a throttling proxy, ${rttMs} ms round trip, up = down/2, adaptation ${adapt ? 'on' : 'off'}`);
  console.log('down Mbit/s | page fps (head turning) | link Mbit/s | server fps | server kbit/s | est. link kbit/s | quality | target fps | grade | cloud points | cmd->frame median / max ms');
  for (const [i, rate] of rates.entries()) {
    const proxy = await startThrottleProxy({ targetPort: server.port, downBps: rate * MBIT, upBps: (rate / 2) * MBIT, rttMs });
    const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    const page = await context.newPage();
    try {
      await page.goto(proxy.base + links[i]);
      await P.readAndCloseInstructions(page, null, 60000);
      await P.waitForLive(page);
      await measureMotionFps(page, 6); // the adaptation settles
      const b0 = proxy.stats.downBytes;
      const t0 = Date.now();
      const motion = await measureMotionFps(page, 8);
      const linkMbit = ((proxy.stats.downBytes - b0) * 8) / 1e6 / ((Date.now() - t0) / 1000);
      const s = (await P.gl(page, 'g.stats.stream')) || {};
      const lat = await measureLatencies(page, 7);
      const points = await P.gl(page, 'g.stats.cloudPoints');
      console.log(
        `${String(rate).padStart(10)} | ${motion.fps.toFixed(1).padStart(22)} | ${linkMbit.toFixed(2).padStart(11)} | ${String(s.fps ?? '-').padStart(10)} | ${String(s.kbps ?? '-').padStart(13)} | ${String(s.link_kbps ?? '-').padStart(16)} | ${String(s.quality ?? '-').padStart(7)} | ${String(s.target_fps ?? '-').padStart(10)} | ${String(s.grade ?? '-').padStart(5)} | ${String(points).padStart(12)} | ${median(lat).toFixed(0)} / ${Math.max(...lat).toFixed(0)}`,
      );
      const sid = await P.gl(page, 'g.state.sessionId');
      if (sid) await api.post(`/api/sessions/${sid}/end`, {});
      await sleep(500);
    } catch (e) {
      console.log(`${String(rate).padStart(11)} | failed: ${e.message}`);
    } finally {
      await context.close();
      await proxy.close();
    }
  }
} finally {
  await browser.close();
  await server.stop();
}
