// Researcher steps through the researcher pages (real clicks and typing).
import assert from 'node:assert/strict';
import { ADMIN, until, screenshot } from './harness.mjs';

export async function signIn(page, base) {
  await page.goto(`${base}/researcher.html`);
  await page.waitForSelector('#login-form');
  await screenshot(page, 'researcher-login');
  await page.fill('#login-form input[name=username]', ADMIN.username);
  await page.fill('#login-form input[name=password]', ADMIN.password);
  await page.click('#login-form button[type=submit]');
  await page.waitForSelector('h2:text("Dashboard")');
}

export async function addEnvironment(page, name, seed) {
  await page.click('nav a:text("Environments")');
  await page.waitForSelector('#new-environment');
  await page.fill('#new-environment input[name=env_name]', name);
  await page.fill('#new-environment input[name=seed]', String(seed));
  await page.click('#new-environment button[type=submit]');
  await page.waitForSelector(`td:text("${name}")`);
  await screenshot(page, 'researcher-environments');
}

// Creates an active study with anonymous links and the three paper
// conditions through the form; returns its id.
export async function createStudy(page, name, sessionLengthS) {
  await page.click('nav a:text("Studies")');
  await page.waitForSelector('#new-study');
  await page.fill('#new-study input[name=name]', name);
  await page.fill('#new-study textarea[name=description]', 'Pick up objects, name them, put them in the highlighted section.');
  await page.fill('#new-study input[name=session_length_s]', String(sessionLengthS));
  await page.click('#new-study button[type=submit]');
  await page.waitForSelector(`h2:text("${name}")`);
  const id = Number(page.url().match(/#\/studies\/(\d+)/)[1]);
  const feedback = await page.$$eval('#conditions tbody tr td:nth-child(3)', (tds) => tds.map((t) => t.textContent));
  assert.deepEqual(feedback, ['none', 'score', 'full'], 'three conditions, one per feedback level');
  return id;
}

export async function createSlots(page, count) {
  await page.fill('#new-slots input[name=count]', String(count));
  await page.fill('#new-slots input[name=interval_min]', '30');
  await page.click('#new-slots button[type=submit]');
  await until('the calendar to show the slots', async () => (await page.$$('.cal-slot')).length === count);
}

export async function generateLinks(page, count) {
  await page.fill('#new-links-form input[name=link_count]', String(count));
  await page.click('#new-links-form button[type=submit]');
  await until('the new links', async () => (await page.$$('.link-url')).length === count);
  const links = await page.$$eval('.link-url', (els) => els.map((e) => e.textContent));
  for (const l of links) assert.match(l, /^http:\/\/127\.0\.0\.1:\d+\/p\/[A-Za-z0-9_-]+$/);
  await screenshot(page, 'researcher-study');
  return links;
}

// The dashboard shows the live session with a thumbnail whose frames arrive.
export async function watchOnDashboard(page, sessionId) {
  await page.click('nav a:text("Dashboard")');
  const card = await page.waitForSelector(`.live-card[data-session="${sessionId}"] canvas`, { timeout: 20000 });
  await until('thumbnail frames', async () => Number((await card.getAttribute('data-frames')) || 0) >= 2, 20000);
  await screenshot(page, 'researcher-dashboard');
}

// The live viewer: camera frames arrive and change.
export async function watchLive(page, sessionId) {
  await page.goto(page.url().replace(/#.*$/, `#/live/${sessionId}`));
  await page.waitForSelector('#live-camera');
  await until('live frames', async () => Number((await page.getAttribute('#live-camera', 'data-frames')) || 0) >= 3, 20000);
  await screenshot(page, 'researcher-live');
}

// The demonstration browser lists the study's demonstration with its label;
// its page shows the cloud and the head image.
export async function findDemonstration(page, studyId, label) {
  await page.goto(page.url().replace(/#.*$/, '#/demos'));
  await page.waitForSelector('#demo-filter');
  await page.selectOption('#demo-filter select[name=study_id]', String(studyId));
  await page.fill('#demo-filter input[name=label]', label);
  await page.click('#demo-filter button[type=submit]');
  await until('the demonstration row', async () => (await page.$$('#demos tbody tr')).length >= 1, 10000);
  await screenshot(page, 'researcher-demonstrations');
  await page.click('#demos tbody tr:first-child a');
  await page.waitForSelector('#demo-cloud');
  await until('the head image', () => page.$eval('#demo-image', (img) => img.complete && img.naturalWidth > 0), 10000);
  const title = await page.textContent('h2');
  assert.match(title, new RegExp(label));
  await screenshot(page, 'researcher-demonstration');
}

// Export: the download button gives a gzip archive.
export async function exportStudy(page, studyId) {
  await page.goto(page.url().replace(/#.*$/, `#/studies/${studyId}`));
  await page.waitForSelector('#export-study');
  const [download] = await Promise.all([page.waitForEvent('download', { timeout: 30000 }), page.click('#export-study')]);
  const path = await download.path();
  const { readFileSync } = await import('node:fs');
  const bytes = readFileSync(path);
  assert.ok(bytes.length > 100, `archive of ${bytes.length} bytes`);
  assert.equal(bytes[0], 0x1f);
  assert.equal(bytes[1], 0x8b);
  await page.waitForSelector('#measures svg');
  await screenshot(page, 'researcher-study-after');
  return bytes.length;
}

// The event log page of a session lists the given event types; the type
// filter narrows the table.
export async function eventLog(page, sessionId, types) {
  await page.goto(page.url().replace(/#.*$/, `#/events/${sessionId}`));
  await page.waitForSelector('#event-log tbody tr');
  const seen = await page.$$eval('#event-log tbody tr', (trs) => trs.map((t) => t.dataset.type));
  for (const t of types) assert.ok(seen.includes(t), `event ${t} in the log (${seen.length} events)`);
  await page.fill('input[name=type_filter]', types[0]);
  const visible = await page.$$eval('#event-log tbody tr', (trs) => trs.filter((t) => !t.hidden).map((t) => t.dataset.type));
  assert.ok(visible.length >= 1 && visible.every((t) => t.includes(types[0])));
  await screenshot(page, 'researcher-event-log');
}
