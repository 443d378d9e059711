#!/usr/bin/env bash
# Builds the web pages into web/dist (served by `grasplab serve --web-root web/dist`).
# Runs `npm ci` only when web/node_modules is missing or older than the
# committed lockfile (a stamp holds the lockfile's hash), then the esbuild
# bundle, which rewrites only changed files. Idempotent; ~1 s when nothing changed.
# Only the npm registry is used; playwright-core never downloads a browser
# (the browser tests use Debian's /usr/bin/chromium).
set -euo pipefail
cd "$(dirname "$0")/../web"
export PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1
command -v npm >/dev/null || { echo "build-web: npm is missing (deploy/install-deps.sh installs nodejs and npm)" >&2; exit 1; }
lock_hash=$(sha256sum package-lock.json | cut -d' ' -f1)
stamp=node_modules/.grasplab-lock-sha256
if [[ ! -f $stamp || $(cat "$stamp") != "$lock_hash" ]]; then
  echo "== npm ci (web) =="
  npm ci --no-audit --no-fund --loglevel=error
  printf '%s\n' "$lock_hash" > "$stamp"
fi
node build.mjs
