#!/usr/bin/env bash
# Bad input: photos of two unrelated objects mixed (20 of the small blob, renamed A_*, and 12 of
# a concave shape with another seed, renamed B_*). SfM keeps the larger set; the other photos are
# listed as unregistered.
# usage: two_objects.sh SYNTH WORKER SCENE_B WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 scene_b=$3 work=$4
rm -rf "$work" && mkdir -p "$work/photos"
"$synth" --preset small --photos 20 --out "$work/a" --log-level warn > /dev/null
"$synth" --scene "$scene_b" --out "$work/b" --log-level warn > /dev/null
for f in "$work"/a/photos/*; do cp "$f" "$work/photos/A_$(basename "$f")"; done
for f in "$work"/b/photos/*; do cp "$f" "$work/photos/B_$(basename "$f")"; done
[ "$(ls "$work/photos" | wc -l)" = 32 ] || fail "expected 20 + 12 photos"
"$worker" run --photos "$work/photos" --out "$work/out" --stop-after sfm --log-level warn \
  2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
echo "registered=$(json "$report" 'r["sfm"]["registered"]') total=$(json "$report" 'r["sfm"]["total"]')" \
     "models=$(json "$report" 'r["sfm"]["models"]')"
echo "unregistered: $(json "$report" '" ".join(r["sfm"]["unregistered"])')"
names=$(awk '!/^#/ && NF == 10 {print $10}' "$work/out/init/sparse/images.txt")
a_registered=$(echo "$names" | grep -c '^A_' || true)
b_registered=$(echo "$names" | grep -c '^B_' || true)
echo "A registered: $a_registered of 20; B registered: $b_registered of 12"
[ "$b_registered" = 0 ] || fail "photos of the smaller set were registered with the larger one"
# At least 15 of the 20: 20 photos around the object are 18 degrees apart, and COLMAP leaves a
# few of them out, even with looser mapper thresholds (figures: docs/ACCURACY.md,
# pipeline_two_objects).
[ "$a_registered" -ge 15 ] || fail "only $a_registered of the 20 photos of the larger set registered"
[ "$(json "$report" 'sum(1 for n in r["sfm"]["unregistered"] if n.startswith("B_"))')" = 12 ] \
  || fail "the 12 photos of the other object should be listed as unregistered"
json "$report" '" ".join(r["warnings"])' | grep -q "could not be registered" \
  || fail "a warning should name the unregistered photos"
echo "PASS"
