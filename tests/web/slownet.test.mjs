// A participant on a slow connection (issue 19, "Slow connections"), in a
// real browser against a real `grasplab serve`:
//   0. the page unthrottled first: the frame rate, socket bitrate and
//      command -> frame latency this machine manages right now;
//   1. does Chromium's own network emulation (DevTools protocol,
//      Network.emulateNetworkConditions) throttle the WebSocket at the
//      emulated rate? At 0.1 Mbit/s the socket should receive about that
//      (bytes counted from Network.webSocketFrameReceived); the test logs
//      what it found. When it does not (Chromium 156 throttles WebSockets
//      to 40-60 % of the emulated rate), the connection is throttled at the
//      TCP level instead: a throttling proxy
//      (tests/web/lib/throttle_proxy.mjs) between browser and server.
//   2. At 2 Mbit/s down, 1 Mbit/s up, 100 ms round trip the participant
//      gets the object clouds of each rest (they share the acknowledgement
//      window and a quarter of the link, thinned to it) and still gets
//      >= 10 frames per second while the head turns and command -> frame
//      latency (keydown of a head step -> its first decoded frame, from a
//      still scene; median of 7) under 300 ms. On a machine so
//      loaded that the unthrottled page got fewer than 10 fps or took more
//      than 100 ms, the bounds follow that baseline: >= 70 % of its frame
//      rate, at most 200 ms above its latency. The page acknowledges frames,
//      the reported bitrate fits the link, quality went down when the
//      unthrottled stream needed more than 2.5 Mbit/s; the connection
//      indicator shows the delivered frame rate and a grade; the session
//      stays usable (a gripper command is acknowledged, the head turns).
//   3. The researcher's dashboard shows the session's delivered fps and
//      bitrate.
//   4. The researcher sets the study's stream limits on the study page (a
//      bad value is refused naming the member; tests/lab checks that they
//      bound the stream).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, until, sleep, Api } from './lib/harness.mjs';
import * as P from './lib/participant_steps.mjs';
import * as R from './lib/researcher_steps.mjs';
import { startThrottleProxy } from './lib/throttle_proxy.mjs';
import { measureMotionFps, measureLatencies, median } from './lib/slow_link.mjs';

const serveArgs = (process.env.GRASPLAB_SERVE_ARGS || '').split(' ').filter(Boolean);
const MBIT = 1e6 / 8; // bytes per second

let server;
let browser;
let api;
let studyId;
let links = [];

before(async () => {
  server = await startServer(serveArgs);
  browser = await launchBrowser();
  api = new Api(server.base);
  await api.login();
  await api.post('/api/environments', { name: 'slow-lab-1', seed: 11 });
  await api.post('/api/environments', { name: 'slow-lab-2', seed: 12 });
  const { study } = await api.post('/api/studies', { name: 'Slow links', session_length_s: 900, anonymous_allowed: true, repeatable: false, status: 'active' });
  studyId = study.id;
  links = (await api.post(`/api/studies/${studyId}/links`, { count: 2 })).links.map((l) => l.path);
});
after(async () => {
  await browser?.close();
  if (server && process.env.GRASPLAB_WEB_KEEP_LOG) console.log(server.log());
  await server?.stop();
});

// Bytes the page received over WebSocket frames while `fn` ran, per second
// (the DevTools protocol's own account of the socket).
async function wsBytesPerSecond(cdp, fn) {
  let bytes = 0;
  const onFrame = (e) => {
    const r = e.response;
    // binary payloads come base64-encoded (opcode 2)
    bytes += r.opcode === 2 ? Math.floor((r.payloadData.length * 3) / 4) : r.payloadData.length;
  };
  cdp.on('Network.webSocketFrameReceived', onFrame);
  const t0 = Date.now();
  await fn();
  cdp.off('Network.webSocketFrameReceived', onFrame);
  return bytes / ((Date.now() - t0) / 1000);
}

async function openParticipant(base, path) {
  const page = await P.openLink(browser, base + path);
  await P.readAndCloseInstructions(page);
  await P.waitForLive(page);
  return page;
}

