// Browser-test harness: a real `grasplab serve` on 127.0.0.1 with an
// ephemeral port and a fresh SQLite file (admin created with
// `grasplab admin create-user`, password on stdin), headless Debian Chromium
// through playwright-core, a JSON API client for set-up steps, and
// screenshot artefacts. Every wait is bounded.
import { spawn, spawnSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { createRequire } from 'node:module';

const here = dirname(fileURLToPath(import.meta.url));
export const repoRoot = resolve(here, '../../..');
export const webRoot = process.env.GRASPLAB_WEB_ROOT || join(repoRoot, 'web/dist');
export const artifactsDir = process.env.GRASPLAB_WEB_ARTIFACTS || join(repoRoot, 'build/web-artifacts');
// playwright-core is installed in web/node_modules (web/package.json)
const { chromium } = createRequire(join(repoRoot, 'web/package.json'))('playwright-core');
export const chromiumPath = process.env.CHROMIUM || '/usr/bin/chromium';
export const ADMIN = { username: 'admin', password: 'browser-test-password-1' };

// Runs `grasplab args...` to completion (bounded); throws on failure.
export function runGrasplab(args, timeoutMs = 120000) {
  const r = spawnSync(grasplabBin(), args, { encoding: 'utf8', timeout: timeoutMs });
  if (r.status !== 0) throw new Error(`grasplab ${args.join(' ')} failed (${r.status}): ${r.stderr}`);
  return r.stdout;
}

export function grasplabBin() {
  const bin = process.env.GRASPLAB_BIN;
  if (!bin || !existsSync(bin)) throw new Error(`GRASPLAB_BIN must name the grasplab binary (got ${bin})`);
  return resolve(bin);
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// Polls fn() until it returns a truthy value or timeoutMs passes.
export async function until(what, fn, timeoutMs = 15000, everyMs = 100) {
  const end = Date.now() + timeoutMs;
  let last;
  while (Date.now() < end) {
    try {
      last = await fn();
      if (last) return last;
    } catch (e) {
      last = e;
    }
    await sleep(everyMs);
  }
  throw new Error(`timed out after ${timeoutMs} ms waiting for ${what} (last: ${last instanceof Error ? last.message : JSON.stringify(last)})`);
}

// Starts the server; extraArgs are appended to `grasplab serve`; prepare(db)
// runs after the admin is created and before the server starts (seeding).
export async function startServer(extraArgs = [], prepare = null) {
  const bin = grasplabBin();
  const dir = mkdtempSync(join(tmpdir(), 'grasplab-web-'));
  const db = join(dir, 'grasplab.db');
  const mk = spawnSync(bin, ['admin', 'create-user', '--db', db, '--email', 'admin@example.test', '--username', ADMIN.username, '--role', 'admin'], {
    input: `${ADMIN.password}\n${ADMIN.password}\n`,
    encoding: 'utf8',
    timeout: 60000,
  });
  if (mk.status !== 0) throw new Error(`admin create-user failed: ${mk.stderr}`);
  if (prepare) await prepare(db, bin);
  const proc = spawn(bin, ['serve', '--db', db, '--listen', '127.0.0.1:0', '--web-root', webRoot, '--kdf', 'min', ...extraArgs], { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  let err = '';
  proc.stdout.on('data', (d) => (out += d));
  proc.stderr.on('data', (d) => {
    err += d;
    if (err.length > 200000) err = err.slice(-100000);
  });
  const port = await until('the server to listen', () => {
    if (proc.exitCode != null) throw new Error(`grasplab serve exited ${proc.exitCode}: ${err}`);
    const m = out.match(/listening on https?:\/\/[^:]+:(\d+)/);
    return m && Number(m[1]);
  }, 30000, 50);
  const base = `http://127.0.0.1:${port}`;
  return {
    dir, db, port, base, proc,
    log: () => err,
    async stop() {
      if (proc.exitCode == null) {
        proc.kill('SIGTERM');
        await until('the server to stop', () => proc.exitCode != null || proc.signalCode != null, 15000).catch(() => proc.kill('SIGKILL'));
      }
      rmSync(dir, { recursive: true, force: true });
    },
  };
}

// A small cookie-jar API client (Node's fetch) for set-up and checks.
export class Api {
  constructor(base) {
    this.base = base;
    this.cookie = '';
    this.csrf = '';
  }
  async call(method, path, body) {
    const headers = { Origin: this.base };
    if (this.cookie) headers.Cookie = this.cookie;
    if (method !== 'GET') {
      headers['Content-Type'] = 'application/json';
      if (this.csrf) headers['X-CSRF-Token'] = this.csrf;
    }
    const res = await fetch(this.base + path, { method, headers, body: method === 'GET' ? undefined : JSON.stringify(body ?? {}), redirect: 'manual' });
    const set = res.headers.getSetCookie?.() ?? [];
    for (const c of set) if (c.startsWith('grasplab_session=')) this.cookie = c.split(';')[0];
    const text = await res.text();
    let j = {};
    try {
      j = JSON.parse(text);
    } catch {
      /* not JSON */
    }
    if (j.csrf_token) this.csrf = j.csrf_token;
    if (!res.ok) throw new Error(`${method} ${path} -> ${res.status} ${text.slice(0, 300)}`);
    return j;
  }
  get(p) {
    return this.call('GET', p);
  }
  post(p, b) {
    return this.call('POST', p, b);
  }
  login(u = ADMIN.username, pw = ADMIN.password) {
    return this.post('/api/auth/login', { username: u, password: pw });
  }
}

// extraArgs: more Chromium flags (e.g. --disable-webgl for the browser check's failure)
export async function launchBrowser(extraArgs = []) {
  return chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    args: ['--no-sandbox', '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-dev-shm-usage', ...extraArgs],
    timeout: 60000,
  });
}

export async function screenshot(page, name) {
  mkdirSync(artifactsDir, { recursive: true });
  const path = join(artifactsDir, `${name}.png`);
  await page.screenshot({ path, fullPage: true });
  return path;
}

// Collects page errors so a test can assert there were none.
export function watchErrors(page) {
  const errors = [];
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') errors.push(`console: ${m.text()}`);
  });
  return errors;
}
