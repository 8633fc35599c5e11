#!/usr/bin/env bash
# Integration: the svbrdf stage through `svbrdf-worker run` on the simulator's `small` capture,
# then svbrdf-eval of OUT/result against the truth.
#   MODE=given: true cameras, mesh and flash (--cameras/--mesh/--flash), so only the material fit
#               is measured (~1 min);
#   MODE=full:  the whole pipeline from the photos (SfM, MVS, svbrdf; ~5 min, label slow).
# Thresholds (set in tests/svbrdf/CMakeLists.txt; figures: docs/ACCURACY.md) are looser than the
# `demo` targets because small's photos are 320x240: the 4 mm material detail is 4 pixels wide,
# and even the TRUE bases fitted with true normals leave a weight error of 0.07 RMS
# (svbrdf_fit_check), which caps the albedo and relighting figures.
# MODE=full also requires the refined geometry to beat the initial mesh by the demo target's 25%
# (<= 0.75 x its geo_mean_dist_rel).
# usage: svbrdf_small.sh SYNTH WORKER EVAL WORK MODE MIN_HELDOUT_DB MIN_NOVEL_DB MAX_ALBEDO
#        MAX_NORMAL_DEG MAX_LOBE
set -euo pipefail
synth=$1 worker=$2 eval=$3 work=$4 mode=$5
min_heldout=$6 min_novel=$7 max_albedo=$8 max_normal=$9 max_lobe=${10}
fail() { echo "FAIL: $*"; exit 1; }
json() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }
rm -rf "$work" && mkdir -p "$work"
"$synth" --preset small --out "$work/capture" --log-level warn > /dev/null 2>&1
truth=$work/capture/truth
given=()
if [ "$mode" = given ]; then
  given=(--cameras "$truth/sparse" --mesh "$truth/mesh.ply" --flash "$truth/flash.json")
fi
"$worker" run --photos "$work/capture/photos" --out "$work/out" "${given[@]}" --log-level warn \
  2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
for stage in ingest sfm mvs svbrdf; do
  echo "$stage: seconds=$(json "$report" "r['$stage']['seconds']")" \
       "peak_rss_mb=$(json "$report" "r['$stage']['peak_rss_mb']")"
done
json "$report" '"\n".join("round %d iteration %d: train %.5f test %.5f%s" % (i["round"], i["iteration"], i["train_rmse"], i["test_rmse"], " (best)" if i["best"] else "") for i in r["svbrdf"]["iterations"])'
json "$report" '"\n".join("B=%d held-out %.5f" % (t["bases"], t["test_rmse"]) for t in r["svbrdf"]["bases_trials"])'
for f in mesh.ply materials.json flash.json split.json sparse/images.txt; do
  [ -f "$work/out/result/$f" ] || fail "OUT/result/$f missing"
done
# The held-out error falls over the first iterations; in every round (outer loop) the flagged
# best iteration has the lowest test RMSE, and nothing runs after the first rise; the rounds
# stop at the first that is not better (or at the last allowed).
python3 - "$report" <<'PY' || fail "the iteration table breaks the stopping rule (see above)"
import json, sys
s = json.load(open(sys.argv[1]))["svbrdf"]
rows, rounds = s["iterations"], s["geometry_rounds"]
r0 = [i for i in rows if i["round"] == 0]
assert r0[1]["test_rmse"] < r0[0]["test_rmse"], "test RMSE did not fall from iteration 1 to 2"
for g in rounds:
    mine = [i for i in rows if i["round"] == g["round"]]
    best = [i for i in mine if i["best"]]
    assert len(best) == 1 and best[0]["test_rmse"] == min(i["test_rmse"] for i in mine), g
    low = 1e300
    for k, i in enumerate(mine):
        if i["test_rmse"] >= low:
            assert k == len(mine) - 1, f"round {g['round']} went on after its test RMSE rose"
        low = min(low, i["test_rmse"])
# Rounds are ranked by the held-out photos rendered over one set of pixels (test_rmse_rendered):
# a round is kept exactly when it renders them better than the last kept one.
assert all(g["kept"] for g in rounds[1:-1]), "a round ran after one that was not better"
best = rounds[0]["test_rmse_rendered"]
for g in rounds[1:]:
    assert bool(g["kept"]) == (g["test_rmse_rendered"] < best), g
    best = min(best, g["test_rmse_rendered"])
print("rounds:", ", ".join("%d: rendered test %.5f (samples %.5f)%s" % (g["round"], g["test_rmse_rendered"], g["test_rmse"], "" if g["round"] == 0 or g["kept"] else " (not better: stop)") for g in rounds))
PY
"$eval" --truth "$truth" --result "$work/out/result" --json > "$work/eval.json" \
  || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
"$eval" --truth "$truth" --result "$work/out/result" 2>/dev/null || true
check() {  # check KEY OP LIMIT
  local value
  value=$(json "$work/eval.json" "r['$1']")
  python3 -c "import sys; sys.exit(0 if $value $2 $3 else 1)" || fail "$1 = $value, needs $2 $3"
  echo "ok: $1 = $value ($2 $3)"
}
check bases_result == "$(json "$work/eval.json" 'r["bases_truth"]')"
check heldout_psnr_db '>=' "$min_heldout"
check novel_light_psnr_db '>=' "$min_novel"
check albedo_rmse_scaled '<=' "$max_albedo"
check normal_err_deg_mean '<=' "$max_normal"
check lobe_err_rel '<=' "$max_lobe"
if [ "$mode" = full ]; then
  # Geometry refinement (Poisson from the fitted shading normals) beats the initial MVS mesh.
  "$eval" --truth "$truth" --result "$work/out/init" --json > "$work/eval_init.json" \
    || fail "svbrdf-eval of OUT/init failed"
  geo_init=$(json "$work/eval_init.json" 'r["geo_mean_dist_rel"]')
  echo "initial mesh: geo_mean_dist_rel = $geo_init"
  json "$report" '"\n".join("geometry round %d: %d vertices, rendered test %.5f" % (g["round"], g["vertices"], g["test_rmse_rendered"]) for g in r["svbrdf"]["geometry_rounds"])'
  check geo_mean_dist_rel '<=' "0.75 * $geo_init"
  # The export stage's model.glb passes the Khronos glTF validator with 0 errors.
  validator=$(cd "$(dirname "$0")/../export/validator" && pwd)
  if command -v node > /dev/null; then
    # (flock: export_validate_test.sh may be installing it at the same time)
    flock "$validator/package.json" sh -c "[ -d '$validator/node_modules/gltf-validator' ] \
      || (cd '$validator' && npm ci --no-audit --no-fund > /dev/null)"
    node "$validator/validate.js" "$work/out/result/model.glb" || fail "model.glb has glTF errors"
  else
    echo "node is not installed: model.glb not validated"
  fi
fi
echo PASS
