#!/usr/bin/env bash
# Benchmark (not a test) of the first half of the pipeline: `svbrdf-worker run --stop-after mvs`
# (ingest -> COLMAP SfM -> CPU PatchMatch + fusion + Poisson) on a simulator capture, by default
# the `bench` preset (60 photos, 1024x768). Writes OUT/pipeline.txt and prints it: per-stage
# seconds and peak memory (report.json), the SfM steps' seconds, PatchMatch seconds per depth map,
# and svbrdf-eval's accuracy figures for the same run. Wall-clock figures: run on a quiet box.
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
  --photos "$capture/photos" --out "$run" --stop-after mvs --log-level info \
  2> "$out/pipeline_run.log" || status=$?
wall=$(( $(date +%s) - start ))
eval_json=$out/pipeline_eval.json
if [ "$status" = 0 ]; then
  "$bin/svbrdf-eval" --truth "$capture/truth" --result "$run/init" --json > "$eval_json" \
    2> /dev/null || echo '{}' > "$eval_json"
else
  echo '{}' > "$eval_json"
fi
{
  echo "## pipeline (svbrdf-worker run --stop-after mvs) on $capture, $(ls "$capture/photos" | wc -l) photos"
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) at the end"
  echo "exit_code $status  wall_seconds $wall  process_peak_rss_mb $(( $(tail -1 "$out/pipeline_time.txt") / 1024 ))"
  python3 - "$run/report.json" "$eval_json" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
except (OSError, ValueError) as e:
    print(f"no report.json: {e}")
    sys.exit(0)
for stage in ("ingest", "sfm", "mvs"):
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
if r.get("status") != "ok":
    print(f"status {r.get('status')}: {r.get('error', '')}")
e = json.load(open(sys.argv[2]))
if e:
    f = lambda key: "null" if e.get(key) is None else "%.5f" % e[key]
    print("eval    camera_center_err_rel {}  geo_mean_dist_rel {}  geo_p95_dist_rel {}".format(
        f("camera_center_err_rel"), f("geo_mean_dist_rel"), f("geo_p95_dist_rel")))
PY
} | tee "$out/pipeline.txt"
