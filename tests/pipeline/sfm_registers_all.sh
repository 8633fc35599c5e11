#!/usr/bin/env bash
# Integration: svbrdf-worker --stop-after sfm registers every photo of a simulator preset, and the
# cameras in OUT/init match the truth: camera_center_err_rel <= MAX_ERR after svbrdf-eval's
# similarity alignment (mean centre error / truth bbox diagonal). Limit: the cameras' target,
# 0.005, above the runs' spread (COLMAP's mapper is not deterministic; figures: docs/ACCURACY.md,
# pipeline_sfm_small).
# usage: sfm_registers_all.sh SYNTH WORKER EVAL PRESET WORK MAX_ERR
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 eval=$3 preset=$4 work=$5 max_err=${6:-0.005}
rm -rf "$work" && mkdir -p "$work"
"$synth" --preset "$preset" --out "$work/capture" --log-level warn > /dev/null 2>&1
photos=$(ls "$work/capture/photos" | wc -l)
"$worker" run --photos "$work/capture/photos" --out "$work/out" --stop-after sfm \
  --log-level warn 2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
registered=$(json "$report" 'r["sfm"]["registered"]')
total=$(json "$report" 'r["sfm"]["total"]')
echo "registered=$registered total=$total reproj_err_px=$(json "$report" 'r["sfm"]["reproj_err_px"]')" \
     "sfm_seconds=$(json "$report" 'r["sfm"]["seconds"]')"
[ "$registered" = "$photos" ] && [ "$total" = "$photos" ] \
  || fail "registered $registered of $total, expected $photos of $photos"
[ -f "$work/out/init/sparse/images.txt" ] || fail "OUT/init/sparse is missing"
"$eval" --truth "$work/capture/truth" --result "$work/out/init" --json > "$work/eval.json" \
  || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
err=$(json "$work/eval.json" 'r["camera_center_err_rel"]')
matched=$(json "$work/eval.json" 'r["matched_images"]')
echo "camera_center_err_rel=$err matched_images=$matched"
[ "$matched" = "$photos" ] || fail "svbrdf-eval matched $matched images by name, expected $photos"
python3 -c "import sys; sys.exit(0 if $err <= $max_err else 1)" \
  || fail "camera_center_err_rel $err > $max_err"
echo "PASS"
