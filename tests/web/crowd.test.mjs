// The crowd participant's rough edges (issue 19, "Defects found"), each in a
// real browser against a real `grasplab serve` with the live lab and one
// environment:
//   - re-opening a used task link in the browser that owns it resumes the
//     session, later shows its end page with the completion code; anyone
//     else, and an unknown link or page, gets a readable HTML page (never
//     raw JSON);
//   - a queue hand-off whose first frames arrive in one burst with the
//     clouds (cloud, camera, cloud while the decoder is busy, and no later
//     camera frame, as when nothing moves): the camera view is not black;
//   - layouts at 1024x600 and 820x1180 keep score, time, phrase and the 3D
//     view on screen; the researcher study page does not scroll sideways;
//   - the task line names the object; the target outline is drawn in the
//     camera image; instructions stay closed on reload; favicon; the event
//     log's "Load more"; ending a session from the researcher pages.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, until, sleep, Api } from './lib/harness.mjs';
import * as P from './lib/participant_steps.mjs';
import * as R from './lib/researcher_steps.mjs';

const serveArgs = (process.env.GRASPLAB_SERVE_ARGS || '').split(' ').filter(Boolean);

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
  await api.post('/api/environments', { name: 'crowd-lab', seed: 7 });
  const { study } = await api.post('/api/studies', { name: 'Crowd', session_length_s: 600, anonymous_allowed: true, repeatable: false, status: 'active' });
  studyId = study.id;
  links = (await api.post(`/api/studies/${studyId}/links`, { count: 6 })).links.map((l) => server.base + l.path);
});
after(async () => {
  await browser?.close();
  if (server && process.env.GRASPLAB_WEB_KEEP_LOG) console.log(server.log());
  await server?.stop();
});

// What a navigation showed: HTTP status, content type, the body text.
async function navigate(page, url) {
  const res = await page.goto(url);
  const type = res ? res.headers()['content-type'] || '' : '';
  const body = await page.textContent('body');
  return { status: res?.status(), type, body: body.trim(), url: page.url() };
}

function assertReadable(r, what) {
  assert.match(r.type, /^text\/html/, `${what}: an HTML page (got ${r.type})`);
  assert.doesNotMatch(r.body, /^\s*[{[]/, `${what}: no raw JSON in front of the participant`);
  assert.doesNotMatch(r.body, /"error"\s*:/, `${what}: no JSON error body`);
}

// Pixels of the camera canvas brighter than black (drawn into a 2D canvas).
const litCameraPixels = (page) =>
  page.evaluate(() => {
    const c = document.getElementById('camera');
    const o = document.createElement('canvas');
    o.width = c.width;
    o.height = c.height;
    const x = o.getContext('2d');
    x.drawImage(c, 0, 0);
    const d = x.getImageData(0, 0, o.width, o.height).data;
    let lit = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] + d[i + 1] + d[i + 2] > 60) ++lit;
    return lit;
  });

// Holds the page's WebSocket binary frames until a camera frame and a cloud
// frame have both arrived, then hands them to the page's handler in one task
// as cloud, camera, cloud; drops every later camera frame (the server renders
// only when the scene changes: a still scene sends no second one).
function burstAfterHandOff() {
  const B = (window.__burst = { delivered: false, droppedCamera: 0 });
  const Native = window.WebSocket;
  class Hooked extends Native {
    constructor(...args) {
      super(...args);
      this.__h = null;
      let cam = null;
      let cloud = null;
      super.onmessage = (ev) => {
        const h = this.__h;
        if (!h) return;
        if (typeof ev.data === 'string' || B.passAll) return h(ev);
        const kind = new Uint8Array(ev.data, 5, 1)[0];
        if (B.delivered) {
          if (kind === 1) ++B.droppedCamera;
          else h(ev);
          return;
        }
        if (kind === 1 && !cam) cam = ev.data;
        else if (kind === 2) cloud = ev.data;
        if (cam && cloud) {
          B.delivered = true;
          const second = cloud.slice(0);
          h({ data: cloud });
          h({ data: cam });
          h({ data: second });
        }
      };
    }
    set onmessage(h) {
      this.__h = h;
    }
    get onmessage() {
      return this.__h;
    }
  }
  window.WebSocket = Hooked;
}

async function csrfFetch(page, method, path, body) {
  return page.evaluate(
    async ([method, path, body]) => {
      const me = await (await fetch('/api/auth/me')).json();
      const r = await fetch(path, { method, headers: { 'Content-Type': 'application/json', 'X-CSRF-Token': me.csrf_token }, body: JSON.stringify(body ?? {}) });
      return { status: r.status, body: await r.json().catch(() => null) };
    },
    [method, path, body],
  );
}

let ownerPage; // link 0's browser, in the lab
let waiterPage; // link 1's browser, waiting in the queue

