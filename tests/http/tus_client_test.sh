#!/usr/bin/env bash
# tus-js-client itself (npm, under node) uploads the simulator's `small` capture (30 photos) to a
# real svbrdf-server over HTTP, with the first photo cut at 40% and resumed from the server's
# offset; every photo must arrive complete with its file's sha256 and the job must commit
# (tus_client/tus_upload.js says what it checks).
# usage: tus_client_test.sh SERVER SYNTH WORK
set -euo pipefail
server_bin=$1 synth=$2 work=$3
here=$(cd "$(dirname "$0")" && pwd)
fail() { echo "FAIL: $*"; [ -f "$work/server.log" ] && tail -20 "$work/server.log"; exit 1; }
command -v node > /dev/null || fail "node is not installed (run deploy/install-deps.sh)"
[ -d "$here/tus_client/node_modules/tus-js-client" ] \
  || fail "tus-js-client is not installed in $here/tus_client (run deploy/install-deps.sh)"

rm -rf "$work" && mkdir -p "$work"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null
"$server_bin" --data-dir "$work/data" --grpc-listen 127.0.0.1:0 --http-listen 127.0.0.1:0 \
  --http-port-file "$work/http_port" --local-workers 0 --log-level warn 2> "$work/server.log" &
server_pid=$!
trap 'kill -TERM $server_pid 2> /dev/null || true; wait $server_pid 2> /dev/null || true' EXIT
for _ in $(seq 200); do [ -s "$work/http_port" ] && break; sleep 0.05; done
[ -s "$work/http_port" ] || fail "the server did not start"
node "$here/tus_client/tus_upload.js" "http://127.0.0.1:$(cat "$work/http_port")" \
  "$(cat "$work/data/admin.token")" "$work/capture/photos" || fail "tus_upload.js"
echo "PASS"
