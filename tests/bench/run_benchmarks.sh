#!/usr/bin/env bash
# Benchmarks (not tests): renders the `bench` capture with the simulator, runs the raytrace
# micro-benchmark and the pipeline's first half on the capture (pipeline_benchmark.sh: per-stage
# seconds and peak memory, PatchMatch seconds per depth map; ~35 min on 2 loaded cores); writes
# BUILD/bench/results.txt and prints it. Build first (deploy/run-tests.sh or cmake --build
# --preset release). Run on a quiet machine: the figures are wall-clock.
# usage: run_benchmarks.sh [BUILD_DIR]   (default build)
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
bin=$build/bin out=$build/bench
mkdir -p "$out"
{
  echo "# benchmarks $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "## render the bench capture (60 photos, 1024x768, 2x2 supersampling, 1.3M triangles)"
  rm -rf "$out/capture"
  /usr/bin/time -f "wall_seconds %e  peak_rss_mb %M" "$bin/svbrdf-synth" --preset bench \
    --out "$out/capture" --log-level warn 2>&1 | grep -E "render_seconds|wall_seconds" \
    | sed 's/peak_rss_mb \([0-9]*\)/peak_rss_kb \1/'
  echo "## raytrace micro-benchmark (ours vs Embree stream and packet APIs)"
  "$bin/raytrace_benchmark" --benchmark_min_time=0.5 2>&1 | tail -n 30
  bash tests/bench/pipeline_benchmark.sh "$out/capture" "$bin" "$out"
} | tee "$out/results.txt"
