// The lab behind a real nginx (Debian's) with deploy/nginx/grasplab.conf:
// TLS termination with a throwaway self-signed certificate, plain HTTP
// redirected, the API through the proxy (login with the browser's Origin,
// Secure cookies from X-Forwarded-Proto, the client address the node logs),
// and a participant in a real browser whose WebSocket runs through nginx.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, spawnSync } from 'node:child_process';
import { mkdtempSync, writeFileSync, readFileSync, rmSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { startServer, launchBrowser, screenshot, until, Api, repoRoot } from './lib/harness.mjs';
import * as P from './lib/participant_steps.mjs';

// the certificate is our own throwaway one
process.env.NODE_TLS_REJECT_UNAUTHORIZED = '0';
const NGINX = process.env.NGINX || '/usr/sbin/nginx';

let server;
let browser;
let nginx;
let dir;
let httpsBase;
let httpPort;

const freePort = () =>
  new Promise((res, rej) => {
    const s = createServer();
    s.once('error', rej);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => res(port));
    });
  });

before(async () => {
  server = await startServer(['--trusted-proxy', '127.0.0.1']);
  dir = mkdtempSync(join(tmpdir(), 'grasplab-nginx-'));
  const cert = join(dir, 'cert.pem');
  const key = join(dir, 'key.pem');
  const ssl = spawnSync('openssl', ['req', '-x509', '-newkey', 'rsa:2048', '-nodes', '-days', '1', '-subj', '/CN=127.0.0.1', '-keyout', key, '-out', cert], { encoding: 'utf8' });
  assert.equal(ssl.status, 0, `openssl: ${ssl.stderr}`);
  httpPort = await freePort();
  const httpsPort = await freePort();
  const site = spawnSync('bash', [join(repoRoot, 'deploy/nginx/render.sh')], {
    encoding: 'utf8',
    env: { ...process.env, GRASPLAB_SERVER_NAME: '127.0.0.1', GRASPLAB_HTTP_PORT: `127.0.0.1:${httpPort}`, GRASPLAB_HTTPS_PORT: `127.0.0.1:${httpsPort}`, GRASPLAB_UPSTREAM: `127.0.0.1:${server.port}`, GRASPLAB_TLS_CERT: cert, GRASPLAB_TLS_KEY: key },
  });
  assert.equal(site.status, 0, site.stderr);
  // the ports are host:port here (loopback); the redirect names the port
  writeFileSync(join(dir, 'grasplab.conf'), site.stdout.replace(`https://$host:127.0.0.1:${httpsPort}`, `https://$host:${httpsPort}`));
  const asRoot = process.getuid?.() === 0;
  writeFileSync(
    join(dir, 'nginx.conf'),
    `${asRoot ? 'user root;\n' : ''}daemon off;
worker_processes 1;
pid ${dir}/nginx.pid;
error_log ${dir}/error.log info;
events { worker_connections 256; }
http {
  access_log ${dir}/access.log;
  client_body_temp_path ${dir}/body;
  proxy_temp_path ${dir}/proxy;
  fastcgi_temp_path ${dir}/fastcgi;
  uwsgi_temp_path ${dir}/uwsgi;
  scgi_temp_path ${dir}/scgi;
  include ${dir}/grasplab.conf;
}
`,
  );
  const check = spawnSync(NGINX, ['-t', '-p', dir, '-c', join(dir, 'nginx.conf')], { encoding: 'utf8' });
  assert.equal(check.status, 0, `nginx -t: ${check.stderr}`);
  nginx = spawn(NGINX, ['-p', dir, '-c', join(dir, 'nginx.conf')], { stdio: ['ignore', 'ignore', 'pipe'] });
  httpsBase = `https://127.0.0.1:${httpsPort}`;
  await until('nginx to answer', async () => (await fetch(`${httpsBase}/healthz`).catch(() => null))?.status === 200, 20000, 100);
  browser = await launchBrowser();
});

