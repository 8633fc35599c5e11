#!/usr/bin/env bash
# End-to-end tests of the service with real processes on loopback: svbrdf-server with one local
# worker (`svbrdf-worker serve`, the real pipeline and COLMAP), the simulator's `small` capture
# (30 photos), the `svbrdf` CLI, and svbrdf-eval on the downloaded result.
#   submit  submit --wait --download of the whole pipeline (svbrdf and export included);
#           report.json says ok, 30 photos registered; init/ within the pipeline's small
#           thresholds (camera_center_err_rel <= 0.005, geo_mean_dist_rel <= 0.01:
#           tests/pipeline), result/ within svbrdf_small_full's (tests/svbrdf/CMakeLists.txt:
#           held-out >= 28 dB, albedo_rmse_scaled <= 0.06, B = 2), model.glb downloaded
#           (figures: docs/ACCURACY.md, service_worker_e2e_submit).
#           One photo has a 200-byte name (the API's longest); no COLMAP log is left in TMPDIR.
#   kill9   kill -9 of the worker while COLMAP runs: its COLMAP dies with it, the lease (4 s)
#           expires, the restarted worker runs the job as attempt 2 and it SUCCEEDS.
#   cancel  `svbrdf cancel` while COLMAP runs: within 5 s no colmap process of the job is left,
#           the job is CANCELLED, the worker survives; then the server stops gracefully.
#   server_kill9  kill -9 of the server while COLMAP runs: its worker and COLMAP die with it;
#           restarted on the same data dir, the server loses nothing: the lease expires, attempt 2
#           SUCCEEDS.
#   drain   SIGTERM to the server while COLMAP runs: the worker hands the job back (FailJob,
#           retryable) and exits, the server exits 0 well before the pool's 10 s SIGKILL, no
#           COLMAP is left; restarted, the server runs the job again as attempt 2.
# usage: worker_e2e.sh MODE SERVER CLI SYNTH EVAL WORK
set -euo pipefail
mode=$1 server_bin=$2 cli_bin=$3 synth=$4 eval=$5 work=$6
fail() { echo "FAIL: $*"; [ -f "$work/server.log" ] && tail -30 "$work/server.log"; exit 1; }
json() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }
now() { date +%s.%N; }
since() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$1" "$(now)"; }
command -v colmap > /dev/null || fail "colmap is not on PATH (run deploy/install-deps.sh)"

rm -rf "$work" && mkdir -p "$work/tmp" "$work/data"
server_pid=
stop_server() {
  [ -n "$server_pid" ] || return 0
  kill -TERM "$server_pid" 2> /dev/null || true
  for _ in $(seq 300); do kill -0 "$server_pid" 2> /dev/null || break; sleep 0.1; done
  kill -KILL "$server_pid" 2> /dev/null || true
  wait "$server_pid" 2> /dev/null || true
  server_pid=
}
trap stop_server EXIT

# The worker's COLMAP processes: those working under its scratch dir, $work/tmp (the server's
# coverage runs work in $work/data/coverage).
colmap_pids() {
  local pid
  for pid in $(pgrep -x colmap || true); do
    tr '\0' ' ' < "/proc/$pid/cmdline" 2> /dev/null | grep -q -- "$work/tmp/" && echo "$pid"
  done
  return 0
}
worker_pid() { pgrep -P "$server_pid" -f "svbrdf-worker serve" | head -1 || true; }
job_field() { "$cli_bin" --server "$addr" --token-file "$work/data/admin.token" --json status "$1" \
                > "$work/status.json" && json "$work/status.json" "$2"; }
# wait_for SECONDS WHAT 'CONDITION': evaluates the shell CONDITION every 0.2 s until it holds.
wait_for() {
  local limit=$1 what=$2 condition=$3
  local end=$(( $(date +%s) + limit ))
  until eval "$condition"; do
    [ "$(date +%s)" -lt "$end" ] || fail "timed out after ${limit}s waiting for $what"
    sleep 0.2
  done
}

start_server() {
  rm -f "$work/data/port"
  # TMPDIR: the local worker's scratch dir goes under $work, so its COLMAP processes are ours.
  TMPDIR="$work/tmp" "$server_bin" --data-dir "$work/data" --grpc-listen 127.0.0.1:0 --http-listen 127.0.0.1:0 \
    --port-file "$work/data/port" --local-workers 1 "$@" 2>> "$work/server.log" &
  server_pid=$!
  wait_for 20 "the server's port file" '[ -s "$work/data/port" ]'
  addr=127.0.0.1:$(cat "$work/data/port")
}
cli() { "$cli_bin" --server "$addr" --token-file "$work/data/admin.token" "$@"; }

