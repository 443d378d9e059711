#!/usr/bin/env bash
# The main job on a fresh machine: installs what is missing, builds the
# grasplab binary, creates the SQLite database with an admin account and a
# seeded demo study (first run only), starts the server on localhost and
# prints the URLs to open. Ctrl-C stops it.
#   deploy/run.sh                 serve on 127.0.0.1:8080
#   GRASPLAB_PORT=9000 deploy/run.sh
#   GRASPLAB_DATA=dir       where the database lives (default out/)
#   GRASPLAB_BUILD_DIR=dir  build directory (default build/)
set -euo pipefail
cd "$(dirname "$0")/.."
port=${GRASPLAB_PORT:-8080}
data=${GRASPLAB_DATA:-out}
base="http://127.0.0.1:${port}"

deploy/install-deps.sh
apt_missing=()
for tool in curl python3; do command -v "$tool" >/dev/null || apt_missing+=("$tool"); done
if ((${#apt_missing[@]})); then
  ${SUDO:-$( [[ $(id -u) -ne 0 ]] && echo sudo )} apt-get install -y -q "${apt_missing[@]}"
fi

build=${GRASPLAB_BUILD_DIR:-build}
echo "== build ($build) =="
cmake -S . -B "$build" -G Ninja >/dev/null
cmake --build "$build" -j "$(nproc)" --target grasplab
bin=$build/server/grasplab
echo "== web pages (web/dist) =="
deploy/build-web.sh

mkdir -p "$data"
chmod 700 "$data"
db="$data/grasplab.db"
first_run=0
if [[ ! -f "$db" ]]; then
  first_run=1
  password=$(python3 -c 'import secrets; print(secrets.token_urlsafe(18))')
  printf '%s\n' "$password" > "$data/admin-password.txt"
  chmod 600 "$data/admin-password.txt"
  printf '%s\n%s\n' "$password" "$password" |
    "$bin" admin create-user --db "$db" --email admin@localhost --username admin --role admin
fi

"$bin" serve --db "$db" --listen "127.0.0.1:${port}" --web-root web/dist &
server=$!
trap 'kill $server 2>/dev/null; wait $server 2>/dev/null' EXIT INT TERM
for _ in $(seq 1 100); do
  curl -fsS "$base/healthz" >/dev/null 2>&1 && break
  sleep 0.1
done

if ((first_run)); then
  echo "== seeding the demo study =="
  jar="$data/.admin-cookies"
  login=$(curl -fsS -c "$jar" -H "Origin: $base" -H 'Content-Type: application/json' \
    -d "{\"username\":\"admin\",\"password\":\"$(cat "$data/admin-password.txt")\"}" "$base/api/auth/login")
  csrf=$(python3 -c 'import json,sys; print(json.load(sys.stdin)["csrf_token"])' <<<"$login")
  post() {
    curl -fsS -b "$jar" -H "Origin: $base" -H "X-CSRF-Token: $csrf" \
      -H 'Content-Type: application/json' -d "$2" "$base$1"
  }
  study=$(post /api/studies '{"name":"Demo: crowd grasp demonstrations","description":"Pick up as many objects as you can, name them and place them in the highlighted section.","status":"active","anonymous_allowed":true,"repeatable":true}')
  study_id=$(python3 -c 'import json,sys; print(json.load(sys.stdin)["study"]["id"])' <<<"$study")
  post /api/environments '{"name":"lab-1","object_set":"default","seed":7}' >/dev/null
  links=$(post "/api/studies/$study_id/links" '{"count":5}')
  python3 -c 'import json,sys; [print(l["path"]) for l in json.load(sys.stdin)["links"]]' <<<"$links" \
    > "$data/demo-links.txt"
  rm -f "$jar"
fi

echo
echo "grasplab is running at $base/"
echo "  health:           $base/healthz"
echo "  metrics:          $base/metrics"
echo "  researcher pages: $base/researcher.html  (admin / $(cat "$data/admin-password.txt"))"
if [[ -f "$data/demo-links.txt" ]]; then
  echo "  one-time participant links of the demo study:"
  sed "s|^|    $base|" "$data/demo-links.txt"
fi
echo "Ctrl-C stops the server; the database is $db"
wait $server