test('re-opening the task link: the owner lands back in the session; others get a readable page', async () => {
  const ctx = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  ownerPage = await ctx.newPage();
  const first = await navigate(ownerPage, links[0]);
  assert.match(first.url, /participant\.html\?study_id=\d+/);
  await P.readAndCloseInstructions(ownerPage);
  await P.waitForLive(ownerPage);
  const sessionId = await P.gl(ownerPage, 'g.state.sessionId');
  assert.ok(sessionId > 0);

  // the same browser clicks the link again: back in the same session
  const again = await navigate(ownerPage, links[0]);
  assert.match(again.url, /participant\.html\?study_id=\d+/, `re-opened link went to ${again.url} (${again.status}: ${again.body.slice(0, 120)})`);
  assertReadable(again, 'the re-opened link');
  await until('the resumed session', () => P.gl(ownerPage, 'g.state.sessionId'), 30000);
  assert.equal(await P.gl(ownerPage, 'g.state.sessionId'), sessionId, 'the same session');
  await P.waitForLive(ownerPage);

  // another browser with the used link
  const other = await (await browser.newContext()).newPage();
  const used = await navigate(other, links[0]);
  assert.equal(used.status, 409);
  assertReadable(used, 'a used link in another browser');
  assert.match(used.body, /already used/i);
  assert.match(used.body, /same browser|researcher/i, 'says what to do');
  await screenshot(other, 'crowd-link-used');

  // an unknown link, an unknown page
  const unknown = await navigate(other, `${server.base}/p/not-a-real-token-000`);
  assert.equal(unknown.status, 404);
  assertReadable(unknown, 'an unknown link');
  assert.match(unknown.body, /unknown|expired/i);
  await screenshot(other, 'crowd-link-unknown');
  const nopage = await navigate(other, `${server.base}/no-such-page.html`);
  assert.equal(nopage.status, 404);
  assertReadable(nopage, 'an unknown page');
  // the participant page without a sign-in explains itself
  const bare = await navigate(other, `${server.base}/participant.html?study_id=${studyId}`);
  assertReadable(bare, 'the participant page without a sign-in');
  await until('the sign-in message', async () => /link you were given/.test((await other.textContent('#wait-text')) || ''), 10000);
  // the API itself still answers JSON
  const apiRes = await other.request.get(`${server.base}/api/studies/${studyId}`);
  assert.equal(apiRes.status(), 401);
  assert.match(apiRes.headers()['content-type'], /json/);
  await other.context().close();
});

test('queue hand-off with a burst of frames: the camera shows the lab, not black', async () => {
  const ctx = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  await ctx.addInitScript(burstAfterHandOff);
  waiterPage = await ctx.newPage();
  await waiterPage.goto(links[1]);
  await until('the queue message', async () => /queue/.test((await waiterPage.textContent('#wait-text')) || ''), 20000);
  // the first participant finishes: the environment goes to the queue
  const fin = await csrfFetch(ownerPage, 'POST', '/api/me/finish', { study_id: studyId });
  assert.equal(fin.status, 200, JSON.stringify(fin.body));
  const code = fin.body.completion_code;
  assert.ok(code && code.length > 3);
  await P.readAndCloseInstructions(waiterPage, null, 60000);
  await until('the burst after the hand-off', () => waiterPage.evaluate(() => window.__burst.delivered), 30000);
  await until('the camera frame', () => P.gl(waiterPage, 'g.stats.cameraFrames >= 1 && g.stats.cloudFrames >= 2'), 15000);
  const lit = await until('a lit camera image', async () => {
    const n = await litCameraPixels(waiterPage);
    return n > 1000 ? n : null;
  }, 5000).catch(() => litCameraPixels(waiterPage));
  await screenshot(waiterPage, 'crowd-handoff-camera');
  assert.ok(lit > 1000, `the camera view shows the lab (${lit} lit pixels)`);

  // the first participant re-opens their link: the end page with the completion code
  await ownerPage.goto(links[0]);
  await ownerPage.waitForSelector('#end:not([hidden])', { timeout: 20000 });
  await until('the completion code', async () => ((await ownerPage.textContent('#end-code')) || '').trim() === code, 10000);
  await screenshot(ownerPage, 'crowd-link-reopened-end');
  await ownerPage.context().close();
});

// The box of a selector in viewport coordinates (null when not rendered).
const box = (page, sel) => page.locator(sel).first().boundingBox();
function assertOnScreen(b, vp, what, { whole = true } = {}) {
  assert.ok(b, `${what} is rendered`);
  assert.ok(b.width > 0 && b.height > 0, `${what} has a size`);
  assert.ok(b.y >= 0 && b.x >= 0 && b.x + b.width <= vp.width + 1, `${what} starts on screen (${JSON.stringify(b)})`);
  if (whole) assert.ok(b.y + b.height <= vp.height + 1, `${what} ends on screen (${JSON.stringify(b)} in ${vp.width}x${vp.height})`);
  else assert.ok(b.y < vp.height - 40, `${what} starts above the fold (${JSON.stringify(b)} in ${vp.width}x${vp.height})`);
}

