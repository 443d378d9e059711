// Researcher pages against a real server: sign in, add an environment,
// create a study with three conditions, slots and one-time links; a wrong
// password is refused; the data pages open without errors.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, watchErrors, until } from './lib/harness.mjs';
import { signIn, addEnvironment, createStudy, createSlots, generateLinks } from './lib/researcher_steps.mjs';

let server;
let browser;
let page;
let errors;
let links = [];

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
  page = await (await browser.newContext({ viewport: { width: 1280, height: 900 } })).newPage();
  errors = watchErrors(page);
});
after(async () => {
  await browser?.close();
  await server?.stop();
});

test('a wrong password is refused with a message', async () => {
  await page.goto(`${server.base}/researcher.html`);
  await page.waitForSelector('#login-form');
  await page.fill('#login-form input[name=username]', 'admin');
  await page.fill('#login-form input[name=password]', 'not the password');
  await page.click('#login-form button[type=submit]');
  await until('the error', async () => /Wrong user name or password/.test(await page.textContent('#login-form .error')));
});

test('sign in, environment, study with three conditions, slots, links', async () => {
  await signIn(page, server.base);
  await addEnvironment(page, 'lab-ui', 11);
  const id = await createStudy(page, 'UI study', 600);
  await createSlots(page, 3);
  links = await generateLinks(page, 2);
  assert.equal(links.length, 2);
  // the link table lists both, unused
  await page.reload();
  await page.waitForSelector(`h2:text("UI study")`);
  assert.equal((await page.$$('section:has(h3:text("Participant links")) tbody tr')).length, 2);
  assert.ok(id > 0);
});

test('a one-time link opens the participant page with its instructions', async () => {
  const p = await (await browser.newContext({ viewport: { width: 1280, height: 900 } })).newPage();
  await p.goto(links[0] ?? '');
  assert.match(p.url(), /participant\.html\?study_id=\d+/);
  // without the live lab the page still shows the instructions or a clear wait message
  await until('instructions or wait', async () => (await p.isVisible('#instructions')) || (await p.isVisible('#wait')), 15000);
  await screenshot(p, 'participant-entry');
  await p.context().close();
});

test('data pages open: demonstrations, learning runs, merge labels', async () => {
  for (const [hash, heading] of [['#/demos', 'Demonstrations'], ['#/runs', 'Learning runs'], ['#/merge', 'Merge labels']]) {
    await page.goto(`${server.base}/researcher.html${hash}`);
    await page.waitForSelector(`h2:text("${heading}")`);
    await screenshot(page, `researcher-${hash.slice(2)}`);
  }
  assert.deepEqual(errors.filter((e) => !/Failed to load resource/.test(e)), []);
});