test('Chromium network emulation on the socket, then a 2 Mbit/s, 100 ms connection keeps >= 10 fps and < 300 ms command -> frame', { timeout: 400000 }, async () => {
  // 0. the same page unthrottled, on this machine now: the frame rate and
  // latency the server manages without any link limit (a loaded machine
  // renders fewer frames; the assertions below allow for that, see there)
  const page1 = await openParticipant(server.base, links[0]);
  const cdp = await page1.context().newCDPSession(page1);
  await cdp.send('Network.enable');
  let baseFps = 0;
  const baseRate = await wsBytesPerSecond(cdp, async () => (baseFps = (await measureMotionFps(page1, 6)).fps));
  const baseLat = await measureLatencies(page1, 5);
  console.log(`# unthrottled: ${baseFps.toFixed(1)} fps, ${(baseRate / MBIT).toFixed(2)} Mbit/s on the socket, command -> frame median ${median(baseLat).toFixed(0)} ms`);

  // 1. does Chromium's emulation throttle WebSockets here? At 0.1 Mbit/s the
  // socket would receive at most that; unthrottled it receives what it did above
  await cdp.send('Network.emulateNetworkConditions', { offline: false, latency: 100, downloadThroughput: 0.1 * MBIT, uploadThroughput: 0.1 * MBIT });
  const emulated = await wsBytesPerSecond(cdp, () => measureMotionFps(page1, 6));
  // faithful: it delivers about the emulated rate (the stream, far above
  // 0.1 Mbit/s, fills it). Chromium 156 delivers 40-60 % of it to a
  // WebSocket (and 1.2 of an emulated 2 Mbit/s): a test at "2 Mbit/s"
  // through it would run at ~1.2.
  const cdpThrottles = emulated <= 0.15 * MBIT && emulated < 0.5 * baseRate;
  const cdpFaithful = cdpThrottles && emulated >= 0.085 * MBIT;
  console.log(`# Chromium ${(await browser.version())} emulation at 0.1 Mbit/s: the socket received ${(emulated / MBIT).toFixed(2)} Mbit/s -> ${cdpFaithful ? 'it throttles WebSockets at the emulated rate' : cdpThrottles ? 'it throttles WebSockets, but below the emulated rate; throttling at the TCP level (proxy) instead' : 'it does NOT throttle WebSockets; throttling at the TCP level (proxy) instead'}`);
  // that participant is done: end the session (its environment goes quiet,
  // the dashboard below shows only the throttled one's figures)
  const sid1 = await P.gl(page1, 'g.state.sessionId');
  await page1.close();
  if (sid1) await api.post(`/api/sessions/${sid1}/end`, {});

  // 2. the throttled participant: CDP when it is faithful, else the proxy
  let proxy = null;
  let page;
  if (cdpFaithful) {
    page = await openParticipant(server.base, links[1]);
    const c = await page.context().newCDPSession(page);
    await c.send('Network.enable');
    await c.send('Network.emulateNetworkConditions', { offline: false, latency: 100, downloadThroughput: 2 * MBIT, uploadThroughput: 1 * MBIT });
  } else {
    proxy = await startThrottleProxy({ targetPort: server.port, downBps: 2 * MBIT, upBps: 1 * MBIT, rttMs: 100 });
    page = await openParticipant(proxy.base, links[1]);
  }
  try {
    // let the adaptation settle on the link, then measure
    await measureMotionFps(page, 6);
    const before = proxy ? proxy.stats.downBytes : 0;
    const t0 = Date.now();
    const motion = await measureMotionFps(page, 8);
    const linkMbit = proxy ? ((proxy.stats.downBytes - before) * 8) / 1e6 / ((Date.now() - t0) / 1000) : NaN;
    const stream = await P.gl(page, 'g.stats.stream');
    const cloudsBefore = await P.gl(page, 'g.stats.cloudFrames');
    const lat = await measureLatencies(page, 7);
    // each rest between the steps brought its object clouds (inside the
    // same window, thinned to the link), and a still scene came every time
    const cloudsAfter = await P.gl(page, 'g.stats.cloudFrames');
    assert.ok(cloudsAfter > cloudsBefore, `object clouds still arrive on the slow link (${cloudsBefore} -> ${cloudsAfter})`);
    console.log(`# 2 Mbit/s, 100 ms: ${motion.fps.toFixed(1)} fps delivered (link ${linkMbit.toFixed(2)} Mbit/s); command -> frame median ${median(lat).toFixed(0)} ms, max ${Math.max(...lat).toFixed(0)} ms; server: ${JSON.stringify(stream)}`);
    await screenshot(page, 'slownet-participant');
    if (proxy) assert.ok(linkMbit <= 2.1, `the proxy throttles (${linkMbit} Mbit/s)`);
    // >= 10 fps; on a machine so loaded that even the unthrottled page got
    // fewer, no less than 70 % of what it got (the link must not cost more)
    const fpsNeeded = Math.min(10, 0.7 * baseFps);
    assert.ok(motion.fps >= fpsNeeded, `>= ${fpsNeeded.toFixed(1)} fps on 2 Mbit/s (got ${motion.fps.toFixed(1)}; unthrottled ${baseFps.toFixed(1)})`);
    // under 300 ms; on a loaded machine whose unthrottled latency is already
    // high, the link may add at most 200 ms to it
    const latBudget = Math.max(300, median(baseLat) + 200);
    assert.ok(median(lat) < latBudget, `command -> frame under ${latBudget.toFixed(0)} ms (median of ${lat.map((x) => x.toFixed(0)).join(', ')} ms; unthrottled ${median(baseLat).toFixed(0)})`);
    assert.ok(stream && stream.acks, `the page acknowledges frames (${JSON.stringify(stream)})`);
    assert.ok(stream.kbps > 0 && stream.kbps < 2100, `the reported bitrate fits the link (${stream.kbps} kbit/s)`);
    // when the unthrottled stream needed more than the link has, the
    // adaptation had to give quality up
    if (baseRate > 2.5 * MBIT) assert.ok(stream.quality < 75, `the server lowered the JPEG quality (${JSON.stringify(stream)})`);

    // the connection indicator: delivered fps and a grade
    const ind = await page.evaluate(() => {
      const b = document.getElementById('conn-quality');
      return { hidden: b.hidden, grade: b.dataset.grade, text: b.textContent, title: b.title };
    });
    assert.equal(ind.hidden, false);
    assert.match(ind.grade, /^(good|fair|poor)$/);
    assert.match(ind.text, /\d+ fps/);
    assert.match(ind.title, /frames\/s/);

    // still usable: a gripper command is acknowledged, the head still turns
    const acks = await P.gl(page, 'g.stats.messages.filter((t) => t === "ack").length');
    await page.click('button[data-arm="right"][data-action="close"]');
    await until('the gripper ack', async () => (await P.gl(page, 'g.stats.messages.filter((t) => t === "ack").length')) > acks, 10000);
    const more = await measureLatencies(page, 1);
    assert.ok(more[0] < 1000, `the head still turns promptly (${more[0]} ms)`);

    // 3. the researcher's dashboard shows the session's delivered fps and bitrate
    const rctx = await browser.newContext({ viewport: { width: 1280, height: 900 } });
    const rpage = await rctx.newPage();
    await R.signIn(rpage, server.base);
    const sid = await P.gl(page, 'g.state.sessionId');
    let n = 0;
    const figures = await until('stream figures on the dashboard', async () => {
      // the participant keeps turning the head: frames flow, figures follow
      if (++n % 4 === 0) {
        await page.focus('#camera');
        await page.keyboard.press(n % 8 ? 'ArrowLeft' : 'ArrowRight');
      }
      const t = await rpage.textContent(`.live-card[data-session="${sid}"] .stream-figures`).catch(() => '');
      return /\d+(\.\d)? fps · .*(kbit|Mbit)\/s/.test(t || '') ? t : null;
    }, 30000, 250);
    console.log(`# dashboard: ${figures}`);
    await screenshot(rpage, 'slownet-dashboard');

    // 4. the researcher sets the study's stream limits on its page: a bad
    // pair is refused naming the member, good ones are stored
    await rpage.goto(`${server.base}/researcher.html#/studies/${studyId}`);
    await rpage.waitForSelector('#stream-form');
    // (the inputs' own ranges stop 31 fps in the browser; a maximum below
    // the minimum only the server sees)
    await rpage.fill('#stream-form input[name="min_fps"]', '20');
    await rpage.fill('#stream-form input[name="max_fps"]', '12');
    await rpage.click('#stream-form button[type="submit"]');
    await until('the refusal', async () => /stream_limits\.max_fps/.test((await rpage.textContent('#flash')) || ''), 10000);
    await rpage.fill('#stream-form input[name="min_fps"]', '');
    await rpage.fill('#stream-form input[name="max_fps"]', '15');
    await rpage.fill('#stream-form input[name="max_quality"]', '50');
    await rpage.click('#stream-form button[type="submit"]');
    await until('the saved limits', async () => JSON.stringify((await api.get(`/api/studies/${studyId}`)).study.stream_limits) === '{"max_fps":15,"max_quality":50}', 10000);
    await until('the form shows them', async () => (await rpage.inputValue('#stream-form input[name="max_fps"]').catch(() => '')) === '15', 10000);
    await screenshot(rpage, 'slownet-stream-limits');
    await rctx.close();
  } finally {
    await page.close();
    await proxy?.close();
  }
});
