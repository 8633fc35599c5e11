#!/usr/bin/env bash
# Integration: svbrdf-worker --stop-after sfm registers every photo of a simulator preset, and the
# cameras in OUT/init match the truth: camera_center_err_rel <= 0.005 after svbrdf-eval's
# similarity alignment (mean centre error / truth bbox diagonal). Measured: small 0.0046-0.0048
# (320x240 images with ~700 SIFT features each: little margin), demo 0.00056.
# usage: sfm_registers_all.sh SYNTH WORKER EVAL PRESET WORK
source "$(dirname "$0")/common.sh"
synth=$1 worker=$2 eval=$3 preset=$4 work=$5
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
python3 -c "import sys; sys.exit(0 if $err <= 0.005 else 1)" \
  || fail "camera_center_err_rel $err > 0.005"
echo "PASS"
