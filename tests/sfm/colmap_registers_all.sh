#!/usr/bin/env bash
# Integration test: the real COLMAP binary (CPU flags) registers every photo of a simulated
# capture, i.e. the simulator's images are good enough for real structure from motion.
# usage: colmap_registers_all.sh SVBRDF_SYNTH PRESET WORK_DIR
set -euo pipefail
synth=$1 preset=$2 work=$3
command -v colmap >/dev/null || { echo "FAIL: colmap is not on PATH (run deploy/install-deps.sh)"; exit 1; }
rm -rf "$work" && mkdir -p "$work/sparse"
"$synth" --preset "$preset" --out "$work/capture" --log-level warn
photos=$(ls "$work/capture/photos" | wc -l)
colmap feature_extractor --database_path "$work/db.db" --image_path "$work/capture/photos" \
  --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2 \
  > "$work/features.log" 2>&1
colmap exhaustive_matcher --database_path "$work/db.db" --SiftMatching.use_gpu 0 \
  --SiftMatching.num_threads 2 > "$work/matching.log" 2>&1
colmap mapper --database_path "$work/db.db" --image_path "$work/capture/photos" \
  --output_path "$work/sparse" --Mapper.num_threads 2 > "$work/mapper.log" 2>&1
best=0 best_dir=""
for model in "$work"/sparse/*/; do
  [ -f "$model/images.bin" ] || continue
  txt="$model/txt" && mkdir -p "$txt"
  colmap model_converter --input_path "$model" --output_path "$txt" --output_type TXT >/dev/null 2>&1
  n=$(grep -v '^#' "$txt/images.txt" | awk 'NF>0' | awk 'NR%2==1' | wc -l)
  if [ "$n" -gt "$best" ]; then best=$n best_dir=$model; fi
done
models=$(ls -d "$work"/sparse/*/ 2>/dev/null | wc -l)
echo "preset=$preset photos=$photos models=$models registered=$best (largest model $best_dir)"
if [ "$best" -ne "$photos" ]; then
  echo "FAIL: COLMAP registered $best of $photos photos; see $work/mapper.log"
  exit 1
fi
echo "PASS: all $photos photos registered"
