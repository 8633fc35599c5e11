#!/usr/bin/env bash
# Integration test of the mvs stage on the simulator's `small` capture with the TRUE cameras
# (truth/sparse), so that it does not depend on SfM: COLMAP only triangulates SIFT matches with the
# poses held fixed (point_triangulator), which gives the sparse points that neighbour selection,
# depth ranges and the sparse-only baseline use. Then mvs_tool builds the dense mesh and the
# baseline, and svbrdf-eval compares both with the true mesh.
#
# Asserts: dense geo_mean_dist_rel <= 0.01 (the initial-geometry target, docs/ACCURACY.md) and
# dense < sparse baseline.
# usage: mvs_small.sh SVBRDF_SYNTH MVS_TOOL SVBRDF_EVAL WORK_DIR [PRESET]
set -euo pipefail
synth=$1 mvs_tool=$2 eval=$3 work=$4 preset=${5:-small}
for tool in colmap sqlite3; do
  command -v "$tool" >/dev/null || { echo "FAIL: $tool is not on PATH (run deploy/install-deps.sh)"; exit 1; }
done
rm -rf "$work" && mkdir -p "$work/known" "$work/tri" "$work/sparse_tri"
"$synth" --preset "$preset" --out "$work/capture" --log-level warn > "$work/synth.log" 2>&1
cap=$work/capture

# SIFT features and matches of the photos (CPU), then triangulation with the true poses.
colmap feature_extractor --database_path "$work/db.db" --image_path "$cap/photos" \
  --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_RADIAL \
  --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2 > "$work/features.log" 2>&1
colmap exhaustive_matcher --database_path "$work/db.db" --SiftMatching.use_gpu 0 \
  --SiftMatching.num_threads 2 > "$work/matching.log" 2>&1
# COLMAP 3.8's point_triangulator pairs the known model with the database by image id: renumber
# the true images.txt with the database's ids (same names).
sqlite3 -separator ' ' "$work/db.db" "SELECT name, image_id FROM images" > "$work/ids.txt"
awk 'NR == FNR { id[$1] = $2; next }
     /^#/ { next }
     { if (++line % 2 == 1) { $1 = id[$10]; print; print "" } }' \
  "$work/ids.txt" "$cap/truth/sparse/images.txt" > "$work/known/images.txt"
cp "$cap/truth/sparse/cameras.txt" "$work/known/cameras.txt"
: > "$work/known/points3D.txt"
colmap point_triangulator --database_path "$work/db.db" --image_path "$cap/photos" \
  --input_path "$work/known" --output_path "$work/tri" --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_principal_point 0 --Mapper.ba_refine_extra_params 0 \
  > "$work/triangulation.log" 2>&1
colmap model_converter --input_path "$work/tri" --output_path "$work/sparse_tri" \
  --output_type TXT > /dev/null 2>&1
points=$(grep -vc '^#' "$work/sparse_tri/points3D.txt" || true)
echo "triangulated $points sparse points with the true poses"

start=$(date +%s)
"$mvs_tool" --sparse "$work/sparse_tri" --images "$cap/photos" --out "$work/dense" \
  --baseline "$work/sparse_baseline" --quiet > "$work/mvs.json" 2> "$work/mvs.log" \
  || { echo "FAIL: mvs_tool failed:"; cat "$work/mvs.log"; exit 1; }
echo "mvs_tool: $(( $(date +%s) - start )) s; $(tr -d '\n ' < "$work/mvs.json")"

figure() {  # figure JSON_FILE KEY -> number
  sed -n "s/^ *\"$2\": *\([-0-9.eE+]*\).*/\1/p" "$1" | head -1
}
"$eval" --truth "$cap/truth" --result "$work/dense" --json > "$work/eval_dense.json"
"$eval" --truth "$cap/truth" --result "$work/sparse_baseline" --json > "$work/eval_sparse.json"
dense=$(figure "$work/eval_dense.json" geo_mean_dist_rel)
sparse=$(figure "$work/eval_sparse.json" geo_mean_dist_rel)
echo "preset=$preset geo_mean_dist_rel dense=$dense sparse_baseline=$sparse" \
     "(p95 dense=$(figure "$work/eval_dense.json" geo_p95_dist_rel)" \
     "sparse=$(figure "$work/eval_sparse.json" geo_p95_dist_rel))"
[ -n "$dense" ] && [ -n "$sparse" ] || { echo "FAIL: no geo_mean_dist_rel in svbrdf-eval's output"; exit 1; }
awk -v d="$dense" 'BEGIN { exit !(d <= 0.01) }' || { echo "FAIL: dense geo_mean_dist_rel $dense > 0.01"; exit 1; }
awk -v d="$dense" -v s="$sparse" 'BEGIN { exit !(d < s) }' \
  || { echo "FAIL: dense ($dense) is not better than the sparse baseline ($sparse)"; exit 1; }
echo "PASS: dense mesh within 1% of the bbox diagonal and better than the sparse-points baseline"
