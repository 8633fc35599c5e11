#!/usr/bin/env bash
# svbrdf-worker's command line: --help lists every stage option with its default, usage errors
# exit 2, pipeline failures exit 1 with report.json written, SIGTERM cancels a run (COLMAP's
# process group included) and the report says "cancelled". No real COLMAP: a stand-in script.
# usage: cli.sh SYNTH WORKER WORK
set -euo pipefail
fail() { echo "FAIL: $*"; exit 1; }
json() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }
synth=$1 worker=$2 work=$3
rm -rf "$work" && mkdir -p "$work"

help=$("$worker" run --help)
for option in "--ingest.min_photos INT=8" "--ingest.max_megapixels FLOAT=100" \
              "--sfm.num_threads INT=2" "--sfm.exhaustive_max_photos INT=60" "--stop-after" \
              "--cameras" "--mesh" "--config"; do
  grep -q -- "$option" <<< "$help" || fail "--help lacks $option"
done

expect_exit() {  # expect_exit CODE WHAT COMMAND...
  local want=$1 what=$2; shift 2
  set +e; "$@" > "$work/out.txt" 2>&1; local got=$?; set -e
  [ "$got" = "$want" ] || { cat "$work/out.txt"; fail "$what: exit $got, expected $want"; }
}
expect_exit 2 "unknown flag" "$worker" run --photos x --out y --no-such-flag
expect_exit 2 "missing --out" "$worker" run --photos x
expect_exit 2 "bad --stop-after" "$worker" run --photos x --out y --stop-after poisson
grep -q "ingest, sfm, mvs, svbrdf" "$work/out.txt" || fail "--stop-after error should list stages"
expect_exit 2 "bad option value" "$worker" run --photos x --out y --ingest.min_photos 0
grep -q "ingest.min_photos" "$work/out.txt" || fail "bad value error should name the field"
echo '{"ingest": {"min_foto": 3}}' > "$work/bad.json"
expect_exit 2 "unknown config key" "$worker" run --photos x --out y --config "$work/bad.json"
grep -q "ingest.min_foto" "$work/out.txt" || fail "config error should name the key"
expect_exit 1 "missing photo folder" "$worker" run --photos "$work/none" --out "$work/o1"
[ -f "$work/o1/report.json" ] || fail "no report.json after a failure"

# A config file applies, the command line overrides it: 12 tiny (160x120) photos are rejected
# with min_size_px 200 (config) but accepted with 100 (command line).
"$synth" --preset tiny --out "$work/tiny" --log-level warn > /dev/null 2>&1
echo '{"ingest": {"min_size_px": 200, "min_photos": 5}}' > "$work/cfg.json"
expect_exit 1 "tiny photos with the config" "$worker" run --photos "$work/tiny/photos" \
  --out "$work/o2" --config "$work/cfg.json" --stop-after ingest
[ "$(json "$work/o2/report.json" 'len(r["rejected"])')" = 12 ] || fail "config not applied"
expect_exit 0 "tiny photos, overridden" "$worker" run --photos "$work/tiny/photos" \
  --out "$work/o3" --config "$work/cfg.json" --ingest.min_size_px 100 --stop-after ingest
[ "$(json "$work/o3/report.json" 'r["ingest"]["accepted"]')" = 12 ] || fail "override not applied"

# SIGTERM during a (stand-in) COLMAP step: exit 1, report "cancelled", the child is gone.
cat > "$work/slow-colmap" <<'SH'
#!/bin/sh
echo $$ > "$(dirname "$0")/colmap.pid"
sleep 60
SH
chmod +x "$work/slow-colmap"
"$worker" run --photos "$work/tiny/photos" --out "$work/o4" --ingest.min_size_px 100 \
  --sfm.colmap_binary "$work/slow-colmap" > "$work/o4.txt" 2>&1 &
pid=$!
for _ in $(seq 100); do [ -f "$work/colmap.pid" ] && break; sleep 0.1; done
[ -f "$work/colmap.pid" ] || fail "the stand-in colmap never started"
kill -TERM "$pid"
set +e; wait "$pid"; code=$?; set -e
[ "$code" = 1 ] || { cat "$work/o4.txt"; fail "cancelled run: exit $code, expected 1"; }
[ "$(json "$work/o4/report.json" 'r["status"]')" = cancelled ] || fail "report should say cancelled"
sleep 0.5
if kill -0 "$(cat "$work/colmap.pid")" 2>/dev/null; then fail "COLMAP's process outlived the cancel"; fi
echo "PASS"
