#!/usr/bin/env bash
# Installs the Node packages of tests/scripting (the reflection-only client
# used by scripting_reflection_test) from its package-lock.json. Does nothing
# when node_modules is already there; warns and succeeds when npm is missing
# (the test then skips visibly).
set -euo pipefail

dir="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/tests/scripting"
if [[ -d "${dir}/node_modules" ]]; then
  echo "install_node_deps: ${dir}/node_modules already present"
  exit 0
fi
if ! command -v npm >/dev/null 2>&1; then
  echo "install_node_deps: WARNING: npm not found; scripting_reflection_test will be skipped" >&2
  exit 0
fi
echo "install_node_deps: npm ci in ${dir}"
cd "${dir}"
npm ci --no-audit --no-fund
