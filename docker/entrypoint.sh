#!/bin/sh
# Starts clusterbake-server on 0.0.0.0:8080 with the cache in /var/cache/clusterbake. Arguments
# that start with '-' are added to the server's flags (a later flag wins, e.g. --workers 2 or
# --port 9000); anything else is run as a command instead (e.g. `clusterbake sample ...`).
set -eu

case "${1:-}" in
    ""|-*) ;;
    *) exec "$@" ;;
esac

if [ -n "${CLUSTERBAKE_TOKEN:-}" ]; then
    set -- --token "$CLUSTERBAKE_TOKEN" "$@"
else
    # An empty variable means no token; don't let the server see it at all.
    unset CLUSTERBAKE_TOKEN 2>/dev/null || true
fi

exec /usr/local/bin/clusterbake-server \
    --host 0.0.0.0 --port 8080 --cache-dir /var/cache/clusterbake "$@"