test('layouts: laptop 1024x600 and tablets keep score, time, phrase, task and both views on screen', async () => {
  const page = waiterPage;
  assert.equal(await P.gl(page, 'g.state.feedback'), 'score');
  for (const vp of [{ width: 1024, height: 600 }, { width: 820, height: 1180 }, { width: 1180, height: 820 }, { width: 1280, height: 800 }]) {
    await page.setViewportSize(vp);
    await sleep(300); // layout and the 3D view's resize observer
    const name = `${vp.width}x${vp.height}`;
    await screenshot(page, `crowd-layout-${name}`);
    assert.ok((await page.evaluate(() => document.documentElement.scrollWidth)) <= vp.width, `${name}: no sideways scrolling`);
    for (const [sel, what] of [['#score-box', 'the score'], ['#remaining', 'the time left'], ['#toggle-instructions', 'the instructions button'], ['#feedback', 'the feedback phrase line'], ['#task', 'the task line']])
      assertOnScreen(await box(page, sel), vp, `${name}: ${what}`);
    assertOnScreen(await box(page, '#camera'), vp, `${name}: the camera view`);
    assertOnScreen(await box(page, '#scene'), vp, `${name}: the 3D view`);
    const cam = await box(page, '#camera');
    assert.ok(cam.width >= 300, `${name}: the camera view is ${cam.width} px wide`);
    assert.ok(Math.abs(cam.width / cam.height - 4 / 3) < 0.02, `${name}: the camera view keeps 4:3`);
    // scrolling down to the gripper buttons keeps the header and the phrase in view
    await page.evaluate(() => document.getElementById('lab').scrollTo(0, 100000));
    await page.mouse.wheel(0, 2000);
    await sleep(100);
    assert.equal(await page.evaluate(() => window.scrollY), 0, `${name}: the page itself does not scroll`);
    for (const [sel, what] of [['#remaining', 'the time left'], ['#score-box', 'the score'], ['#feedback', 'the phrase line']])
      assertOnScreen(await box(page, sel), vp, `${name} scrolled: ${what}`);
    assertOnScreen(await box(page, 'button[data-arm="right"][data-action="close"]'), vp, `${name} scrolled: the Close button`);
    await page.evaluate(() => document.getElementById('lab').scrollTo(0, 0));
  }
  await page.setViewportSize({ width: 1280, height: 900 });
});

test('a reload keeps the instructions closed for the session; the favicon is served', async () => {
  const page = waiterPage;
  const sessionId = await P.gl(page, 'g.state.sessionId');
  await page.reload();
  await until('the session after the reload', () => P.gl(page, 'g.state.sessionId'), 30000);
  assert.equal(await P.gl(page, 'g.state.sessionId'), sessionId);
  await until('the live state', () => P.gl(page, 'g.state.arms.right != null'), 30000);
  assert.equal(await page.isVisible('#instructions'), false, 'instructions stay closed after a reload');
  // they still open on demand
  await page.click('#toggle-instructions');
  await page.waitForSelector('#instructions:not([hidden])');
  await page.click('#close-instructions');
  await page.waitForSelector('#instructions', { state: 'hidden' });
  const icon = await page.getAttribute('link[rel="icon"]', 'href');
  const res = await page.request.get(new URL(icon, page.url()).href);
  assert.equal(res.status(), 200);
  assert.match(res.headers()['content-type'], /^image\/svg\+xml/);
  await page.evaluate(() => (window.__burst.passAll = true));
});

// Pixels of the overlay canvas drawn in the target's yellow.
const yellowOverlayPixels = (page) =>
  page.evaluate(() => {
    const c = document.getElementById('camera-overlay');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 200 && d[i] > 200 && d[i + 1] > 170 && d[i + 2] < 90) ++n;
    return n;
  });

async function pickSomething(page) {
  await until('the object clouds', () => P.gl(page, 'g.scene.clouds.children.length >= 1'), 30000);
  const objects = (await P.objectsFromClouds(page)).filter((o) => o.n > 30 && o.width < 0.075 && o.top - P.TABLE_TOP_Z > 0.015);
  objects.sort((a, b) => Math.hypot(a.cx - 0.45, a.cy + 0.2) - Math.hypot(b.cx - 0.45, b.cy + 0.2));
  for (const o of objects.slice(0, 4)) {
    if (await P.pickUp(page, o)) return true;
    await page.click('button[data-arm="right"][data-action="open"]');
    await sleep(1500);
  }
  return false;
}

