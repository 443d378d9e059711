#!/usr/bin/env bash
# All web tests: the page build, unit tests of the page code (node's test
# runner), and the browser tests (playwright-core driving Debian's headless
# Chromium against a real `grasplab serve` on 127.0.0.1, port 0, fresh
# database). Screenshots go to build/web-artifacts (GRASPLAB_WEB_ARTIFACTS).
#   tests/web/run.sh build/server/grasplab            everything
#   GRASPLAB_WEB_ONLY=unit tests/web/run.sh BIN       unit tests only
#   GRASPLAB_SERVE_ARGS="--sim-speed 2" ...           extra flags for grasplab serve
# Exit code 0 = all passed.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-${GRASPLAB_BIN:-}}
[[ -n "$bin" ]] || { echo "usage: tests/web/run.sh <grasplab-binary>" >&2; exit 2; }
export GRASPLAB_BIN=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")
export GRASPLAB_WEB_ARTIFACTS=${GRASPLAB_WEB_ARTIFACTS:-$root/build/web-artifacts}
export CHROMIUM=${CHROMIUM:-/usr/bin/chromium}

"$root/deploy/build-web.sh"
cd "$root"
echo "== web unit tests =="
node --test tests/web/unit/*.test.mjs
[[ "${GRASPLAB_WEB_ONLY:-}" == unit ]] && exit 0
[[ -x "$CHROMIUM" ]] || { echo "tests/web/run.sh: $CHROMIUM is missing (deploy/install-deps.sh installs chromium)" >&2; exit 1; }
echo "== web browser tests (artefacts in $GRASPLAB_WEB_ARTIFACTS) =="
# one file at a time: each starts its own server and browser (2 cores);
# a file that hangs is stopped after 7 minutes
failed=0
files=(tests/web/researcher.test.mjs tests/web/objects.test.mjs tests/web/learning.test.mjs tests/web/crowd.test.mjs
  tests/web/platforms.test.mjs tests/web/journey.test.mjs tests/web/nginx.test.mjs
  tests/web/slownet.test.mjs)
for f in "${files[@]}"; do
  echo "-- $f"
  timeout --signal=TERM --kill-after=20 420 node --test "$f" || failed=1
done
exit $failed
