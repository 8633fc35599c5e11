#!/usr/bin/env bash
# Integration (slow, ~10 min on 2 cores): the whole first half, ingest -> sfm -> mvs, on the
# simulator's small capture; OUT/init scored against the truth. Thresholds: the cameras' and
# initial geometry's targets, camera_center_err_rel <= 0.005 (as sfm_registers_all.sh) and
# geo_mean_dist_rel <= 0.01 (figures: docs/ACCURACY.md, pipeline_mvs_small).
# usage: mvs_small.sh SYNTH WORKER EVAL WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 eval=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null 2>&1
"$worker" run --photos "$work/capture/photos" --out "$work/out" --stop-after mvs \
  --log-level warn 2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
for stage in ingest sfm mvs; do
  echo "$stage: seconds=$(json "$report" "r['$stage']['seconds']") peak_rss_mb=$(json "$report" "r['$stage']['peak_rss_mb']")"
done
echo "mvs.points=$(json "$report" 'r["mvs"]["points"]') mesh.vertices=$(json "$report" 'r["mesh"]["vertices"]')"
[ "$(json "$report" 'r["sfm"]["registered"]')" = 30 ] || fail "expected 30 registered"
[ "$(json "$report" 'r["mesh"]["vertices"]')" -gt 1000 ] || fail "initial mesh too small"
[ -f "$work/out/init/mesh.ply" ] || fail "OUT/init/mesh.ply missing"
"$eval" --truth "$work/capture/truth" --result "$work/out/init" --json > "$work/eval.json" \
  || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
cam=$(json "$work/eval.json" 'r["camera_center_err_rel"]')
geo=$(json "$work/eval.json" 'r["geo_mean_dist_rel"]')
echo "camera_center_err_rel=$cam geo_mean_dist_rel=$geo"
python3 -c "import sys; sys.exit(0 if $cam <= 0.005 else 1)" || fail "camera_center_err_rel $cam > 0.005"
python3 -c "import sys; sys.exit(0 if $geo <= 0.01 else 1)" || fail "geo_mean_dist_rel $geo > 0.01"
echo "PASS"
