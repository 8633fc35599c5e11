#!/usr/bin/env bash
# Bad input: 30 good photos plus a 0-byte file, a text file named .jpg and a PNG whose header
# claims 100000 x 100000 pixels. The run goes on (SfM registers the 30) and report.json lists the
# three with their reasons.
# usage: bad_files.sh SYNTH WORKER WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null
photos=$work/capture/photos
: > "$photos/IMG_9001.jpg"
echo "these are my notes, not a photo" > "$photos/IMG_9002.jpg"
claiming_png "$photos/IMG_9003.png" 100000 100000
"$worker" run --photos "$photos" --out "$work/out" --stop-after sfm --log-level warn \
  2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
json "$report" '"\n".join(x["name"] + ": " + x["reason"] for x in r["rejected"])'
[ "$(json "$report" 'len(r["rejected"])')" = 3 ] || fail "expected 3 rejected photos"
reason() { json "$report" "[x['reason'] for x in r['rejected'] if x['name'] == '$1'][0]"; }
reason IMG_9001.jpg | grep -q "0 bytes" || fail "IMG_9001.jpg: reason should say 0 bytes"
reason IMG_9002.jpg | grep -q "not a readable image" || fail "IMG_9002.jpg: reason should say not readable"
reason IMG_9003.png | grep -q "100000 x 100000" || fail "IMG_9003.png: reason should give the claimed size"
[ "$(json "$report" 'r["ingest"]["accepted"]')" = 30 ] || fail "expected 30 accepted photos"
[ "$(json "$report" 'r["sfm"]["registered"]')" = 30 ] || fail "expected 30 registered photos"
grep -q "IMG_9003.png: rejected" "$work/worker.err" || fail "rejections should be logged"
echo "PASS"
