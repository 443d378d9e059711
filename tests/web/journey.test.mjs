// The whole journey in a real browser against a real `grasplab serve` with
// the live lab (issue 5's Tests paragraph): a researcher sets up a study with
// three conditions, slots and one-time links; participants enter through the
// links: the no-feedback one sees instructions without points and no score;
// the score one sees frames arrive and change, drags the marker with the
// mouse and sees the gripper move, survives a dropped connection, picks an
// object up, labels it, places it in the highlighted section and sees the
// score flip; the full-feedback one sees a phrase and meets the end page at
// the end of the session. The researcher watches live, finds the
// demonstration and exports the study. Screenshots go to build/web-artifacts.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, until, sleep, watchErrors } from './lib/harness.mjs';
import * as R from './lib/researcher_steps.mjs';
import * as P from './lib/participant_steps.mjs';

const SESSION_S = Number(process.env.GRASPLAB_WEB_SESSION_S || 90);
const serveArgs = (process.env.GRASPLAB_SERVE_ARGS || '').split(' ').filter(Boolean);

let server;
let browser;
let rpage;
let studyId;
let links = [];
let demoLabel = 'my test object';
let scorePage;
let scoreSessionId;

before(async () => {
  server = await startServer(serveArgs);
  browser = await launchBrowser();
  rpage = await (await browser.newContext({ viewport: { width: 1280, height: 900 }, acceptDownloads: true })).newPage();
});
after(async () => {
  await browser?.close();
  if (server && process.env.GRASPLAB_WEB_KEEP_LOG) console.log(server.log());
  await server?.stop();
});

test('researcher: sign in, two environments, a study with three conditions, slots and links', async () => {
  await R.signIn(rpage, server.base);
  await R.addEnvironment(rpage, 'lab-a', 7);
  await R.addEnvironment(rpage, 'lab-b', 8);
  studyId = await R.createStudy(rpage, 'Browser journey', SESSION_S);
  await R.createSlots(rpage, 3);
  links = await R.generateLinks(rpage, 3);
});

test('no-feedback participant: instructions first, without points; no score shown', async () => {
  const page = await P.openLink(browser, links[0]);
  const text = await P.readAndCloseInstructions(page, 'participant-instructions-none');
  assert.ok(text.length > 100);
  assert.doesNotMatch(text, /point|score/i);
  await P.waitForLive(page);
  assert.equal(await P.gl(page, 'g.state.feedback'), 'none');
  assert.equal(await page.isVisible('#score-box'), false);
  await screenshot(page, 'participant-none');
  await page.context().close();
});

test('score participant: frames change, mouse drag moves the gripper, reconnection', async () => {
  scorePage = await P.openLink(browser, links[1]);
  const errors = watchErrors(scorePage);
  const text = await P.readAndCloseInstructions(scorePage, 'participant-instructions');
  assert.match(text, /\+100/);
  await P.waitForLive(scorePage);
  assert.equal(await P.gl(scorePage, 'g.state.feedback'), 'score');
  assert.equal(await scorePage.isVisible('#score-box'), true);
  await until('the object clouds', () => P.gl(scorePage, 'g.stats.cloudFrames >= 1 && g.scene.clouds.children.length >= 1'), 30000);
  await screenshot(scorePage, 'participant-lab');

  // drag the right marker's z arrow up with the mouse; the arm follows
  const shotBefore = await P.cameraShot(scorePage);
  const toolBefore = await P.gl(scorePage, 'g.state.arms.right.pose.position');
  const { before: mb, after: ma } = await P.dragMarkerArrow(scorePage, 'right', 'z', 60);
  assert.ok(ma.z - mb.z > 0.03, `the marker moved up by ${(ma.z - mb.z).toFixed(3)} m`);
  await until('the gripper to move up', async () => (await P.gl(scorePage, 'g.state.arms.right.pose.position.z')) - toolBefore.z > 0.02, 20000);
  const framesHead = await P.gl(scorePage, 'g.stats.cameraFrames');
  await scorePage.click('button[data-camera="right_forearm"]');
  // the forearm camera renders when the scene changes: move the arm a little
  const m = await P.gl(scorePage, `g.scene.markerPose('right').position`);
  await P.keyMoveTo(scorePage, 'right', { x: m.x, y: m.y, z: m.z - 0.03 });
  await until('right forearm frames', async () => (await P.gl(scorePage, 'g.stats.cameraFrames')) > framesHead + 2, 15000);
  await screenshot(scorePage, 'participant-forearm-camera');
  await scorePage.click('button[data-camera="head"]');
  const frames0 = await P.gl(scorePage, 'g.stats.cameraFrames');
  // head control with the arrow keys (the head camera renders the new view)
  const tilt0 = await P.gl(scorePage, 'g.state.head.tilt');
  await scorePage.focus('#camera');
  await scorePage.keyboard.press('ArrowDown');
  await until('the head to tilt', async () => Math.abs((await P.gl(scorePage, 'g.state.head.tilt')) - tilt0) > 0.05, 10000);
  await until('new head frames', async () => (await P.gl(scorePage, 'g.stats.cameraFrames')) > frames0, 15000);
  await sleep(500);
  const shotAfter = await P.cameraShot(scorePage);
  assert.notEqual(Buffer.compare(shotBefore, shotAfter), 0, 'the camera image changed');
  await scorePage.keyboard.press('ArrowUp');

  // a dropped connection shows a message and comes back by itself
  await P.gl(scorePage, 'g.dropConnection()');
  await scorePage.waitForSelector('#conn-banner:not([hidden])', { timeout: 5000 });
  assert.match(await scorePage.textContent('#conn-banner'), /lost|Reconnecting/i);
  await screenshot(scorePage, 'participant-reconnecting');
  await scorePage.waitForSelector('#conn-banner', { state: 'hidden', timeout: 20000 });
  const frames1 = await P.gl(scorePage, 'g.stats.cameraFrames');
  // commands work on the new connection: the head turns and frames arrive
  await scorePage.focus('#camera');
  await scorePage.keyboard.press('ArrowLeft');
  await until('frames after the reconnection', async () => (await P.gl(scorePage, 'g.stats.cameraFrames')) > frames1, 20000);
  await scorePage.keyboard.press('ArrowRight');
  assert.deepEqual(errors.filter((e) => !/Failed to load resource|WebSocket/.test(e)), []);
});

