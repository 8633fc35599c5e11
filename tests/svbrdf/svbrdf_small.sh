#!/usr/bin/env bash
# Integration: the svbrdf stage through `svbrdf-worker run` on a simulator capture, then
# svbrdf-eval of OUT/result against the truth.
#   MODE=given: true cameras, mesh and flash (--cameras/--mesh/--flash), so only the material fit
#               is measured (~1 min);
#   MODE=full:  the whole pipeline from the photos (SfM, MVS, svbrdf; ~5 min, label slow), and
#               OUT/init (the initial mesh) is scored too, and model.glb validated.
# SCENE is a preset name or a scene file. Each CHECK is a Python condition on `r`, the result's
# svbrdf-eval figures, and in MODE=full `i`, the initial mesh's (limits: tests/svbrdf/
# CMakeLists.txt; figures: docs/ACCURACY.md). The limits of `small` are looser than the `demo`
# targets because its photos are 320x240: the 4 mm material detail is 4 pixels wide, and even the
# TRUE bases fitted with true normals leave a weight error of 0.07 RMS (svbrdf_fit_check), which
# caps the albedo and relighting figures.
# usage: svbrdf_small.sh SYNTH WORKER EVAL WORK MODE SCENE CHECK...
set -euo pipefail
synth=$1 worker=$2 eval=$3 work=$4 mode=$5 scene=$6
shift 6
fail() { echo "FAIL: $*"; exit 1; }
[ $# -gt 0 ] || fail "no CHECK given: a test that checks nothing cannot fail"
json() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }
rm -rf "$work" && mkdir -p "$work"
if [ -f "$scene" ]; then scene_arg=(--scene "$scene"); else scene_arg=(--preset "$scene"); fi
"$synth" "${scene_arg[@]}" --out "$work/capture" --log-level warn > /dev/null 2>&1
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
echo '{}' > "$work/eval_init.json"
if [ "$mode" = full ]; then
  "$eval" --truth "$truth" --result "$work/out/init" --json > "$work/eval_init.json" \
    || fail "svbrdf-eval of OUT/init failed"
  echo "initial mesh: geo_mean_dist_rel $(json "$work/eval_init.json" 'r["geo_mean_dist_rel"]')," \
       "normal_err_deg_mean $(json "$work/eval_init.json" 'r["normal_err_deg_mean"]')"
  json "$report" '"\n".join("geometry round %d: %d vertices, rendered test %.5f" % (g["round"], g["vertices"], g["test_rmse_rendered"]) for g in r["svbrdf"]["geometry_rounds"])'
fi
python3 - "$work/eval.json" "$work/eval_init.json" "$@" <<'PY' || fail "a check failed (above)"
import json, re, sys
r, i = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
failed = 0
for check in sys.argv[3:]:
    ok = eval(check, {}, {"r": r, "i": i})
    values = ", ".join(f"{m.group(0)} = {eval(m.group(0), {}, {'r': r, 'i': i}):.6g}"
                       for m in re.finditer(r"\b[ri]\['\w+'\]", check))
    print(("ok: " if ok else "FAIL: ") + check + " (" + values + ")")
    failed += not ok
sys.exit(1 if failed else 0)
PY
if [ "$mode" = full ]; then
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
