#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with ctest.
# --sanitize runs the suite under AddressSanitizer and UndefinedBehaviorSanitizer.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
preset=release
if [ "${1:-}" = "--sanitize" ]; then preset=sanitize; fi
bash scripts/build.sh ${1:-}
ctest --preset "$preset" -j "$(nproc)"
