#!/usr/bin/env bash
# Installs the Debian 12 packages Topos builds against, when any is missing.
# As root it runs apt-get itself; otherwise it prints the exact command to run.
#
#   scripts/bootstrap.sh           build and `make test` (its deploy tests run
#                                  Debian's prometheus and nginx for real)
#   scripts/bootstrap.sh --image   also podman + runc (`make check-image`)
set -euo pipefail

PACKAGES=(
  g++ make pkg-config cmake ninja-build ccache curl python3 python3-yaml
  prometheus nginx
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler grpc-proto
  libeigen3-dev libsvm-dev librocksdb-dev prometheus-cpp-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-dev
  libcli11-dev
  python3-grpcio python3-protobuf python3-numpy
  ros-core-dev libroscpp-dev libsensor-msgs-dev libstd-msgs-dev libcv-bridge-dev python3-roslaunch
  chromium
  clang libclang-rt-14-dev
  libssl-dev openssl
)
if [ "${1:-}" = "--image" ]; then
  PACKAGES+=(podman runc)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

node_deps() {
  # Test-side scripting clients (npm), when the project has them.
  local here
  here="$(cd "$(dirname "$0")" && pwd)"
  if [ -x "$here/install_node_deps.sh" ]; then "$here/install_node_deps.sh"; fi
}

if [ ${#missing[@]} -eq 0 ]; then
  node_deps
  exit 0
fi

cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "topos: missing system packages: ${missing[*]}" >&2
  echo "topos: run as root:  apt-get update && DEBIAN_FRONTEND=noninteractive $cmd" >&2
  exit 1
fi

echo "topos: installing ${missing[*]}" >&2
apt-get update -qq
DEBIAN_FRONTEND=noninteractive $cmd
node_deps