test('researcher: the live session on the dashboard and in the viewer', async () => {
  const sessionId = await P.gl(scorePage, 'g.state.sessionId');
  scoreSessionId = sessionId;
  // cameras render when the scene changes: the participant turns the head to and fro meanwhile
  let watching = true;
  const jiggle = (async () => {
    await scorePage.focus('#camera');
    for (let i = 0; watching && i < 200; ++i) {
      await scorePage.keyboard.press(i % 2 ? 'ArrowLeft' : 'ArrowRight');
      await sleep(400);
    }
  })();
  try {
    await R.watchOnDashboard(rpage, sessionId);
    await R.watchLive(rpage, sessionId);
  } finally {
    watching = false;
    await jiggle;
  }
  await rpage.goto(`${server.base}/researcher.html#/studies/${studyId}`); // stop watching
});

test('score participant: pick up, label, place in the highlighted section; the score flips', async () => {
  const page = scorePage;
  const objects = (await P.objectsFromClouds(page)).filter((o) => o.n > 30 && o.width < 0.075 && o.top - P.TABLE_TOP_Z > 0.015);
  assert.ok(objects.length > 0, 'a graspable object is seen');
  // nearest to the right arm first
  objects.sort((a, b) => Math.hypot(a.cx - 0.45, a.cy + 0.2) - Math.hypot(b.cx - 0.45, b.cy + 0.2));
  let ok = false;
  for (const o of objects.slice(0, 3)) {
    ok = await P.pickUp(page, o);
    if (ok) break;
    await page.click('button[data-arm="right"][data-action="open"]');
    await sleep(1500);
  }
  assert.ok(ok, 'a pickup succeeded');
  await until('the score to flip to 100', async () => (await P.gl(page, 'g.state.score')) >= 100 && (await page.getAttribute('#score', 'data-flips')) != null, 10000);
  assert.equal((await page.textContent('#score')).trim(), String(await P.gl(page, 'g.state.score')));
  await screenshot(page, 'participant-score-flip');
  await P.answerLabel(page, demoLabel);
  const placed = await P.placeInTarget(page);
  const score = await P.gl(page, 'g.state.score');
  console.log(`placement ${placed ? 'inside' : 'outside'} the target section; score ${score}`);
  // the object rests where physics put it: inside the section +50, outside no change
  assert.equal(score, placed ? 150 : 100);
  await screenshot(page, 'participant-placed');
});

test('researcher: the demonstration is in the browser with its label; the event log has the pickup', async () => {
  await R.findDemonstration(rpage, studyId, demoLabel);
  await R.eventLog(rpage, scoreSessionId, ['pickup_succeeded', 'label_requested']);
});

test('full-feedback participant: a phrase after the pickup, the end page at the end of the session', async () => {
  await scorePage.context().close();
  const page = await P.openLink(browser, links[2]);
  // both environments are taken until the earlier sessions end: the page
  // waits in the walk-in queue and starts by itself
  await until('the queue message or the instructions', async () => /queue/.test((await page.textContent('#wait-text')) || '') || page.isVisible('#instructions'), 20000);
  if (await page.isVisible('#wait')) await screenshot(page, 'participant-queue');
  await P.readAndCloseInstructions(page, null, (SESSION_S + 30) * 1000);
  await P.waitForLive(page);
  assert.equal(await P.gl(page, 'g.state.feedback'), 'full');
  await until('the object clouds', () => P.gl(page, 'g.scene.clouds.children.length >= 1'), 30000);
  const objects = (await P.objectsFromClouds(page)).filter((o) => o.n > 30 && o.width < 0.075 && o.top - P.TABLE_TOP_Z > 0.015);
  objects.sort((a, b) => Math.hypot(a.cx - 0.45, a.cy + 0.2) - Math.hypot(b.cx - 0.45, b.cy + 0.2));
  let phrase = '';
  for (const o of objects.slice(0, 2)) {
    await P.pickUp(page, o);
    phrase = await P.gl(page, 'g.state.feedbackText');
    if (phrase) break;
  }
  const phrases = ['Nice job!', 'Way to go!', 'Great job!', 'Keep it up!', 'Nice work!', 'Nicely done!', 'Give it another try!', 'Nice try!', 'Keep at it!', 'You can do this!', 'Never give up!'];
  assert.ok(phrases.includes(phrase), `a Table 1 phrase is shown (got "${phrase}")`);
  assert.equal((await page.textContent('#feedback')).trim(), phrase);
  await screenshot(page, 'participant-feedback');
  if (await page.isVisible('#label-prompt')) await P.answerLabel(page, 'second object');
  await page.waitForSelector('#end:not([hidden])', { timeout: (SESSION_S + 30) * 1000 });
  await until('the completion code', async () => ((await page.textContent('#end-code')) || '').length > 3, 10000);
  assert.equal(await page.isVisible('#end-score-line'), true);
  await until('the leaderboard rank', () => page.isVisible('#end-rank-line'), 10000);
  await screenshot(page, 'participant-end');
  await page.context().close();
});

test('researcher: export the study', async () => {
  const bytes = await R.exportStudy(rpage, studyId);
  assert.ok(bytes > 100);
});
