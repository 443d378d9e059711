#!/usr/bin/env bash
# deploy/systemd/grasplab@.service passes `systemd-analyze verify` with no
# complaint (unknown keys, bad values, a missing executable all print one):
# its ExecStart is pointed at the binary just built, for an instance
# "node-a". Exit 77 (skipped) when systemd-analyze is not installed.
#   tests/deploy/systemd_unit_test.sh SOURCE_DIR GRASPLAB_BINARY
set -euo pipefail
src=$1
bin=$2
command -v systemd-analyze >/dev/null || { echo "systemd-analyze missing: skipped"; exit 77; }
dir=$(mktemp -d "${TMPDIR:-/tmp}/grasplab_unit_XXXXXX")
trap 'rm -rf "$dir"' EXIT
sed "s#/usr/local/bin/grasplab#$bin#" "$src/deploy/systemd/grasplab@.service" > "$dir/grasplab@node-a.service"
grep -q "^ExecStart=$bin serve --config /etc/grasplab/%i.json$" "$dir/grasplab@node-a.service" ||
  { echo "ExecStart is not 'grasplab serve --config /etc/grasplab/%i.json'"; exit 1; }
out=$(cd "$dir" && systemd-analyze verify --man=no ./grasplab@node-a.service 2>&1) || {
  echo "$out"; exit 1; }
if [[ -n "$out" ]]; then
  echo "systemd-analyze verify complained:"; echo "$out"; exit 1
fi
# the options that keep the node unprivileged are there
for key in User=grasplab NoNewPrivileges=yes ProtectSystem=strict CapabilityBoundingSet= Restart=on-failure; do
  grep -qx "$key" "$dir/grasplab@node-a.service" || { echo "missing $key"; exit 1; }
done
echo "grasplab@.service verified"
