#!/usr/bin/env bash
# Benchmark (not a test) of the whole pipeline, `svbrdf-worker run` (ingest -> COLMAP SfM -> CPU
# PatchMatch + fusion + Poisson -> svbrdf optimisation -> export) on a simulator capture, by
# default the `bench` preset (60 photos, 1024x768). Writes OUT/pipeline.txt and prints it:
# per-stage seconds and peak memory (report.json), the SfM steps' seconds, PatchMatch seconds per
# depth map, the optimisation + export time against SfM's (goal: ratio <= 1, docs/BENCHMARKS.md),
# the visibility pass's rays per second, and svbrdf-eval's figures of OUT/init and OUT/result.
# Wall-clock figures: run on a quiet box.
#
# usage: pipeline_benchmark.sh [CAPTURE_DIR [BIN_DIR [OUT_DIR]]]
#   CAPTURE_DIR  a simulator output (photos/, truth/); rendered with --preset bench when missing
#   BIN_DIR      build/bin by default
#   OUT_DIR      build/bench by default
# run_benchmarks.sh calls it with the capture it renders.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${2:-build/bin} out=${3:-build/bench}
capture=${1:-$out/capture}
mkdir -p "$out"
command -v colmap >/dev/null || { echo "colmap is not on PATH (run deploy/install-deps.sh)"; exit 1; }
if [ ! -d "$capture/photos" ]; then
  "$bin/svbrdf-synth" --preset bench --out "$capture" --log-level warn > /dev/null 2>&1
fi
run=$out/pipeline_run
rm -rf "$run"
start=$(date +%s)
status=0
/usr/bin/time -f "%M" -o "$out/pipeline_time.txt" "$bin/svbrdf-worker" run \
  --photos "$capture/photos" --out "$run" --log-level info \
  2> "$out/pipeline_run.log" || status=$?
wall=$(( $(date +%s) - start ))
eval_json=$out/pipeline_eval.json result_json=$out/pipeline_eval_result.json
echo '{}' > "$eval_json"
echo '{}' > "$result_json"
if [ "$status" = 0 ]; then
  "$bin/svbrdf-eval" --truth "$capture/truth" --result "$run/init" --json > "$eval_json" \
    2> /dev/null || echo '{}' > "$eval_json"
  "$bin/svbrdf-eval" --truth "$capture/truth" --result "$run/result" --json > "$result_json" \
    2> /dev/null || echo '{}' > "$result_json"
fi
{
  echo "## pipeline (svbrdf-worker run) on $capture, $(ls "$capture/photos" | wc -l) photos"
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) at the end"
  echo "exit_code $status  wall_seconds $wall  process_peak_rss_mb $(( $(tail -1 "$out/pipeline_time.txt") / 1024 ))"
  python3 - "$run/report.json" "$eval_json" "$result_json" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
except (OSError, ValueError) as e:
    print(f"no report.json: {e}")
    sys.exit(0)
for stage in ("ingest", "sfm", "mvs", "svbrdf", "export"):
    s = r.get(stage)
    if not s:
        continue
    print(f"{stage:7s} seconds {s.get('seconds', 0):8.1f}  peak_rss_mb {s.get('peak_rss_mb', 0):7.0f}"
          f"  status {s.get('status', '?')}")
sfm = r.get("sfm", {})
if sfm:
    print("sfm     registered {}/{}  reproj_err_px {:.3f}  points {}  feature_s {:.1f}"
          "  matching_s {:.1f}  mapper_s {:.1f}".format(
              int(sfm.get("registered", 0)), int(sfm.get("total", 0)),
              sfm.get("reproj_err_px", 0), int(sfm.get("points", 0)),
              sfm.get("feature_seconds", 0), sfm.get("matching_seconds", 0),
              sfm.get("mapper_seconds", 0)))
mvs = r.get("mvs", {})
if "depth_maps" in mvs:
    print("mvs     depth_maps {}  patchmatch_seconds_per_depth_map {:.2f}  fused_points {}"
          "  mesh_vertices {}".format(int(mvs["depth_maps"]), mvs.get("seconds_per_depth_map", 0),
                                      int(mvs.get("points", 0)),
                                      int(r.get("mesh", {}).get("vertices", 0))))
sv = r.get("svbrdf", {})
if sv.get("status") == "ok":
    print("svbrdf  bases {}  vertices {}  train_samples {}  geometry_rounds_kept {}"
          "  visibility_rays {}  visibility_rays_per_s {:.3g}".format(
              int(sv.get("bases", 0)), int(sv.get("geometry_rounds", [{}])[-1].get("vertices", 0)
                                           if sv.get("geometry_rounds") else 0),
              int(sv.get("train_samples", 0)), int(sv.get("geometry_rounds_kept", 0)),
              int(sv.get("visibility_rays", 0)), sv.get("visibility_rays_per_s", 0)))
if sfm.get("seconds") and sv.get("seconds"):
    optimisation = sv["seconds"] + r.get("export", {}).get("seconds", 0)
    peak = max(sv.get("peak_rss_mb", 0), r.get("export", {}).get("peak_rss_mb", 0))
    print("ratio   (svbrdf + export) / sfm = {:.1f} s / {:.1f} s = {:.2f}  (goal <= 1)"
          "  peak_rss_mb {:.0f}  (goal <= 4096)".format(optimisation, sfm["seconds"],
                                                        optimisation / sfm["seconds"], peak))
if r.get("status") != "ok":
    print(f"status {r.get('status')}: {r.get('error', '')}")
for name, path in (("init", sys.argv[2]), ("result", sys.argv[3])):
    e = json.load(open(path))
    if not e:
        continue
    f = lambda key: "null" if e.get(key) is None else "%.5f" % e[key]
    print("eval {:6s} camera_center_err_rel {}  geo_mean_dist_rel {}  geo_p95_dist_rel {}".format(
        name, f("camera_center_err_rel"), f("geo_mean_dist_rel"), f("geo_p95_dist_rel")))
    if name == "result":
        print("eval result bases {}/{}  heldout_psnr_db {}  novel_light_psnr_db {}"
              "  albedo_rmse_scaled {}  normal_err_deg_mean {}  lobe_err_rel {}".format(
                  e.get("bases_result"), e.get("bases_truth"), f("heldout_psnr_db"),
                  f("novel_light_psnr_db"), f("albedo_rmse_scaled"), f("normal_err_deg_mean"),
                  f("lobe_err_rel")))
PY
} | tee "$out/pipeline.txt"
