#!/usr/bin/env bash
# Integration: svbrdf-worker registers all 30 photos of the simulator's small capture, and the
# cameras match the truth: camera_center_err_rel <= 0.005 after svbrdf-eval's similarity
# alignment (mean centre error / truth bbox diagonal; measured 0.004-0.0048 on this capture,
# limited by 320x240 images with ~700 SIFT features each).
# usage: sfm_small.sh SYNTH WORKER EVAL WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 eval=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null
"$worker" run --photos "$work/capture/photos" --out "$work/out" --stop-after sfm \
  --log-level warn 2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
registered=$(json "$report" 'r["sfm"]["registered"]')
total=$(json "$report" 'r["sfm"]["total"]')
echo "registered=$registered total=$total reproj_err_px=$(json "$report" 'r["sfm"]["reproj_err_px"]')" \
     "sfm_seconds=$(json "$report" 'r["sfm"]["seconds"]')"
[ "$registered" = 30 ] && [ "$total" = 30 ] || fail "registered $registered of $total, expected 30 of 30"
[ -f "$work/out/init/sparse/images.txt" ] || fail "OUT/init/sparse is missing"
"$eval" --truth "$work/capture/truth" --result "$work/out/init" --json > "$work/eval.json" \
  || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
err=$(json "$work/eval.json" 'r["camera_center_err_rel"]')
matched=$(json "$work/eval.json" 'r["matched_images"]')
echo "camera_center_err_rel=$err matched_images=$matched"
[ "$matched" = 30 ] || fail "svbrdf-eval matched $matched images by name, expected 30"
python3 -c "import sys; sys.exit(0 if $err <= 0.005 else 1)" \
  || fail "camera_center_err_rel $err > 0.005"
echo "PASS"
