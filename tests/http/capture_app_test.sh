#!/usr/bin/env bash
# The capture app's flow against a real svbrdf-server with one local worker (the real pipeline
# and COLMAP): the simulator's `small` capture uploaded one photo at a time with tus-js-client,
# each photo's verdict and the coverage summaries read from the job's SSE stream, a blurred and a
# dark photo and a text file named .jpg flagged on arrival, the dark shot retaken, the back third
# of the walk-around named as missing until it comes, the job run to SUCCEEDED (stopped after mvs)
# (tus_client/capture_app.js says what it checks).
# usage: capture_app_test.sh SERVER SYNTH WORK
set -euo pipefail
server_bin=$1 synth=$2 work=$3
here=$(cd "$(dirname "$0")" && pwd)
fail() { echo "FAIL: $*"; [ -f "$work/server.log" ] && tail -20 "$work/server.log"; exit 1; }
command -v node > /dev/null || fail "node is not installed (run deploy/install-deps.sh)"
command -v oiiotool > /dev/null || fail "oiiotool is not installed (run deploy/install-deps.sh)"
[ -d "$here/tus_client/node_modules/tus-js-client" ] \
  || fail "tus-js-client is not installed in $here/tus_client (run deploy/install-deps.sh)"

rm -rf "$work" && mkdir -p "$work/tmp"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null
# A flash that did not fire: a near-black frame of the capture's size; a shaken shot (a 13 px
# blur: blur score 0.76 against 0.25 for the photo itself); and a text file.
oiiotool "$work/capture/photos/IMG_0001.jpg" --mulc 0.002 -o "$work/dark.jpg"
oiiotool "$work/capture/photos/IMG_0005.jpg" --blur 13x13 -o "$work/blurred.jpg"
echo "notes from the shoot, not a photo" > "$work/notes.txt"
TMPDIR="$work/tmp" "$server_bin" --data-dir "$work/data" --grpc-listen 127.0.0.1:0 \
  --http-listen 127.0.0.1:0 --http-port-file "$work/http_port" --local-workers 1 \
  --log-level info 2> "$work/server.log" &
server_pid=$!
trap 'kill -TERM $server_pid 2> /dev/null || true; wait $server_pid 2> /dev/null || true' EXIT
for _ in $(seq 200); do [ -s "$work/http_port" ] && break; sleep 0.05; done
[ -s "$work/http_port" ] || fail "the server did not start"
node "$here/tus_client/capture_app.js" "http://127.0.0.1:$(cat "$work/http_port")" \
  "$(cat "$work/data/admin.token")" "$work/capture/photos" "$work/dark.jpg" "$work/blurred.jpg" \
  "$work/notes.txt" \
  || fail "capture_app.js"
echo "PASS"
