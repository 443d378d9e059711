// The object library page against a real `grasplab serve` (with its live
// lab, so uploads are checked by the mesh importer and previewed by the
// simulator's renderer): a researcher uploads a textured box as .tar.gz
// (made here with `tar`) and as a folder (multipart, webkitdirectory), sees
// the preview image and the properties, sees a broken upload's error with
// its field, builds an object set with the box and a built-in object, and
// creates an environment choosing that set.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, mkdirSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { spawnSync } from 'node:child_process';
import { deflateSync } from 'node:zlib';
import { startServer, launchBrowser, screenshot, watchErrors, until } from './lib/harness.mjs';
import { signIn } from './lib/researcher_steps.mjs';

let server;
let browser;
let page;
let errors;
let work;

// ---- a textured box, written as files ----------------------------------------------
function crc32(buf) {
  let c = ~0;
  for (const b of buf) {
    c ^= b;
    for (let k = 0; k < 8; ++k) c = (c >>> 1) ^ (0xedb88320 & -(c & 1));
  }
  return ~c >>> 0;
}
function pngChunk(type, data) {
  const len = Buffer.alloc(4);
  len.writeUInt32BE(data.length);
  const td = Buffer.concat([Buffer.from(type, 'ascii'), data]);
  const crc = Buffer.alloc(4);
  crc.writeUInt32BE(crc32(td));
  return Buffer.concat([len, td, crc]);
}
// 16 x 16 RGB: left half red, right half blue.
function texturePng() {
  const rows = [];
  for (let y = 0; y < 16; ++y) {
    const row = Buffer.alloc(1 + 16 * 3);
    for (let x = 0; x < 16; ++x) row.set(x < 8 ? [220, 30, 20] : [20, 30, 220], 1 + x * 3);
    rows.push(row);
  }
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(16, 0);
  ihdr.writeUInt32BE(16, 4);
  ihdr.set([8, 2, 0, 0, 0], 8);
  return Buffer.concat([Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]), pngChunk('IHDR', ihdr), pngChunk('IDAT', deflateSync(Buffer.concat(rows))), pngChunk('IEND', Buffer.alloc(0))]);
}
// A box of sx x sy x sz metres standing on z = 0, in centimetres (scale 0.01).
function boxObj(sx, sy, sz) {
  const [x, y, z] = [sx * 50, sy * 50, sz * 100];
  let s = 'mtllib box.mtl\nusemtl tex\n';
  for (let i = 0; i < 8; ++i) s += `v ${i & 1 ? x : -x} ${i & 2 ? y : -y} ${i & 4 ? z : 0}\n`;
  s += 'vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n';
  for (const f of [[1, 3, 4, 2], [5, 6, 8, 7], [1, 2, 6, 5], [3, 7, 8, 4], [1, 5, 7, 3], [2, 4, 8, 6]]) s += `f ${f[0]}/1 ${f[1]}/2 ${f[2]}/3 ${f[3]}/4\n`;
  return s;
}
// Writes the object's folder dir/<name>/ and returns its path.
function writeBox(dir, name, { height = 0.1, extra = '', withObj = true } = {}) {
  const root = join(dir, name);
  mkdirSync(join(root, 'mesh'), { recursive: true });
  writeFileSync(join(root, `${name}.json`), JSON.stringify({ name, label: name, visual: 'mesh/box.obj', scale: 0.01, mass: 0.25, ...extra }));
  if (withObj) writeFileSync(join(root, 'mesh/box.obj'), boxObj(0.06, 0.04, height));
  writeFileSync(join(root, 'mesh/box.mtl'), 'newmtl tex\nKd 1 1 1\nmap_Kd tex.png\n');
  writeFileSync(join(root, 'mesh/tex.png'), texturePng());
  return root;
}
function tarGz(dir, name) {
  const out = join(dir, `${name}.tar.gz`);
  const r = spawnSync('tar', ['-czf', out, '-C', dir, name], { encoding: 'utf8' });
  if (r.status !== 0) throw new Error(`tar failed: ${r.stderr}`);
  return out;
}

before(async () => {
  work = mkdtempSync(join(tmpdir(), 'grasplab-objects-web-'));
  server = await startServer();
  browser = await launchBrowser();
  page = await (await browser.newContext({ viewport: { width: 1280, height: 1000 } })).newPage();
  errors = watchErrors(page);
  page.on('dialog', (d) => d.accept());
});
after(async () => {
  await browser?.close();
  await server?.stop();
  if (work) rmSync(work, { recursive: true, force: true });
});

async function openObjects() {
  await page.click('nav a:text("Objects")');
  await page.waitForSelector('#object-upload');
}

async function uploadArchive(path) {
  await page.setInputFiles('#object-upload input[name=archive]', path);
  await page.click('#object-upload button[type=submit]');
}