test('an object that slips before it is named is said so; the task line names the object; the target is outlined in the camera image', async () => {
  const page = waiterPage;
  assert.ok(await pickSomething(page), 'a pickup succeeded');
  await page.waitForSelector('#label-prompt:not([hidden])', { timeout: 15000 });
  // the object leaves the gripper while the name is asked (as a slip does;
  // the prompt covers the buttons, so the open goes straight to the socket)
  await P.gl(page, `g.socket.send('gripper', { arm: 'right', action: 'open' })`);
  await until('the slip to be noticed', () => P.gl(page, 'g.state.slipped != null'), 15000);
  await page.waitForSelector('#label-note:not([hidden])');
  assert.match(await page.textContent('#label-note'), /slipped/);
  await screenshot(page, 'crowd-slipped-prompt');
  await sleep(2000); // it comes to rest on the table before it is named
  await P.answerLabel(page, 'slippery thing');
  await until('the slip message in the task line', async () => /"slippery thing" slipped out of the gripper before it was named/.test(await page.textContent('#task')), 10000);
  await screenshot(page, 'crowd-slipped-task');
  await sleep(2000); // let it come to rest

  console.log(`# targets re-sent so far: ${await P.gl(page, 'g.stats.targetRetries')}`);
  assert.ok(await pickSomething(page), 'a second pickup succeeded');
  await P.answerLabel(page, 'green block');
  await until('the placement target', () => P.gl(page, 'g.state.placementTarget != null'), 15000);
  await until('the task line with the name', async () => /Put the "green block" in the highlighted yellow section/.test(await page.textContent('#task')), 10000);
  // the head camera shows the table: the outline lies in the image
  await until('the camera model of the head camera', () => P.gl(page, 'g.state.cameraModels.head != null'), 15000);
  const ov = await until('the outline', () => P.gl(page, 'g.stats.overlay'), 10000);
  assert.equal(ov.section, await P.gl(page, 'g.state.placementTarget.section'));
  assert.ok(ov.inImage && ov.points > 20, JSON.stringify(ov));
  const yellow = await yellowOverlayPixels(page);
  assert.ok(yellow > 300, `the outline is drawn (${yellow} yellow pixels)`);
  await screenshot(page, 'crowd-target-outline');
  await page.locator('.camera-box').screenshot({ path: `${process.env.GRASPLAB_WEB_ARTIFACTS || 'build/web-artifacts'}/crowd-target-outline-camera.png` });
});

test('researcher pages: no sideways scrolling at 800x600, "Load more" only when more is left, a session can be ended', async () => {
  const sessionId = await P.gl(waiterPage, 'g.state.sessionId');
  const rpage = await (await browser.newContext({ viewport: { width: 800, height: 600 } })).newPage();
  await R.signIn(rpage, server.base);
  await rpage.goto(`${server.base}/researcher.html#/studies/${studyId}`);
  await rpage.waitForSelector('#sessions');
  await rpage.waitForSelector(`#sessions tr[data-session="${sessionId}"] button.end-session`);
  await screenshot(rpage, 'crowd-researcher-study-800x600');
  const sw = await rpage.evaluate(() => [document.documentElement.scrollWidth, document.documentElement.clientWidth]);
  assert.ok(sw[0] <= sw[1], `the study page does not scroll sideways (scrollWidth ${sw[0]} > ${sw[1]})`);
  // the favicon is declared on the researcher pages too
  assert.equal(await rpage.getAttribute('link[rel="icon"]', 'href'), 'favicon.svg');

  // the event log of a short session: everything fits one page, no "Load more"
  await rpage.goto(`${server.base}/researcher.html#/events/${sessionId}`);
  await rpage.waitForSelector('#event-log tbody tr');
  const rows = await rpage.$$eval('#event-log tbody tr', (t) => t.length);
  assert.ok(rows < 500);
  assert.equal(await rpage.isVisible('button:text("Load more")'), false, '"Load more" is hidden when nothing is left');

  // end the participant's session from the study page
  await rpage.goto(`${server.base}/researcher.html#/studies/${studyId}`);
  rpage.once('dialog', (d) => d.accept());
  await rpage.click(`#sessions tr[data-session="${sessionId}"] button.end-session`);
  await until('the session to be ended', async () => (await api.get(`/api/sessions/${sessionId}`)).session.status === 'aborted', 15000);
  await waiterPage.waitForSelector('#end:not([hidden])', { timeout: 20000 });
  assert.match(await waiterPage.textContent('#end-reason'), /researcher ended your session/);
  await until('the completion code', async () => ((await waiterPage.textContent('#end-code')) || '').trim().length > 3, 10000);
  await screenshot(waiterPage, 'crowd-ended-by-researcher');
  await rpage.context().close();
  await waiterPage.context().close();
});
