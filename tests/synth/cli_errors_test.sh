#!/usr/bin/env bash
# Bad input to svbrdf-synth: each case must exit non-zero with one clear line naming the file and
# the field. usage: cli_errors_test.sh SVBRDF_SYNTH WORK_DIR
set -uo pipefail
synth=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
passed=0 failed=0

# expect_error NAME EXPECTED_SUBSTRING... -- ARGS...
expect_error() {
  local name=$1; shift
  local wants=()
  while [ "$1" != "--" ]; do wants+=("$1"); shift; done
  shift
  local out rc
  out=$("$synth" "$@" --out "$work/out_$name" 2>&1); rc=$?
  local ok=1
  [ $rc -ne 0 ] || { echo "FAIL $name: exit code 0"; ok=0; }
  for w in "${wants[@]}"; do
    grep -qF -- "$w" <<<"$out" || { echo "FAIL $name: message lacks '$w': $out"; ok=0; }
  done
  if [ $ok -eq 1 ]; then echo "ok   $name (exit $rc): $out"; passed=$((passed+1)); else failed=$((failed+1)); fi
}

printf '{"shape": {"type": "blob",,}}' > "$work/malformed.json"
expect_error malformed_json "malformed.json" "not valid JSON" -- --scene "$work/malformed.json"

printf '{"preset": "tiny", "shape": {"type": "ply", "ply_path": "missing.ply"}}' > "$work/missing_mesh.json"
expect_error missing_mesh "missing.ply" "shape.ply_path" -- --scene "$work/missing_mesh.json"

printf '{"preset": "tiny", "materials": {"bases": [{"specular": {"type": "ggx", "roughness": -0.1}}]}}' \
  > "$work/negative_roughness.json"
expect_error negative_roughness "negative_roughness.json" "materials.bases[0].specular.roughness" \
  -- --scene "$work/negative_roughness.json"

printf 'ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
  > "$work/wrong_counts.ply"
printf '{"preset": "tiny", "shape": {"type": "ply", "ply_path": "wrong_counts.ply"}}' > "$work/wrong_counts.json"
expect_error ply_wrong_counts "wrong_counts.ply" "8" -- --scene "$work/wrong_counts.json"

printf '{"preset": "room", "capture": {"photos": 12, "width": 160, "height": 120, "elevation_min_deg": -40}}' \
  > "$work/camera_below_floor.json"
expect_error camera_below_floor "IMG_" "the floor" "capture.elevation_min_deg" \
  -- --scene "$work/camera_below_floor.json"
printf '{"preset": "tiny", "room": {"enabeld": true}}' > "$work/room_typo.json"
expect_error room_typo "room_typo.json" "room.enabeld is not a known field" -- --scene "$work/room_typo.json"

expect_error unknown_preset "unknown preset" "tiny, small, demo, bench, room" -- --preset huge
expect_error missing_scene_file "nowhere.json" -- --scene "$work/nowhere.json"

echo "$passed passed, $failed failed"
[ $failed -eq 0 ]
