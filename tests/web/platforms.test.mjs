// Crowd platforms and screening (issue 19, "Crowd platforms" and
// "Screening before the session"), in a real browser against a real
// `grasplab serve` with the live lab and one environment:
//   - a Prolific-style open link (/s/<token>?PROLIFIC_PID=..&STUDY_ID=..&SESSION_ID=..)
//     runs through consent, the lab and the end page to Prolific's completion
//     URL with the code filled in (the "platform" is intercepted with
//     page.route; the URL it was sent to is asserted);
//   - an MTurk-style one-time link (/p/<token>?workerId=..&assignmentId=..&hitId=..):
//     its preview shows a preview page; accepted, it runs to the platform's
//     completion URL;
//   - the Prolific id coming back in another browser gets its end page with
//     its code (resume rule); under the refuse rule another browser is refused;
//   - declining the consent ends politely and is recorded;
//   - a browser without WebGL (chromium --disable-webgl) is told clearly that
//     it cannot run the lab, and no session starts.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, until, Api } from './lib/harness.mjs';
import * as P from './lib/participant_steps.mjs';

const serveArgs = (process.env.GRASPLAB_SERVE_ARGS || '').split(' ').filter(Boolean);
const PROLIFIC_DONE = 'https://app.prolific.com/submissions/complete';
const MTURK_DONE = 'https://workersandbox.mturk.com/mturk/externalSubmit';
const CONSENT = 'We record how you move the robot.\n\nYou can stop at any time.';

let server;
let browser;
let api;

before(async () => {
  server = await startServer(serveArgs);
  browser = await launchBrowser();
  api = new Api(server.base);
  await api.login();
  await api.post('/api/environments', { name: 'platform-lab', seed: 7 });
});
after(async () => {
  await browser?.close();
  if (server && process.env.GRASPLAB_WEB_KEEP_LOG) console.log(server.log());
  await server?.stop();
});

async function crowdStudy(name, settings) {
  const { study } = await api.post('/api/studies', { name, session_length_s: 600, anonymous_allowed: true, status: 'active', ...settings });
  const { open_path: openPath } = await api.post(`/api/studies/${study.id}/open-link`, {});
  return { id: study.id, open: server.base + openPath };
}

