#!/usr/bin/env bash
# Benchmarks surface extraction, the verifier, smooth-and-simplify and the
# whole `grainmesh run` (issues 4, 5 and 6) and prints a markdown section for
# docs/benchmarks.md with the machine, date, commit and every command.
#
# Usage: scripts/bench_surface.sh [OUTPUT.md]
# Environment: GRAINMESH (binary, default build/src/grainmesh), BENCH_DIR
# (scratch, default /tmp/grainmesh-bench-surface), BENCH_SKIP_LARGE=1 skips the
# 800x213x71 simplify and run cases.
set -euo pipefail
cd "$(dirname "$0")/.."
GM=$(realpath "${GRAINMESH:-build/src/grainmesh}")
WORK=${BENCH_DIR:-/tmp/grainmesh-bench-surface}
OUT=${1:-/dev/stdout}
mkdir -p "$WORK"
[ -x "$GM" ] || { echo "bench_surface: $GM not found (build first or set GRAINMESH)" >&2; exit 1; }

# timed NAME CMD...: runs CMD under /usr/bin/time, keeps its stderr in NAME.log
# and wall seconds / peak KiB in NAME.time.
timed() {
  local name=$1
  shift
  /usr/bin/time -f "%e %M" -o "$WORK/$name.time" "$@" >"$WORK/$name.log" 2>&1 || true
  echo "$*" >"$WORK/$name.cmd"
}
wall() { cut -d' ' -f1 "$WORK/$1.time"; }
mib() { awk '{ printf "%.0f", $2 / 1024 }' "$WORK/$1.time"; }
grab() { grep -o "$2" "$WORK/$1.log" | head -n 1; }
json() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$1" "$2"; }

"$GM" -q --no-progress synth sphere --no-optical -o "$WORK/sphere.h5"
"$GM" -q --no-progress synth sphere-boxes --no-optical -o "$WORK/sb.h5"
"$GM" -q --no-progress synth voronoi --size 800x213x71 --grains 19000 --keep-every 5 --seed 7 -o "$WORK/vor.h5"
"$GM" -q --no-progress interpolate "$WORK/vor.sparse.h5" -o "$WORK/vor.i.h5"
"$GM" -q --no-progress synth voronoi --size 256x256x256 --grains 1000 --no-optical --seed 3 -o "$WORK/v256.h5"

{
  echo "## Surfaces: extraction, verifier, smooth-and-simplify, whole run (issues 4-6)"
  echo
  echo "Machine: $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p' | head -n 1); $(date -u +%Y-%m-%d); commit $(git rev-parse --short HEAD);"
  echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg). Wall times of whole processes (/usr/bin/time), peak = max RSS."
  echo
  echo "### Midpoint surface (issue 4)"
  echo
  echo "| volume | triangles (incl. void facets) | extraction s | triangles/s | whole command s (with topology, PLY) | peak MiB |"
  echo "|---|---|---|---|---|---|"
  for case in sphere sb vor.i v256; do
    timed "extract-$case" "$GM" --no-progress extract "$WORK/$case.h5" -o "$WORK/$case.ply"
    line=$(grep "midpoint surface of" "$WORK/extract-$case.log")
    tris=$(echo "$line" | sed -n 's/.* \([0-9]*\) triangles in \([0-9.]*\) s (\([0-9.]*\) M triangles.*/\1 \2 \3/p')
    set -- $tris
    echo "| $case | $1 | $2 | $3 M | $(wall extract-$case) | $(mib extract-$case) |"
  done
  echo
  echo "### Verifier on midpoint surfaces"
  echo
  echo "| volume | result | voxels | wall s | peak MiB |"
  echo "|---|---|---|---|---|"
  for case in sphere sb v256; do
    timed "verify-$case" "$GM" --no-progress verify "$WORK/$case.h5" "$WORK/$case.ply" --json "$WORK/verify-$case.json"
    echo "| $case | $(json "$WORK/verify-$case.json" "'PASS' if d['passed'] else 'FAIL'") | $(json "$WORK/verify-$case.json" "d['separation']['checked_voxels']") | $(wall verify-$case) | $(mib verify-$case) |"
  done
  echo
  echo "### Smooth-and-simplify in memory (issue 5)"
  echo
  echo "| volume | paper (inner) | triangles in -> out | inner (no void facets) in -> out | collapses/s | wall s | peak MiB | verify |"
  echo "|---|---|---|---|---|---|---|---|"
  cases="sphere:242 sb:986"
  [ "${BENCH_SKIP_LARGE:-0}" = 1 ] || cases="$cases vor.i:2.3M"
  for entry in $cases; do
    case=${entry%%:*}
    paper=${entry##*:}
    timed "simplify-$case" "$GM" --no-progress simplify "$WORK/$case.h5" "$WORK/$case.ply" -o "$WORK/$case.s.ply"
    counts=$(grep -o "triangles [0-9]* -> [0-9]*" "$WORK/simplify-$case.log" | head -n 1)
    inner=$(grep -o "void [0-9]* -> [0-9]*" "$WORK/simplify-$case.log" | head -n 1 | cut -d' ' -f2-)
    rate=$(grep -o "accepted ([0-9.e+]*/s" "$WORK/simplify-$case.log" | head -n 1 | tr -d '(' | cut -d' ' -f2)
    timed "verify-s-$case" "$GM" --no-progress verify "$WORK/$case.h5" "$WORK/$case.s.ply" --json "$WORK/verify-s-$case.json"
    result=$(json "$WORK/verify-s-$case.json" "('PASS' if d['passed'] else 'FAIL') + ', %d violations, %d intersecting pairs' % (d['separation']['violations'], d['intersections']['intersecting_pairs'])")
    echo "| $case | $paper | ${counts#triangles } | $inner | $rate | $(wall simplify-$case) | $(mib simplify-$case) | $result |"
  done
  if [ "${BENCH_SKIP_LARGE:-0}" != 1 ]; then
    echo
    echo "### \`grainmesh run\` on 800x213x71, 19,000 grains, every 5th slice, grey guide (issue 6)"
    echo
    cat >"$WORK/run.toml" <<TOML
version = 1
[input]
path = "$WORK/vor.sparse.h5"
[output]
folder = "$WORK/run"
[resources]
memory_limit = "1GiB"
TOML
    timed run "$GM" --no-progress run "$WORK/run.toml"
    r="$WORK/run/report.json"
    echo "| stage | seconds | peak MiB so far | counts |"
    echo "|---|---|---|---|"
    for stage in interpolate facet_index facets glue simplify outputs verify; do
      echo "| $stage | $(json "$r" "round(d['stages']['$stage']['seconds'], 2)") | $(json "$r" "round(d['stages']['$stage']['peak_memory_bytes'] / 2**20)") | $(json "$r" "', '.join('%s %s' % (k, v) for k, v in d['stages']['$stage'].items() if k not in ('seconds', 'peak_memory_bytes') and not isinstance(v, (dict, list)))") |"
    done
    echo
    echo "Whole run: $(wall run) s wall, peak $(mib run) MiB; midpoint $(json "$r" "d['midpoint_triangles']") -> $(json "$r" "d['output_triangles']") triangles."
  fi
  echo
  echo "Commands: see \`scripts/bench_surface.sh\` (each case's command line is kept in \$BENCH_DIR/*.cmd)."
} >"$OUT"