after(async () => {
  await browser?.close();
  if (nginx && nginx.exitCode == null) {
    nginx.kill('SIGQUIT');
    await until('nginx to stop', () => nginx.exitCode != null || nginx.signalCode != null, 10000).catch(() => nginx.kill('SIGKILL'));
  }
  if (dir && process.env.GRASPLAB_WEB_KEEP_LOG) console.log(readFileSync(join(dir, 'error.log'), 'utf8'));
  if (dir) rmSync(dir, { recursive: true, force: true });
  await server?.stop();
});

test('plain HTTP is redirected to https; the API works through nginx with Secure cookies', async () => {
  const r = await fetch(`http://127.0.0.1:${httpPort}/researcher.html?x=1`, { redirect: 'manual' });
  assert.equal(r.status, 308);
  assert.equal(r.headers.get('location'), `${httpsBase}/researcher.html?x=1`);

  // a login as the browser would send it (Origin = the public address)
  const api = new Api(httpsBase);
  const res = await fetch(`${httpsBase}/api/auth/login`, {
    method: 'POST',
    headers: { Origin: httpsBase, 'Content-Type': 'application/json' },
    body: JSON.stringify({ username: 'admin', password: 'browser-test-password-1' }),
  });
  assert.equal(res.status, 200, await res.clone().text());
  const cookie = res.headers.getSetCookie().find((c) => c.startsWith('grasplab_session='));
  assert.ok(cookie, 'a session cookie');
  assert.match(cookie, /; Secure/, 'behind TLS termination the cookie is Secure (X-Forwarded-Proto from a trusted proxy)');
  // the node logs the client and the proxy it came through
  await until('the log line', () => /127\.0\.0\.1 via 127\.0\.0\.1 POST \/api\/auth\/login/.test(server.log()), 5000);

  await api.login();
  const envs = await api.get('/api/environments');
  assert.ok(Array.isArray(envs.environments));
  // a state-changing request with a foreign Origin is still refused through the proxy
  const foreign = await fetch(`${httpsBase}/api/environments`, {
    method: 'POST',
    headers: { Origin: 'https://evil.example', 'Content-Type': 'application/json', Cookie: api.cookie, 'X-CSRF-Token': api.csrf },
    body: JSON.stringify({ name: 'x', seed: 1 }),
  });
  assert.equal(foreign.status, 403);
});

test('a participant behind nginx: the page over https, the live session over the proxied WebSocket', async () => {
  const api = new Api(httpsBase);
  await api.login();
  await api.post('/api/environments', { name: 'behind-nginx', seed: 5 });
  const { study } = await api.post('/api/studies', { name: 'through nginx', session_length_s: 300, anonymous_allowed: true, status: 'active', platform: 'generic' });
  const { open_path: openPath } = await api.post(`/api/studies/${study.id}/open-link`, {});
  const ctx = await browser.newContext({ viewport: { width: 1280, height: 900 }, ignoreHTTPSErrors: true });
  const page = await ctx.newPage();
  await page.goto(`${httpsBase}${openPath}?pid=nginx-worker-1`);
  await P.readAndCloseInstructions(page);
  await P.waitForLive(page);
  assert.match(await P.gl(page, 'location.protocol'), /https/);
  // commands go up and frames come down through nginx
  const before = await P.gl(page, 'g.stats.cameraFrames');
  await page.focus('#camera');
  await page.keyboard.press('ArrowLeft');
  await until('a frame after a head step', async () => (await P.gl(page, 'g.stats.cameraFrames')) > before, 15000);
  await screenshot(page, 'nginx-participant');
  await ctx.close();
  // nginx logs a request when it ends: the WebSocket's when the page closed
  await until('the WebSocket upgrade in nginx\'s access log', () => /"GET \/ws[^"]*HTTP\/1\.1" 101/.test(readFileSync(join(dir, 'access.log'), 'utf8')), 10000);
});
