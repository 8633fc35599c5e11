#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: installs the packages, builds (release
# preset, -j2) and runs every ctest test (labels unit, integration, e2e, slow, ...).
#   deploy/run-tests.sh              everything
#   deploy/run-tests.sh -L unit      only one label (any ctest arguments pass through)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset release
cmake --build --preset release
ctest --preset release -j2 "$@"