t0=$(now)
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null 2>&1 \
  || fail "svbrdf-synth failed"
# One photo gets the longest name the API accepts (200 bytes): it must work end to end (fetched as
# NAME.part, registered by COLMAP, rendered as heldout_STEM.png). The truth follows the rename.
long_name="IMG_0007_$(printf 'a%.0s' $(seq 187)).jpg"
[ "${#long_name}" = 200 ] || fail "the long name is ${#long_name} bytes, not 200"
mv "$work/capture/photos/IMG_0007.jpg" "$work/capture/photos/$long_name"
sed -i "s/ IMG_0007\.jpg\$/ $long_name/" "$work/capture/truth/sparse/images.txt"
grep -q " $long_name\$" "$work/capture/truth/sparse/images.txt" || fail "truth rename failed"
photos=("$work"/capture/photos/*)
echo "capture: ${#photos[@]} photos in $(since "$t0") s"

case "$mode" in
submit)
  start_server
  t0=$(now)
  cli submit "${photos[@]}" --name small --wait \
    --download "$work/download" > "$work/submit.out" 2> "$work/submit.err" \
    || { cat "$work/submit.err"; fail "svbrdf submit --wait --download failed"; }
  echo "submit -> SUCCEEDED -> downloaded in $(since "$t0") s"
  id=$(head -1 "$work/submit.out")
  [ "$(job_field "$id" 'r["state"]')" = SUCCEEDED ] || fail "job $id is not SUCCEEDED"
  [ "$(job_field "$id" 'r["attempt"]')" = 1 ] || fail "job $id took more than one attempt"
  grep -q "RUNNING -> SUCCEEDED" "$work/submit.out" || fail "the watch did not see SUCCEEDED"
  grep -q " sfm " "$work/submit.out" || fail "no sfm progress event reached the client"
  # Progress lines are "[SEQ] JOB% STAGE STAGE% message": the job's share never goes back, every
  # stage is one of the job's, and the geometry rounds are the svbrdf stage's.
  awk '/^\[[0-9]+\] +[0-9]+% / {
         pct = $2; sub(/%/, "", pct); stage = $3
         if (stage !~ /^(fetch|ingest|sfm|mvs|svbrdf|export|upload)$/) { print "stage " stage; bad = 1 }
         if (pct + 0 < last) { print "job progress went back: " $0; bad = 1 }
         last = pct + 0; lines++ }
       / round [0-9]+\/[0-9]+: / && $3 != "svbrdf" { print "a geometry round outside svbrdf: " $0; bad = 1 }
       END { if (lines < 10) { print "only " lines " progress lines"; bad = 1 }; exit bad }' \
    "$work/submit.out" || fail "the job's progress is not one forward-only fraction"
  report=$work/download/report.json
  [ -f "$report" ] || fail "report.json not downloaded"
  [ "$(json "$report" 'r["status"]')" = ok ] || fail "report status $(json "$report" 'r["status"]')"
  [ "$(json "$report" 'r["sfm"]["registered"]')" = 30 ] || fail "expected 30 registered photos"
  [ -f "$work/download/init/mesh.ply" ] || fail "init/mesh.ply not downloaded"
  [ "$(json "$report" 'r["mesh"]["vertices"]')" -gt 1000 ] || fail "initial mesh too small"
  [ ! -e "$work/download/sfm" ] || fail "the sfm/ work folder should not be uploaded"
  for f in result/model.glb result/materials.json result/split.json; do
    [ -f "$work/download/$f" ] || fail "$f not downloaded"
  done
  for stage in ingest sfm mvs svbrdf export; do
    echo "$stage: seconds=$(json "$report" "r['$stage']['seconds']")"
  done
  "$eval" --truth "$work/capture/truth" --result "$work/download/init" --json > "$work/eval.json" \
    || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
  cam=$(json "$work/eval.json" 'r["camera_center_err_rel"]')
  geo=$(json "$work/eval.json" 'r["geo_mean_dist_rel"]')
  echo "camera_center_err_rel=$cam geo_mean_dist_rel=$geo"
  python3 -c "import sys; sys.exit(0 if $cam <= 0.005 else 1)" \
    || fail "camera_center_err_rel $cam > 0.005"
  python3 -c "import sys; sys.exit(0 if $geo <= 0.01 else 1)" \
    || fail "geo_mean_dist_rel $geo > 0.01"
  "$eval" --truth "$work/capture/truth" --result "$work/download/result" --json \
    > "$work/eval_result.json" || fail "svbrdf-eval of result/ failed"
  heldout=$(json "$work/eval_result.json" 'r["heldout_psnr_db"]')
  albedo=$(json "$work/eval_result.json" 'r["albedo_rmse_scaled"]')
  bases=$(json "$work/eval_result.json" 'r["bases_result"]')
  echo "result: heldout_psnr_db=$heldout albedo_rmse_scaled=$albedo bases=$bases"
  python3 -c "import sys; sys.exit(0 if $heldout >= 28 else 1)" || fail "heldout_psnr_db $heldout < 28"
  python3 -c "import sys; sys.exit(0 if $albedo <= 0.06 else 1)" || fail "albedo_rmse_scaled $albedo > 0.06"
  [ "$bases" = 2 ] || fail "expected 2 bases, got $bases"
  # COLMAP logs to our captured output, not to a file per run in TMPDIR.
  leftovers=$(find "$work/tmp" -maxdepth 1 -name 'colmap*' | wc -l)
  [ "$leftovers" = 0 ] || fail "$leftovers COLMAP log files left in TMPDIR"
  ;;
kill9)
  start_server --lease-seconds 4
  id=$(cli submit "${photos[@]}" --name kill9 --overrides '{"pipeline": {"stop_after": "sfm"}}' \
         2> "$work/submit.err") || fail "submit failed: $(cat "$work/submit.err")"
  wait_for 180 "COLMAP to start" '[ -n "$(colmap_pids)" ]'
  first=$(worker_pid)
  [ -n "$first" ] || fail "no svbrdf-worker serve child of the server"
  scratch="$work/tmp/svbrdf-worker.local-0.$first"
  [ -d "$scratch" ] || fail "the worker's scratch dir $scratch is missing"
  kill -KILL "$first"
  t0=$(now)
  echo "killed worker $first during COLMAP"
  # Its COLMAP dies with it (no orphan keeps the cores busy).
  orphans() { for pid in $(colmap_pids); do tr '\0' ' ' < "/proc/$pid/cmdline" 2> /dev/null \
                | grep -q -- "$scratch" && echo "$pid"; done; return 0; }
  wait_for 5 "the killed worker's COLMAP to end" '[ -z "$(orphans)" ]'
  wait_for 30 "the job to be leased again (attempt 2)" \
    '[ "$(job_field "$id" "r[\"attempt\"]")" = 2 ]'
  echo "attempt 2 started $(since "$t0") s after the kill"
  [ "$(worker_pid)" != "$first" ] || fail "the worker was not restarted"
  cli watch "$id" > "$work/watch.out" || fail "the job did not succeed: $(tail -5 "$work/watch.out")"
  echo "attempt 2 SUCCEEDED $(since "$t0") s after the kill"
  grep -q "lease expired on attempt 1" "$work/watch.out" || fail "no lease-expiry event"
  [ "$(job_field "$id" 'r["state"]')" = SUCCEEDED ] || fail "job $id is not SUCCEEDED"
  [ "$(job_field "$id" 'r["attempt"]')" = 2 ] || fail "expected attempt 2"
  cli download "$id" "$work/download" 2> /dev/null || fail "download failed"
  [ "$(json "$work/download/report.json" 'r["sfm"]["registered"]')" = 30 ] \
    || fail "attempt 2's report does not register 30 photos"
  ;;
cancel)
  start_server
  id=$(cli submit "${photos[@]}" --name cancel 2> "$work/submit.err") \
    || fail "submit failed: $(cat "$work/submit.err")"
  wait_for 180 "COLMAP to start" '[ -n "$(colmap_pids)" ]'
  worker=$(worker_pid)
  echo "COLMAP running: $(colmap_pids | tr '\n' ' ')"
  t0=$(now)
  cli cancel "$id" > /dev/null || fail "svbrdf cancel failed"
  wait_for 5 "every colmap process of the job to end" '[ -z "$(colmap_pids)" ]'
  echo "no colmap process left $(since "$t0") s after the cancel"
  [ "$(job_field "$id" 'r["state"]')" = CANCELLED ] || fail "job $id is not CANCELLED"
  sleep 1
  [ "$(worker_pid)" = "$worker" ] || fail "the worker did not survive the cancel"
  [ -z "$(ls "$work/tmp/svbrdf-worker.local-0.$worker")" ] \
    || fail "the cancelled job's scratch folder was not removed"
  cli download "$id" "$work/download" > /dev/null 2>&1 || true
  [ -z "$(ls -A "$work/download" 2> /dev/null)" ] || fail "a cancelled job got artifacts"
  t0=$(now)
  kill -TERM "$server_pid"
  code=0
  wait "$server_pid" || code=$?
  server_pid=
  echo "server stopped in $(since "$t0") s (exit $code)"
  [ "$code" = 0 ] || fail "svbrdf-server exited $code on SIGTERM"
  [ -z "$(pgrep -f "svbrdf-worker serve.*$work" || true)" ] || fail "a worker outlived the server"
  ;;
server_kill9)
  start_server --lease-seconds 4
  id=$(cli submit "${photos[@]}" --name server-kill9 \
         --overrides '{"pipeline": {"stop_after": "sfm"}}' 2> "$work/submit.err") \
    || fail "submit failed: $(cat "$work/submit.err")"
  wait_for 180 "COLMAP to start" '[ -n "$(colmap_pids)" ]'
  kill -KILL "$server_pid"
  wait "$server_pid" 2> /dev/null || true
  server_pid=
  t0=$(now)
  echo "killed the server during COLMAP"
  # Its local worker and that worker's COLMAP die with it.
  wait_for 5 "the worker and its COLMAP to end" \
    '[ -z "$(colmap_pids)" ] && [ -z "$(pgrep -f "svbrdf-worker serve.*$work" || true)" ]'
  start_server --lease-seconds 4
  [ "$(job_field "$id" 'r["state"]')" = RUNNING ] || fail "after the restart the job should be RUNNING"
  wait_for 30 "the expired lease to give attempt 2" '[ "$(job_field "$id" "r[\"attempt\"]")" = 2 ]'
  echo "attempt 2 started $(since "$t0") s after the kill"
  cli watch "$id" > "$work/watch.out" || fail "the job did not succeed: $(tail -5 "$work/watch.out")"
  echo "attempt 2 SUCCEEDED $(since "$t0") s after the kill"
  [ "$(job_field "$id" 'r["photo_count"]')" = 30 ] || fail "photos lost in the restart"
  cli download "$id" "$work/download" 2> /dev/null || fail "download failed"
  [ "$(json "$work/download/report.json" 'r["sfm"]["registered"]')" = 30 ] \
    || fail "attempt 2's report does not register 30 photos"
  ;;
drain)
  start_server
  id=$(cli submit "${photos[@]}" --name drain --overrides '{"pipeline": {"stop_after": "sfm"}}' \
         2> "$work/submit.err") || fail "submit failed: $(cat "$work/submit.err")"
  wait_for 180 "COLMAP to start" '[ -n "$(colmap_pids)" ]'
  # SIGTERM to the server: the pool sends SIGTERM to the worker, which hands the job back.
  t0=$(now)
  kill -TERM "$server_pid"
  code=0
  wait "$server_pid" || code=$?
  server_pid=
  stop_s=$(since "$t0")
  echo "server with a running job stopped in $stop_s s (exit $code)"
  [ "$code" = 0 ] || fail "svbrdf-server exited $code on SIGTERM"
  python3 -c "import sys; sys.exit(0 if $stop_s < 9 else 1)" \
    || fail "the drain took $stop_s s: the worker was SIGKILLed instead of draining"
  [ -z "$(colmap_pids)" ] || fail "COLMAP outlived the drained worker"
  grep -q "worker local-0 stopping: 1 leases, 0 completed, 1 failed" "$work/server.log" \
    || fail "the worker did not hand the job back"
  # Restarted, the server gives the job to a new worker as attempt 2 at once (no lease expiry).
  start_server
  [ "$(job_field "$id" 'r["attempt"]')" = 1 ] || fail "expected attempt 1 before the restart"
  wait_for 30 "attempt 2 to start" '[ "$(job_field "$id" "r[\"attempt\"]")" = 2 ]'
  cli logs "$id" > "$work/logs.out" &
  logs_pid=$!
  sleep 1
  kill "$logs_pid" 2> /dev/null || true
  grep -q "stopped (drain)" "$work/logs.out" || fail "the job's log lacks the drain reason"
  grep -q "RUNNING -> QUEUED" "$work/logs.out" || fail "the drained job was not re-queued"
  cli cancel "$id" > /dev/null
  ;;
*)
  fail "unknown mode $mode"
  ;;
esac
echo "PASS"
