#!/usr/bin/env bash
# The main job end to end on embedded defaults, on a fresh Debian 12 machine: installs the
# packages, builds, starts svbrdf-server with one local worker (`svbrdf-worker serve`), simulates
# the `demo` capture (40 flash photos of a known object), submits it with the `svbrdf` CLI, waits
# for the job, downloads its result, scores it against the simulator's truth with svbrdf-eval and
# stops the server.
#   deploy/run-demo.sh [OUT_DIR]     (default: out/demo)
#   SVBRDF_BIN=build-x/bin deploy/run-demo.sh   uses those binaries: no install, no build
# OUT_DIR afterwards:
#   photos/ truth/     the capture and its ground truth (a native model)
#   report.json        the pipeline's report (per-stage seconds and memory, SfM figures, ...)
#   init/ result/      the downloaded result: cameras + initial mesh; the fitted SVBRDF model
#                      (result/model.glb, result/obj/, result/renders/ from the export stage)
#   eval.json          svbrdf-eval of result/ (or init/ when the job stopped before svbrdf)
#   server/            the server's data dir (jobs.db, blobs, tokens) and server.log
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo}
bin=${SVBRDF_BIN:-}
if [ -z "$bin" ]; then
  bash deploy/install-deps.sh
  cmake --preset release
  cmake --build --preset release
  bin=./build/bin
fi

rm -rf "$out"
mkdir -p "$out/server"
"$bin/svbrdf-synth" --preset demo --out "$out"

# The server on a free loopback port (the port is written to server/port), one local worker.
"$bin/svbrdf-server" --data-dir "$out/server" --grpc-listen 127.0.0.1:0 --http-listen 127.0.0.1:0 \
  --port-file "$out/server/port" --local-workers 1 2> "$out/server/server.log" &
server_pid=$!
stop_server() {
  kill -TERM "$server_pid" 2> /dev/null || return 0
  wait "$server_pid" 2> /dev/null || true
}
trap stop_server EXIT
for _ in $(seq 200); do [ -s "$out/server/port" ] && break; sleep 0.1; done
[ -s "$out/server/port" ] || { tail -20 "$out/server/server.log"; echo "svbrdf-server did not start"; exit 1; }
server=127.0.0.1:$(cat "$out/server/port")
echo "svbrdf-server on $server (log: $out/server/server.log)"

start=$(date +%s)
"$bin/svbrdf" --server "$server" --token-file "$out/server/admin.token" \
  submit "$out"/photos/* --name demo --wait --download "$out"
echo "job done in $(( $(date +%s) - start )) s; result downloaded into $out/"

model=$out/result
[ -f "$model/materials.json" ] || model=$out/init
"$bin/svbrdf-eval" --truth "$out/truth" --result "$model" --json > "$out/eval.json"
python3 - "$out/eval.json" "$model" << 'PY'
import json, sys
figures = json.load(open(sys.argv[1]))
print(f"svbrdf-eval of {sys.argv[2]} against the truth:")
for key, value in figures.items():
    if isinstance(value, (int, float)):
        print(f"  {key:32s} {value:.6g}")
PY
stop_server
trap - EXIT
echo "photos: $out/photos   truth: $out/truth   result: $model   report: $out/report.json" \
     "  evaluation: $out/eval.json"