test('a researcher uploads a .tar.gz and sees its preview and properties', async () => {
  await signIn(page, server.base);
  await openObjects();
  writeBox(work, 'crate');
  await uploadArchive(tarGz(work, 'crate'));
  const row = '#objects tr[data-name=crate][data-version="1"]';
  await page.waitForSelector(row, { timeout: 60000 });
  // the preview is a loaded image, not a broken one
  await until('the preview image', async () => page.$eval(`${row} img.object-preview`, (img) => img.complete && img.naturalWidth > 0), 20000);
  assert.equal(await page.$eval(`${row} img.object-preview`, (img) => img.naturalWidth), 256);
  assert.match(await page.textContent(`${row} .object-size`), /6\.0 × 4\.0 × 10\.0 cm/);
  assert.match(await page.textContent(`${row} .object-mass`), /0\.250 kg/);
  assert.ok(Number(await page.textContent(`${row} .object-hulls`)) >= 1);
  assert.match(await page.textContent('#flash'), /Added crate v1/);
  await screenshot(page, 'researcher-objects');
});

test('a folder upload is the next version of the name', async () => {
  const dir = join(work, 'v2');
  const folder = writeBox(dir, 'crate', { height: 0.12 });
  await page.setInputFiles('#object-upload input[name=folder]', folder);
  await page.click('#object-upload button[type=submit]');
  const row = '#objects tr[data-name=crate][data-version="2"]';
  await page.waitForSelector(row, { timeout: 60000 });
  assert.match(await page.textContent(`${row} .object-size`), /× 12\.0 cm/);
  // version 1 is still there, unchanged
  assert.match(await page.textContent('#objects tr[data-name=crate][data-version="1"] .object-size'), /× 10\.0 cm/);
});

test('a broken upload shows the error with its field and the file', async () => {
  const dir = join(work, 'broken');
  writeBox(dir, 'slippery', { extra: { friction: 9 } });
  await uploadArchive(tarGz(dir, 'slippery'));
  await until('the error', async () => (await page.textContent('#upload-error')).includes('refused'), 60000);
  assert.equal(await page.textContent('#upload-error .error-field'), 'friction');
  assert.match(await page.textContent('#upload-error .error-message'), /slippery\.json/);
  await screenshot(page, 'researcher-objects-error');
  // a missing mesh file names it
  const dir2 = join(work, 'broken2');
  writeBox(dir2, 'hollow', { withObj: false });
  await page.reload();
  await page.waitForSelector('#object-upload');
  await uploadArchive(tarGz(dir2, 'hollow'));
  await until('the error', async () => (await page.textContent('#upload-error')).includes('refused'), 60000);
  assert.equal(await page.textContent('#upload-error .error-field'), 'visual');
  assert.match(await page.textContent('#upload-error .error-message'), /mesh\/box\.obj/);
  assert.equal((await page.$$('#objects tr[data-name=hollow], #objects tr[data-name=slippery]')).length, 0);
});

let builtin;
test('an object set of the uploaded box and a built-in object', async () => {
  await page.reload();
  await page.waitForSelector('#new-object-set');
  const crateId = await page.$eval('#objects tr[data-name=crate][data-version="2"]', (tr) => tr.dataset.object);
  builtin = await page.$eval('#new-object-set input[name=builtin]', (i) => i.value);
  await page.fill('#new-object-set input[name=set_name]', 'my-objects');
  await page.check(`#new-object-set input[name=library][value="${crateId}"]`);
  await page.check(`#new-object-set input[name=builtin][value="${builtin}"]`);
  await page.selectOption('#new-object-set select[name=poses]', 'varied');
  await page.click('#new-object-set button[type=submit]');
  const row = '#object-sets tr[data-name=my-objects]';
  await page.waitForSelector(row, { timeout: 30000 });
  assert.match(await page.textContent(`${row} .set-objects`), new RegExp(`crate.*${builtin}`));
  // the set asks for varied resting poses, and the server kept it so
  assert.equal(await page.textContent(`${row} .set-poses`), 'varied');
  // a set name that is a built-in set is refused with its field
  await page.fill('#new-object-set input[name=set_name]', 'default');
  await page.check(`#new-object-set input[name=builtin][value="${builtin}"]`);
  await page.click('#new-object-set button[type=submit]');
  await until('the set error', async () => (await page.textContent('#set-error')).length > 0);
  assert.equal(await page.textContent('#set-error .error-field'), 'name');
  // the object cannot be deleted while the set lists it
  await page.click('#objects tr[data-name=crate][data-version="2"] button.delete-object');
  await until('the refusal', async () => /my-objects/.test(await page.textContent('#flash')));
  assert.ok(await page.$('#objects tr[data-name=crate][data-version="2"]'));
  await screenshot(page, 'researcher-object-sets');
});

test('an environment on the new set', async () => {
  await page.click('nav a:text("Environments")');
  await page.waitForSelector('#new-environment');
  await page.fill('#new-environment input[name=env_name]', 'library-env');
  await page.selectOption('#new-environment select[name=object_set]', 'my-objects');
  await page.fill('#new-environment input[name=seed]', '5');
  await page.click('#new-environment button[type=submit]');
  await page.waitForSelector('td:text("library-env")', { timeout: 30000 });
  const cells = await page.$$eval('tr:has(td:text("library-env")) td', (tds) => tds.map((t) => t.textContent));
  assert.equal(cells[2], 'my-objects');
  await screenshot(page, 'researcher-environment-library-set');
  assert.deepEqual(errors.filter((e) => !/Failed to load resource/.test(e)), []);
});
