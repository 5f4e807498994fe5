#!/usr/bin/env bash
# Configures and builds grainmesh (Release by default; --sanitize for ASan+UBSan).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=release
if [ "${1:-}" = "--sanitize" ]; then preset=sanitize; fi
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
