#!/usr/bin/env bash
# The benchmark suite (issue 7): installs what is missing (including the peers'
# packages), builds in Release, runs every case and regenerates
# docs/benchmarks.md and docs/img/bench_*.png from bench/results/*.json.
#   bash scripts/bench.sh            # full run (about an hour on 2 cores)
#   bash scripts/bench.sh --quick    # the subset, a few minutes
#   bash scripts/bench.sh --only sphere spiral   # some cases (see --list)
# Scratch data goes to $BENCH_DIR (default /tmp/grainmesh-bench); real sections
# are read from ../shared/data when present (SHARED_DATA overrides).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --bench
bash scripts/build.sh
exec /usr/bin/python3 scripts/bench/bench.py "$@"
