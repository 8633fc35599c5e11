#!/usr/bin/env bash
# Starts svbrdf-server (no local workers) on a fresh data dir and runs load_benchmark against it
# (load_benchmark.cc says what it does and reports); the extra arguments go to load_benchmark.
# usage: load_test.sh SERVER_BIN LOAD_BIN WORK [--watchers N --uploaders N --seconds S ...]
set -euo pipefail
server_bin=$1 load_bin=$2 work=$3
shift 3
rm -rf "$work" && mkdir -p "$work/data"
"$server_bin" --data-dir "$work/data" --grpc-listen 127.0.0.1:0 --http-listen 127.0.0.1:0 --port-file "$work/data/port" \
  --local-workers 0 --log-level warn 2> "$work/server.log" &
server_pid=$!
trap 'kill -TERM $server_pid 2> /dev/null || true; wait $server_pid 2> /dev/null || true' EXIT
for _ in $(seq 200); do [ -s "$work/data/port" ] && break; sleep 0.05; done
[ -s "$work/data/port" ] || { echo "FAIL: svbrdf-server did not start"; cat "$work/server.log"; exit 1; }
"$load_bin" --server "127.0.0.1:$(cat "$work/data/port")" --token-file "$work/data/admin.token" \
  --worker-token-file "$work/data/worker.token" --server-pid "$server_pid" "$@"
