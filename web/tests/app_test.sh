#!/usr/bin/env bash
# The web app end to end (app_test.mjs says what it checks): the simulator's `small` capture, a
# real svbrdf-server serving the built app with one local worker (the real pipeline and COLMAP),
# and Debian's Chromium driven by playwright-core.
# usage: app_test.sh SERVER SYNTH WEB_DIR WORK
set -euo pipefail
server_bin=$1 synth=$2 web_dir=$3 work=$4
here=$(cd "$(dirname "$0")" && pwd)
fail() { echo "FAIL: $*"; [ -f "$work/server.log" ] && tail -20 "$work/server.log"; exit 1; }
[ -x /usr/bin/chromium ] || fail "/usr/bin/chromium is missing (run deploy/install-deps.sh)"
[ -d "$here/../node_modules/playwright-core" ] || fail "web/node_modules is missing (run deploy/install-deps.sh)"
[ -f "$web_dir/index.html" ] || fail "the web app is not built in $web_dir (cmake --build)"

rm -rf "$work" && mkdir -p "$work/tmp" "$work/shots"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null
TMPDIR="$work/tmp" "$server_bin" --data-dir "$work/data" --grpc-listen 127.0.0.1:0 \
  --http-listen 127.0.0.1:0 --http-port-file "$work/http_port" --web-dir "$web_dir" \
  --local-workers 1 --log-level info 2> "$work/server.log" &
server_pid=$!
trap 'kill -TERM $server_pid 2> /dev/null || true; wait $server_pid 2> /dev/null || true' EXIT
for _ in $(seq 200); do [ -s "$work/http_port" ] && break; sleep 0.05; done
[ -s "$work/http_port" ] || fail "the server did not start"
HOME="$work" node "$here/app_test.mjs" "http://127.0.0.1:$(cat "$work/http_port")" \
  "$(cat "$work/data/admin.token")" "$work/capture/photos" "$work/shots" || fail "app_test.mjs"
echo "PASS"
