#!/usr/bin/env bash
# Renders deploy/nginx/grasplab.conf with the GRASPLAB_* values from the
# environment: replaces only those names, so nginx's own $variables stay.
#   GRASPLAB_SERVER_NAME=lab.example.org GRASPLAB_TLS_CERT=... GRASPLAB_TLS_KEY=... \
#     deploy/nginx/render.sh > /etc/nginx/sites-available/grasplab
# Defaults: server name _, ports 80 / 443, upstream 127.0.0.1:8080.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
export GRASPLAB_SERVER_NAME=${GRASPLAB_SERVER_NAME:-_}
export GRASPLAB_HTTP_PORT=${GRASPLAB_HTTP_PORT:-80}
export GRASPLAB_HTTPS_PORT=${GRASPLAB_HTTPS_PORT:-443}
export GRASPLAB_UPSTREAM=${GRASPLAB_UPSTREAM:-127.0.0.1:8080}
for v in GRASPLAB_TLS_CERT GRASPLAB_TLS_KEY; do
  [[ -n "${!v:-}" ]] || { echo "render.sh: set $v (a PEM file path)" >&2; exit 2; }
done
command -v envsubst >/dev/null || { echo "render.sh: envsubst is missing (Debian: gettext-base)" >&2; exit 1; }
envsubst '${GRASPLAB_SERVER_NAME} ${GRASPLAB_HTTP_PORT} ${GRASPLAB_HTTPS_PORT} ${GRASPLAB_UPSTREAM} ${GRASPLAB_TLS_CERT} ${GRASPLAB_TLS_KEY}' \
  < "$here/grasplab.conf"
