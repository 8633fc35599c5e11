#!/usr/bin/env bash
# Installs every Debian 12 package that the build, the tests and the runtime need.
# Idempotent and non-interactive; downloads nothing but Debian packages.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  # pure C++ libraries used by common/ and worker/
  libeigen3-dev libceres-dev libembree-dev libtbb-dev libopenimageio-dev openimageio-tools
  libspdlog-dev libfmt-dev nlohmann-json3-dev libcli11-dev libabsl-dev libnanoflann-dev
  # structure from motion and meshing: the real COLMAP binary
  colmap
  # service: gRPC, protobuf, SQLite
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libsqlite3-dev sqlite3
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev python3 python3-numpy
  # a client in another language (the API interop test): Debian's gRPC for /usr/bin/python3
  python3-grpcio python3-protobuf
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
