#!/usr/bin/env bash
# Benchmarks boundary interpolation (issue 3, paper section 4) and prints a
# markdown section for docs/benchmarks.md: accuracy on the unknown slices
# (voxel accuracy, mean per-region Dice) of nearest, the shape-based distance
# method and the Potts model without and with the grey image, on synthetic
# Voronoi grains, the paper's spiral and the real sections in ../shared/data,
# then speed (wall time, update rate on the paper's 800x213x71 case) and the
# streaming memory check (a 10x taller stack, same options).
#
# Usage: scripts/bench_interpolate.sh [OUTPUT.md]
# Environment: GRAINMESH (binary, default build/src/grainmesh), BENCH_DIR
# (scratch, default /tmp/grainmesh-bench-interpolate), THREADS (default 2),
# SHARED_DATA (default ../shared/data), BENCH_SKIP_TALL=1 skips the 701-slice run.
set -euo pipefail
cd "$(dirname "$0")/.."
GM=${GRAINMESH:-build/src/grainmesh}
WORK=${BENCH_DIR:-/tmp/grainmesh-bench-interpolate}
THREADS=${THREADS:-2}
DATA=${SHARED_DATA:-../shared/data}
OUT=${1:-/dev/stdout}
mkdir -p "$WORK"
[ -x "$GM" ] || { echo "bench_interpolate: $GM not found (build first or set GRAINMESH)" >&2; exit 1; }

field() {  # field NAME FILE: first value of "NAME": in a JSON report
  sed -n "s/^ *\"$1\": *\([^,]*\),\{0,1\}\$/\1/p" "$2" | head -n 1 | tr -d '"'
}
fmt3() { LC_ALL=C printf '%.3f' "$1"; }
fmt1() { LC_ALL=C printf '%.1f' "$1"; }
mib() { LC_ALL=C awk -v b="$1" 'BEGIN { printf "%.0f", b / 1048576 }'; }

synth() {  # synth NAME ARGS...: ground truth NAME.h5 and sparse NAME.sparse.h5
  local name=$1
  shift
  if [ ! -f "$WORK/$name.sparse.h5" ]; then
    "$GM" --no-progress -q synth "$@" --keep-every 5 --seed 7 -o "$WORK/$name.h5"
  fi
}

rows=()
commands=()
# run CASE LABEL INPUT SCORE-ARGS... -- INTERPOLATE-ARGS...
run() {
  local case=$1 label=$2 input=$3
  shift 3
  local score=()
  while [ "$1" != "--" ]; do score+=("$1"); shift; done
  shift
  local report="$WORK/report.json"
  local command=("$GM" --no-progress -q interpolate "$input" -o "$WORK/out.h5" --threads "$THREADS"
                 "${score[@]}" "$@" --report-json "$report")
  local start end
  start=$(date +%s.%N)
  "${command[@]}" > "$WORK/run.log"
  end=$(date +%s.%N)
  local wall
  wall=$(LC_ALL=C awk -v a="$start" -v b="$end" 'BEGIN { printf "%.2f", b - a }')
  local rate
  rate=$(field updates_per_second "$report")
  rows+=("| $case | $label | $(fmt3 "$(field voxel_accuracy "$report")") | $(fmt3 "$(field mean_dice "$report")") \
| $wall | $(mib "$(field peak_memory_bytes "$report")") | ${rate:+$(fmt1 "$(LC_ALL=C awk -v r="$rate" 'BEGIN { print r / 1e6 }')")} |")
  commands+=("${command[*]/#$WORK/\$BENCH_DIR}")
}

ladder() {  # ladder CASE INPUT SCORE-ARGS...
  local case=$1 input=$2
  shift 2
  run "$case" nearest "$input" "$@" -- --method nearest
  run "$case" "distance (shape-based)" "$input" "$@" -- --method distance
  run "$case" "potts, no grey" "$input" "$@" -- --optical none
  run "$case" "potts, grey" "$input" "$@" -- "${GREY_ARGS[@]}"
}

synth voronoi voronoi --size 800x213x71 --grains 19000
synth spiral spiral
GREY_ARGS=(--optical positive)
ladder "voronoi 800x213x71, 19000 grains" "$WORK/voronoi.sparse.h5" --truth "$WORK/voronoi.h5"
ladder "spiral 128^3" "$WORK/spiral.sparse.h5" --truth "$WORK/spiral.h5"
ladder "spiral 128^3, outer arms (r >= 40)" "$WORK/spiral.sparse.h5" --truth "$WORK/spiral.h5" \
  --score-min-radius 40