// A new browser context whose "platform" completion pages are served here:
// every URL the page is sent to under `prefix` is recorded.
async function platformContext(prefix, b = browser) {
  const ctx = await b.newContext({ viewport: { width: 1280, height: 900 } });
  const visits = [];
  await ctx.route(`${prefix}**`, (route) => {
    visits.push(route.request().url());
    route.fulfill({ status: 200, contentType: 'text/html', body: '<!doctype html><title>platform</title><h1 id="platform-done">Submission received</h1>' });
  });
  return { ctx, page: await ctx.newPage(), visits };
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

// In the lab, the session ended from the page's own sign-in; returns the
// completion code the server gave.
async function finishInLab(page, studyId) {
  await P.readAndCloseInstructions(page, null, 60000);
  await P.waitForLive(page);
  const fin = await csrfFetch(page, 'POST', '/api/me/finish', { study_id: studyId });
  assert.equal(fin.status, 200, JSON.stringify(fin.body));
  assert.ok(fin.body.completion_code?.length > 3);
  return fin.body.completion_code;
}

let prolific;

test('a Prolific-style open link: consent, the lab, the end page, back to Prolific with the code', async () => {
  prolific = await crowdStudy('Prolific study', { platform: 'prolific', repeat_rule: 'resume', consent_text: CONSENT, completion_redirect: `${PROLIFIC_DONE}?cc={code}&PROLIFIC_PID={pid}&SESSION_ID={session_id}` });
  const { ctx, page, visits } = await platformContext(PROLIFIC_DONE);
  await page.goto(`${prolific.open}?PROLIFIC_PID=5f1a2b3c4d5e6f7a8b9c0d1e&STUDY_ID=60aa11&SESSION_ID=sess-42`);
  assert.match(page.url(), /participant\.html\?study_id=\d+/);
  // consent first, with the study's text (paragraphs kept)
  await page.waitForSelector('#screen:not([hidden]) #consent-accept', { timeout: 30000 });
  assert.match(await page.textContent('#consent-text'), /We record how you move the robot\.\s*You can stop at any time\./);
  assert.equal(await P.gl(page, 'g.stats.screening.check.ok'), true, 'the browser check passed');
  assert.ok((await P.gl(page, 'g.stats.screening.check.mbitS')) > 0, 'the throughput probe measured something');
  await screenshot(page, 'platform-consent');
  await page.click('#consent-accept');
  const code = await finishInLab(page, prolific.id);

  // the end page: code, a button to the platform, then the automatic redirect
  await page.waitForSelector('#end:not([hidden])', { timeout: 20000 });
  await until('the completion code', async () => ((await page.textContent('#end-code')) || '').trim() === code, 10000);
  const expected = `${PROLIFIC_DONE}?cc=${code}&PROLIFIC_PID=5f1a2b3c4d5e6f7a8b9c0d1e&SESSION_ID=sess-42`;
  await page.waitForSelector('#end-redirect-line:not([hidden])', { timeout: 10000 }).catch(() => {});
  await until('the redirect to Prolific', () => visits.length > 0, 30000);
  assert.equal(visits[0], expected);
  await page.waitForSelector('#platform-done', { timeout: 10000 });
  assert.equal(page.url(), expected);

  // the researcher sees the ids with the session and in the export
  const { sessions } = await api.get(`/api/studies/${prolific.id}/sessions`);
  assert.equal(sessions[0].platform_pid, '5f1a2b3c4d5e6f7a8b9c0d1e');
  assert.equal(sessions[0].platform_session_id, 'sess-42');
  const metrics = await fetch(`${server.base}/api/studies/${prolific.id}/metrics.csv`, { headers: { Cookie: api.cookie } }).then((r) => r.text());
  assert.match(metrics, /,prolific,5f1a2b3c4d5e6f7a8b9c0d1e,60aa11,sess-42,accepted\r\n/);
  await ctx.close();
});

test('the same Prolific id again in another browser: its own end page and code, not a second session', async () => {
  const { ctx, page, visits } = await platformContext(PROLIFIC_DONE);
  await page.goto(`${prolific.open}?PROLIFIC_PID=5f1a2b3c4d5e6f7a8b9c0d1e&STUDY_ID=60aa11&SESSION_ID=sess-43`);
  await page.waitForSelector('#end:not([hidden])', { timeout: 30000 });
  const { sessions } = await api.get(`/api/studies/${prolific.id}/sessions`);
  assert.equal(sessions.length, 1, 'still one session');
  await until('the completion code', async () => ((await page.textContent('#end-code')) || '').trim() === sessions[0].completion_code, 10000);
  assert.ok(await page.isVisible('#end-redirect'), 'the button back to Prolific');
  assert.match(await page.getAttribute('#end-redirect', 'href'), new RegExp(`cc=${sessions[0].completion_code}`));
  await until('the redirect to Prolific', () => visits.length > 0, 30000);
  await ctx.close();
});

test('an MTurk-style one-time link: the preview is a preview; accepted, it runs to the completion URL', async () => {
  const { study } = await api.post('/api/studies', { name: 'MTurk study', session_length_s: 600, anonymous_allowed: true, status: 'active', platform: 'mturk', completion_redirect: `${MTURK_DONE}?assignmentId={session_id}&code={code}` });
  const [link] = (await api.post(`/api/studies/${study.id}/links`, { count: 1 })).links;
  const { ctx, page, visits } = await platformContext(MTURK_DONE);
  const preview = await page.goto(`${server.base}${link.path}?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=3HIT`);
  assert.equal(preview.status(), 200);
  assert.match(await page.textContent('body'), /Preview: MTurk study[\s\S]*Accept the HIT/);
  await screenshot(page, 'platform-mturk-preview');
  const links = (await api.get(`/api/studies/${study.id}/links`)).links;
  assert.equal(links[0].used_at_ms, null, 'the preview did not use the link');

  await page.goto(`${server.base}${link.path}?workerId=A2WORKER&assignmentId=3ASSIGN&hitId=3HIT`);
  assert.match(page.url(), /participant\.html\?study_id=\d+/);
  const code = await finishInLab(page, study.id);
  await page.waitForSelector('#end:not([hidden])', { timeout: 20000 });
  await until('the redirect to MTurk', () => visits.length > 0, 30000);
  assert.equal(visits[0], `${MTURK_DONE}?assignmentId=3ASSIGN&code=${code}`);
  const { participants } = await api.get(`/api/studies/${study.id}/participants`);
  assert.deepEqual([participants[0].platform, participants[0].platform_pid, participants[0].platform_study_id, participants[0].platform_session_id], ['mturk', 'A2WORKER', '3HIT', '3ASSIGN']);
  await ctx.close();
});

test('refuse rule: the id in another browser is refused with a readable page; consent decline ends politely', async () => {
  const s = await crowdStudy('Once only', { platform: 'generic', repeat_rule: 'refuse', consent_text: CONSENT });
  const first = await (await browser.newContext()).newPage();
  await first.goto(`${s.open}?pid=worker-9`);
  await first.waitForSelector('#consent-decline', { timeout: 30000 });
  // the same id elsewhere: refused, readable, says what to do
  const other = await (await browser.newContext()).newPage();
  const res = await other.goto(`${s.open}?pid=worker-9`);
  assert.equal(res.status(), 409);
  const body = await other.textContent('body');
  assert.match(body, /already taken part/);
  assert.match(body, /same browser/);
  assert.doesNotMatch(body, /"error"/);
  await screenshot(other, 'platform-refused');
  await other.context().close();

  // the first browser declines: a polite end, recorded, and it stays so
  await first.click('#consent-decline');
  await first.waitForSelector('#screen[data-result="declined"]', { timeout: 10000 });
  assert.match(await first.textContent('#screen'), /chose not to take part/);
  await screenshot(first, 'platform-declined');
  const { participants } = await api.get(`/api/studies/${s.id}/participants`);
  assert.equal(participants.length, 1);
  assert.equal(participants[0].consent, 'declined');
  await first.reload();
  await first.waitForSelector('#screen[data-result="declined"]', { timeout: 30000 });
  assert.equal(await P.gl(first, 'g.state.sessionId'), null, 'no session');
  assert.equal((await api.get(`/api/studies/${s.id}/sessions`)).sessions.length, 0);
  await first.context().close();
});

test('a browser without WebGL is told it cannot run the lab, and no session starts', async () => {
  const s = await crowdStudy('Needs WebGL', { platform: 'generic', repeat_rule: 'resume' });
  const noGl = await launchBrowser(['--disable-webgl', '--disable-3d-apis']);
  try {
    const page = await (await noGl.newContext()).newPage();
    await page.goto(`${s.open}?pid=no-gl-1`);
    await page.waitForSelector('#screen[data-result="browser_unsupported"]', { timeout: 30000 });
    const text = await page.textContent('#screen');
    assert.match(text, /This browser cannot run the robot lab/);
    assert.match(text, /WebGL/);
    assert.match(text, /hardware acceleration|Chrome, Firefox/);
    await screenshot(page, 'platform-no-webgl');
    assert.equal(await P.gl(page, 'g.state.sessionId'), null);
    assert.equal((await api.get(`/api/studies/${s.id}/sessions`)).sessions.length, 0, 'no session started');
  } finally {
    await noGl.close();
  }
});
