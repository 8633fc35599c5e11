#!/usr/bin/env bash
# Integration on real photographs: the whole pipeline on 12 consecutive photos of
# ../shared/data/rodin-a (a bronze on a gallery floor, lit room, DSLR with barrel distortion, no
# 35 mm focal length in EXIF; about 5 degrees apart). Skips (exit 77) when the data is absent.
# Checks what the simulator cannot, up to the initial mesh: every photo registers, focal length
# and k1 agree with the data's reference cameras (Metashape's, of all 400 photos), the cameras'
# centres agree with them, and the floor is found and cut. (The fit is not checked here: on a
# 60-degree arc every camera frames the wall behind the statue too, the region keeps it, and the
# fit then explains 33% of the held-out light; docs/ACCURACY.md.)
# usage: rodin_part.sh WORKER EVAL DATA WORK
source "$(dirname "$0")/../pipeline/common.sh"
worker=$1 eval=$2 data=$3 work=$4
if [ ! -d "$data/rodin-a/photos" ]; then
  echo "SKIP: $data/rodin-a is absent (real photos for testing, never in the repository)"
  exit 77
fi
rm -rf "$work" && mkdir -p "$work/photos" "$work/reference/sparse"
names=()
for n in $(seq 9506 9517); do names+=("231016_miaEURO_$n.jpg"); done
for name in "${names[@]}"; do ln -s "$(cd "$data/rodin-a/photos" && pwd)/$name" "$work/photos/$name"; done
# The reference's FULL_OPENCV camera as OPENCV (k3..k6 dropped: the centres are what is compared).
awk '/^#/ {print; next} $2 == "FULL_OPENCV" {print $1, "OPENCV", $3, $4, $5, $6, $7, $8, $9, $10, $11, $12; next} {print}' \
  "$data/rodin-a/reference-cameras/cameras.txt" > "$work/reference/sparse/cameras.txt"
cp "$data/rodin-a/reference-cameras/images.txt" "$data/rodin-a/reference-cameras/points3D.txt" \
  "$work/reference/sparse/"

# Defaults (about 2 minutes).
"$worker" run --photos "$work/photos" --out "$work/out" --log-level warn --stop-after mvs \
  2> "$work/worker.err" || { tail -20 "$work/worker.err"; fail "svbrdf-worker failed"; }
report=$work/out/report.json
for stage in ingest sfm mvs; do
  echo "$stage: seconds=$(json "$report" "r['$stage']['seconds']") peak_rss_mb=$(json "$report" "r['$stage']['peak_rss_mb']")"
done
registered=$(json "$report" 'r["sfm"]["registered"]')
echo "registered=$registered of ${#names[@]}"
[ "$registered" = "${#names[@]}" ] || fail "expected all ${#names[@]} photos registered"
# The reference: f 749.78 px, k1 -0.1075 (OPENCV's k1; RADIAL's is close on this lens).
python3 - "$work/out/init/sparse/cameras.txt" <<'PY' || fail "intrinsics far from the reference"
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip() and not l.startswith("#")]
ok = True
for r in rows:
    # RADIAL / SIMPLE_RADIAL: f cx cy k1 ...; OPENCV (RADIAL as written back): fx fy cx cy k1 ...
    model, f = r[1], float(r[4])
    k1 = float(r[8] if model == "OPENCV" else r[7])
    print(f"camera {r[0]}: {model} f={f:.1f} px k1={k1:.4f}")
    ok &= model in ("RADIAL", "SIMPLE_RADIAL", "OPENCV") and abs(f / 749.78 - 1) < 0.03 and -0.15 < k1 < -0.07
sys.exit(0 if ok else 1)
PY
"$eval" --truth "$work/reference" --result "$work/out/init" --json > "$work/eval.json" \
  || fail "svbrdf-eval failed: $(cat "$work/eval.json")"
cam=$(json "$work/eval.json" 'r["camera_center_err_rel"]')
echo "camera_center_err_rel=$cam (of the 12 reference centres' box)"
python3 -c "import sys; sys.exit(0 if $cam <= 0.005 else 1)" || fail "camera_center_err_rel $cam > 0.005"
planes=$(json "$report" 'len(r["mvs"]["details"]["object_region"]["support"])')
echo "support planes cut=$planes points_outside_region=$(json "$report" 'r["mvs"]["points_outside_region"]')"
[ "$planes" -ge 1 ] || fail "the floor was not found"
[ "$(json "$report" 'r["mesh"]["vertices"]')" -gt 1000 ] || fail "initial mesh too small"
echo "PASS"
