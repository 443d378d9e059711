// Learning pages against a database seeded by the learning core's own CLI
// (`grasplab learn generate` simulated demonstrations, `grasplab learn pairs`
// candidate merges): the runs page lists the run, the merge page shows a
// candidate merge in 3D and records the researcher's yes / no, the
// demonstration browser shows a simulated demonstration.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, screenshot, watchErrors, until, runGrasplab, Api } from './lib/harness.mjs';
import { signIn } from './lib/researcher_steps.mjs';

let server;
let browser;
let page;
let errors;

before(async () => {
  // --no-live: the learning pages need no live lab (and the generated environment's object set is not one serve can load)
  server = await startServer(['--no-live'], (db) => {
    runGrasplab(['learn', 'generate', '--db', db, '--views', '2', '--seed', '5', '--no-images'], 180000);
    runGrasplab(['learn', 'pairs', '--db', db, '--max-pairs', '3', '--seed', '2']);
  });
  browser = await launchBrowser();
  page = await (await browser.newContext({ viewport: { width: 1280, height: 900 } })).newPage();
  errors = watchErrors(page);
  await signIn(page, server.base);
});
after(async () => {
  await browser?.close();
  await server?.stop();
});

test('the learning runs page lists the pairs run and opens its report', async () => {
  await page.goto(`${server.base}/researcher.html#/runs`);
  await page.waitForSelector('h2:text("Learning runs")');
  const rows = await page.$$('main table:first-of-type tbody tr');
  assert.ok(rows.length >= 1, 'at least one learning run');
  await screenshot(page, 'researcher-runs-seeded');
  await page.click('main table:first-of-type tbody tr:first-child a');
  await page.waitForSelector('h2:text("Learning run")');
});

test('a candidate merge is shown in 3D and labelled yes, then no', async () => {
  await page.goto(`${server.base}/researcher.html#/merge`);
  await page.waitForSelector('#merge-yes');
  const first = await page.textContent('main p');
  const pairId = Number(first.match(/Pair (\d+)/)[1]);
  // `learn pairs` stores the registration with the pair: the page overlays
  // the clouds by it (not at their centroids) and says so
  const api = new Api(server.base);
  await api.login();
  const shown = (await api.get(`/api/merge-pairs/${pairId}`)).merge_pair;
  assert.equal(shown.b_to_a?.matrix?.length, 16, JSON.stringify(shown.b_to_a));
  assert.equal(await page.getAttribute('#merge-overlay', 'data-overlay'), 'registration');
  assert.match(await page.textContent('#merge-overlay'), /recovered registration/);
  // the 3D view drew points: some canvas pixels differ from the background
  // (the two clouds arrive after the page: wait for them to be drawn)
  const countDrawn = () => page.evaluate(() => {
    const c = document.getElementById('merge-cloud');
    const g = document.createElement('canvas');
    g.width = c.width; g.height = c.height;
    const ctx = g.getContext('2d');
    ctx.drawImage(c, 0, 0);
    const d = ctx.getImageData(0, 0, g.width, g.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 60 || d[i + 2] > 120) ++n; // blue / orange points on #1b2030
    return n;
  });
  let drawn = 0;
  await until('the clouds drawn', async () => (drawn = await countDrawn()) > 50).catch(() => {});
  assert.ok(drawn > 50, `${drawn} point pixels drawn`);
  await screenshot(page, 'researcher-merge-pair');
  await page.click('#merge-yes');
  await until('the next pair', async () => !((await page.textContent('main')) || '').includes(`Pair ${pairId}:`));
  assert.match(await page.textContent('#flash'), new RegExp(`Pair ${pairId} labelled yes`));
  // stored: the API says so
  const p = await api.get(`/api/merge-pairs/${pairId}`);
  assert.equal(p.merge_pair.label, 'yes');
  assert.equal(p.merge_pair.source, 'researcher');
  if (await page.isVisible('#merge-no')) {
    const next = Number((await page.textContent('main p')).match(/Pair (\d+)/)[1]);
    await page.click('#merge-no');
    await until('the label', async () => (await api.get(`/api/merge-pairs/${next}`)).merge_pair.label === 'no');
  }
});

test('a page that finishes loading after the researcher moved on does not overwrite the new page', async () => {
  // the merge page's list request is held back 1.5 s; meanwhile the researcher opens the demonstrations
  const held = '**/api/merge-pairs?label=unknown*';
  await page.route(held, async (r) => {
    await new Promise((res) => setTimeout(res, 1500));
    await r.continue();
  });
  try {
    await page.goto(`${server.base}/researcher.html#/runs`);
    await page.waitForSelector('h2:text("Learning runs")');
    await page.goto(`${server.base}/researcher.html#/merge`);
    await page.goto(`${server.base}/researcher.html#/demos`);
    await page.waitForSelector('#demos tbody tr');
    await new Promise((res) => setTimeout(res, 2500)); // the held merge page has finished by now
    assert.equal(await page.textContent('main h2'), 'Demonstrations');
    assert.equal(await page.$('#merge-cloud'), null);
  } finally {
    await page.unroute(held);
  }
});

test('a simulated demonstration opens with its cloud and pressures', async () => {
  await page.goto(`${server.base}/researcher.html#/demos`);
  await page.waitForSelector('#demos tbody tr');
  await page.click('#demos tbody tr:first-child a');
  await page.waitForSelector('#demo-cloud');
  await page.waitForSelector('.pressure table');
  await until('the missing-image note', async () => /No head image/.test(await page.textContent('main')), 10000);
  await screenshot(page, 'researcher-demonstration-simulated');
  assert.deepEqual(errors.filter((e) => !/Failed to load resource/.test(e)), []);
});
