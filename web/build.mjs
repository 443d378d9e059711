// Builds the pages into dist/: bundles src/participant.js, src/researcher.js
// and the frame worker with esbuild (three.js included, no CDN), copies the
// HTML pages and the stylesheet. Writes only files whose bytes changed, so a
// rebuild without changes leaves dist/ (and the server's ETags) as they are.
import { build } from 'esbuild';
import { mkdir, readFile, writeFile, readdir } from 'node:fs/promises';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const root = dirname(fileURLToPath(import.meta.url));
const dist = join(root, 'dist');
const minify = process.argv.includes('--dev') ? false : true;

async function writeIfChanged(path, bytes) {
  try {
    const old = await readFile(path);
    if (Buffer.compare(old, Buffer.from(bytes)) === 0) return false;
  } catch {
    /* new file */
  }
  await mkdir(dirname(path), { recursive: true });
  await writeFile(path, bytes);
  return true;
}

const result = await build({
  entryPoints: {
    participant: join(root, 'src/participant.js'),
    researcher: join(root, 'src/researcher.js'),
    frame_worker: join(root, 'src/frame_worker.js'),
  },
  bundle: true,
  format: 'esm',
  target: ['chrome100', 'firefox100'],
  minify,
  sourcemap: 'linked',
  outdir: join(dist, 'assets'),
  write: false,
  logLevel: 'warning',
  legalComments: 'linked',
});
let changed = 0;
for (const f of result.outputFiles) changed += await writeIfChanged(f.path, f.contents);
for (const name of await readdir(join(root, 'src/pages')))
  changed += await writeIfChanged(join(dist, name), await readFile(join(root, 'src/pages', name)));
changed += await writeIfChanged(join(dist, 'assets/style.css'), await readFile(join(root, 'src/style.css')));
console.log(`web build: ${changed} file(s) updated in ${dist}`);
