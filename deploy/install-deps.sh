#!/usr/bin/env bash
# Installs the Debian 12 packages grasplab needs to build, test and run.
# Idempotent: packages already present are skipped, so a second run is quick.
# Needs root (or sudo) only when something is missing.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  # a fast linker (CMakeLists.txt uses it when present: links 4-5x faster)
  mold
  # libraries named in the README's dependency table
  libboost1.74-dev libsqlite3-dev libpcl-dev libeigen3-dev libbullet-dev
  libosmesa6-dev libturbojpeg0-dev libassimp-dev libpng-dev libsodium-dev nlohmann-json3-dev
  libssl-dev libgtest-dev libgmock-dev zlib1g-dev libpq-dev
  # libarchive: reading uploaded object archives (.zip, .tar.gz) with limits
  libarchive-dev
  # PostgreSQL 15: the second storage backend; its tests start a throwaway
  # cluster with initdb/pg_ctl from /usr/lib/postgresql/15/bin
  postgresql
  # the database shell (used by tests for PRAGMA integrity_check) and tools
  sqlite3
  # PCL's command-line tools: the import tests convert clouds with them
  pcl-tools
  # the browser for the web tests, and Node.js for the page build
  chromium nodejs npm
  # the front door of a lab (deploy/nginx/grasplab.conf): the web tests run
  # a real nginx with it; envsubst renders the template, openssl makes the
  # test's throwaway certificate
  nginx gettext-base openssl
  # systemd-analyze checks deploy/systemd/grasplab@.service (tests/deploy)
  systemd
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# nodejs/npm may come from outside Debian's archive (a newer Node in
# /usr/local); accept an existing node + npm on PATH.
if command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1; then
  filtered=()
  for p in "${missing[@]}"; do
    [[ "$p" == nodejs || "$p" == npm ]] || filtered+=("$p")
  done
  missing=("${filtered[@]+"${filtered[@]}"}")
fi

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
