#!/usr/bin/env bash
# Installs every Debian 12 package that the build, the tests and the runtime need.
# Idempotent and non-interactive; downloads nothing but Debian packages and the npm packages
# pinned in the package-lock.json files of web/, tests/export/validator and tests/http/tus_client.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  # pure C++ libraries used by common/ and worker/
  libeigen3-dev libceres-dev libembree-dev libtbb-dev libopenimageio-dev openimageio-tools
  libspdlog-dev libfmt-dev nlohmann-json3-dev libcli11-dev libabsl-dev libnanoflann-dev
  # structure from motion and meshing: the real COLMAP binary
  colmap
  # service: gRPC, protobuf, SQLite; cpp-httplib for the HTTP/JSON API
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libsqlite3-dev sqlite3
  libcpp-httplib-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev python3 python3-numpy
  # libFuzzer targets (tests/fuzz): clang with its sanitizer and fuzzer runtimes
  clang libclang-rt-14-dev
  # a client in another language (the API interop test): Debian's gRPC for /usr/bin/python3
  python3-grpcio python3-protobuf
  # the glTF validator of the export test and the web app's build run on node; the browser tests
  # drive Debian's Chromium (headless, WebGL on SwiftShader) with playwright-core
  nodejs chromium
)

# Debian's npm, unless an npm is already there (a NodeSource nodejs ships its own and conflicts
# with the Debian package).
command -v npm >/dev/null 2>&1 || packages+=(npm)

# The npm packages, from their lockfiles: the web app's (web: three.js, tus-js-client, esbuild,
# TypeScript, playwright-core, model-viewer), the Khronos glTF validator (tests/export/validator)
# and tus-js-client for the HTTP tests (tests/http/tus_client); need node and npm.
install_npm_packages() {
  local root dir
  root="$(cd "$(dirname "$0")/.." && pwd)"
  command -v npm >/dev/null 2>&1 || return 0
  for dir in "$root/web" "$root/tests/export/validator" "$root/tests/http/tus_client"; do
    if [ ! -d "$dir/node_modules" ] || [ "$dir/package-lock.json" -nt "$dir/node_modules" ]; then
      echo "install-deps: npm ci in $dir"
      (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
    fi
  done
}

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  install_npm_packages
  exit 0
fi

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
install_npm_packages
echo "install-deps: done"
