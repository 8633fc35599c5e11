#!/usr/bin/env bash
# Bad input: 6 photos of a textureless white sphere. SfM finds nothing to match: the run fails
# (non-zero exit) with the overlap/texture message, and report.json says so. ingest.min_photos is
# lowered to 5 so that SfM, not the photo count, is what fails.
# usage: textureless.sh SYNTH WORKER SCENE WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 scene=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
"$synth" --scene "$scene" --out "$work/capture" --log-level warn > /dev/null
[ "$(ls "$work/capture/photos" | wc -l)" = 6 ] || fail "the scene should give 6 photos"
set +e
"$worker" run --photos "$work/capture/photos" --out "$work/out" --ingest.min_photos 5 \
  --log-level warn 2> "$work/worker.err"
code=$?
set -e
tail -2 "$work/worker.err"
[ "$code" = 1 ] || fail "exit code $code, expected 1"
grep -q "photos could be matched: take photos with more overlap (about 70%) and more texture" \
  "$work/worker.err" || fail "stderr lacks the overlap/texture message"
report=$work/out/report.json
[ -f "$report" ] || fail "report.json not written"
[ "$(json "$report" 'r["status"]')" = failed ] || fail "report status should be failed"
[ "$(json "$report" 'r["failed_stage"]')" = sfm ] || fail "report failed_stage should be sfm"
json "$report" 'r["error"]' | grep -q "more overlap" || fail "report error lacks the message"
echo "PASS"