if [ -f "$DATA/ferrite_ebsd.h5" ]; then
  GREY_ARGS=(--optical gradient)
  ladder "ferrite EBSD 35x40x59 (grey: gradient)" "$DATA/ferrite_ebsd.h5" --keep-every 5
fi
if [ -f "$DATA/brain_tissue_mri.h5" ]; then
  GREY_ARGS=(--optical gradient)
  ladder "brain MRI 128x128x62 (grey: gradient)" "$DATA/brain_tissue_mri.h5" --keep-every 5
fi

# Speed and memory: no scoring, default options (Potts with the grey image).
speed=()
# speed STACK INPUT THREADS
speedrun() {
  local stack=$1 input=$2 threads=$3
  local report="$WORK/report.json"
  local command=("$GM" --no-progress -q interpolate "$input" -o "$WORK/out.h5" --threads "$threads"
                 --report-json "$report")
  local start end
  start=$(date +%s.%N)
  "${command[@]}" > "$WORK/run.log"
  end=$(date +%s.%N)
  local wall evaluated swept seconds
  wall=$(LC_ALL=C awk -v a="$start" -v b="$end" 'BEGIN { printf "%.2f", b - a }')
  seconds=$(field seconds "$report")
  evaluated=$(field voxel_updates "$report")
  swept=$(field swept_voxels "$report")
  speed+=("| $stack | $threads | $wall | $(LC_ALL=C printf '%.2f' "$seconds") \
| $(LC_ALL=C awk -v e="$evaluated" -v s="$swept" -v t="$seconds" \
    'BEGIN { printf "%.1f | %.1f | %.1f | %.1f", e / 1e6, s / 1e6, e / t / 1e6, s / t / 1e6 }') \
| $(mib "$(field peak_memory_bytes "$report")") |")
  commands+=("${command[*]/#$WORK/\$BENCH_DIR}")
}
speedrun "voronoi 800x213x71" "$WORK/voronoi.sparse.h5" 1
speedrun "voronoi 800x213x71" "$WORK/voronoi.sparse.h5" "$THREADS"
if [ "${BENCH_SKIP_TALL:-0}" != 1 ]; then
  synth tall voronoi --size 800x213x701 --grains 190000
  speedrun "voronoi 800x213x701 (10x taller)" "$WORK/tall.sparse.h5" "$THREADS"
  run "voronoi 800x213x701 (10x taller), 190000 grains" "potts, grey" "$WORK/tall.sparse.h5" \
    --truth "$WORK/tall.h5" -- --optical positive
fi

{
  echo "## Boundary interpolation (issue 3)"
  echo
  echo "Every 5th slice (plus the last) known; scores on the unknown slices against the"
  echo "ground truth. Wall time is the whole \`grainmesh interpolate\` process with"
  echo "$THREADS threads (including reading, writing and scoring); peak memory is the"
  echo "process's peak resident set; the update rate counts Potts voxel evaluations"
  echo "per second of the run. Machine: $(nproc) cores, $(LC_ALL=C lscpu | sed -n 's/^Model name: *//p' | head -n 1)."
  echo
  echo "| case | method | voxel accuracy | mean Dice | wall s | peak MiB | M updates/s |"
  echo "|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Speed and memory (default options: Potts, linear initialisation, quench only,"
  echo "grey image; no scoring). *Evaluated* counts the voxel updates the kernel ran,"
  echo "*swept* the updates a plain sweep over every simulated voxel would have run"
  echo "(the quench skips voxels that have no better label). Load average while"
  echo "benchmarking: $(cut -d' ' -f1-3 /proc/loadavg)."
  echo
  echo "| stack | threads | wall s | interpolate s | evaluated M | swept M | evaluated M/s | swept M/s | peak MiB |"
  echo "|---|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${speed[@]}"
  echo
  echo "Commands (\$BENCH_DIR = $WORK; data from \`grainmesh synth ... --keep-every 5 --seed 7\`):"
  echo
  echo '```'
  printf '%s\n' "${commands[@]}"
  echo '```'
} > "$OUT"
