#!/usr/bin/env bash
# The main job end to end on embedded defaults, on a fresh Debian 12 machine: installs the
# packages, builds, simulates the `demo` capture (40 flash photos of a known object) and scores
# it. Until the reconstruction pipeline lands (issues 3 and 4) the "result" scored here is the
# truth itself, which exercises the simulator, renderer and evaluator end to end.
#   deploy/run-demo.sh [OUT_DIR]     (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo}
bash deploy/install-deps.sh
cmake --preset release
cmake --build --preset release
rm -rf "$out"
./build/bin/svbrdf-synth --preset demo --out "$out"
./build/bin/svbrdf-eval --truth "$out/truth" --result "$out/truth" --json | tee "$out/eval.json"
echo "photos: $out/photos   truth model: $out/truth   evaluation: $out/eval.json"
