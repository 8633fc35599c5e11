#!/usr/bin/env bash
# Integration test: simulate the tiny capture, export its truth with svbrdf-export (held-out
# panels for two photos named in a split.json), then run the Khronos glTF validator (npm
# gltf-validator, installed into tests/export/validator by `npm ci`) on model.glb and require
# 0 errors. Skips (exit 77) only when node is not installed.
# Usage: export_validate_test.sh SVBRDF_EXPORT SVBRDF_SYNTH WORK_DIR
set -euo pipefail
export_bin=$1 synth_bin=$2 work=$3
here=$(cd "$(dirname "$0")" && pwd)

if ! command -v node >/dev/null 2>&1; then
  echo "SKIP: node is not installed (apt-get install nodejs npm); the glTF validator needs it"
  exit 77
fi
# flock: tests/svbrdf/svbrdf_small.sh may be installing it at the same time.
flock "$here/validator/package.json" sh -c "
  if [ ! -d '$here/validator/node_modules/gltf-validator' ]; then
    echo 'installing gltf-validator into $here/validator (npm ci)'
    cd '$here/validator' && npm ci --no-audit --no-fund >/dev/null
  fi"

rm -rf "$work" && mkdir -p "$work"
# A missing model directory: exit code 1 and a message naming it.
if "$export_bin" --model "$work/no-such-model" --out "$work/x" 2>"$work/missing.err"; then
  echo "FAIL: svbrdf-export accepted a missing model directory"
  exit 1
fi
grep -q "no-such-model" "$work/missing.err" ||
  { echo "FAIL: the error does not name the directory:"; cat "$work/missing.err"; exit 1; }

"$synth_bin" --preset tiny --out "$work/capture" >"$work/synth.log" 2>&1
cat >"$work/split.json" <<'JSON'
{"train": ["IMG_0001.jpg"], "test": ["IMG_0003.jpg", "IMG_0008.jpg"]}
JSON
start=$(date +%s%N)
"$export_bin" --model "$work/capture/truth" --out "$work/out" --photos "$work/capture/photos" \
  --split "$work/split.json" --atlas-size 512 --render-width 160 --light-frames 4 \
  --env-samples 16 >"$work/summary.json" 2>"$work/export.log"
end=$(date +%s%N)
echo "svbrdf-export took $(( (end - start) / 1000000 )) ms"

for f in model.glb obj/model.obj obj/model.mtl obj/base_color.png obj/metallic_roughness.png \
         obj/normal.png renders/heldout_IMG_0003.png renders/heldout_IMG_0008.png \
         renders/light_00.png renders/light_03.png renders/sky.png; do
  [ -s "$work/out/$f" ] || { echo "FAIL: $f missing or empty"; exit 1; }
done

# The held-out panels: both photos compared, render within the noise of the photo (the unit
# test Export.TinyCaptureHeldOutRendersMatchThePhotos explains the 0.06 bound).
node -e '
  const s = JSON.parse(require("fs").readFileSync(process.argv[1], "utf8"));
  if (s.held_out.length !== 2) { console.log("FAIL: held-out panels:", s.held_out.length); process.exit(1); }
  for (const h of s.held_out) {
    console.log(`held-out ${h.photo}: rmse ${h.rmse.toFixed(4)}, saturated ${h.saturated_fraction.toFixed(3)}`);
    if (!(h.rmse < 0.06)) { console.log("FAIL: rmse too large"); process.exit(1); }
  }' "$work/summary.json"

node "$here/validator/validate.js" "$work/out/model.glb" --json "$work/validator.json" \
  | tee "$work/validator.txt"
echo "validator: $(tail -n 1 "$work/validator.txt")"
