#!/usr/bin/env bash
# The Dockerfile's runtime stage under podman, from this build's binaries
# (deploy/check-image.sh --build-dir; `make check-image` also runs the build
# stage). Skipped (77) where podman is not installed, and in a sanitizer build
# (`make asan`, `make tsan`): the image ships a release build, and a
# sanitized binary needs runtime libraries the image rightly does not install.
set -euo pipefail
if grep -qE '^TOPOS_(ASAN|UBSAN|TSAN):BOOL=ON' "$1/CMakeCache.txt" 2>/dev/null; then
  echo "image_test: skipped in a sanitizer build ($1)"
  exit 77
fi
exec "$(dirname "$0")/../../deploy/check-image.sh" --build-dir "$1"
