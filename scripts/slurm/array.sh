#!/usr/bin/env bash
# Submits one grainmesh run as three dependent Slurm jobs (see docs/cluster.md):
#   1. volume: `grainmesh run CONFIG --stop-after volume` (interpolation; MPI
#      when it has several tasks)
#   2. shares: a job array of N tasks, task I running `--share I/N` (its share
#      of the facet units, written into OUTPUT/work/; no gluing); starts when
#      job 1 succeeded (afterok)
#   3. glue: `grainmesh run CONFIG --resume`; starts when job 1 succeeded and
#      every array task ended, however (afterany): it computes the units a dead
#      task left undone, then glues and writes the outputs
# Every job runs scripts/slurm/mpi.sbatch, so each passes --resume and takes
# its threads and memory budget from its own allocation.
#
#   scripts/slurm/array.sh CONFIG OUTPUT N [RUN OPTIONS...]
#
# OUTPUT must be on a filesystem every node sees. Job logs go to OUTPUT/logs/.
# Prints one line per job, "volume ID", "shares ID", "glue ID", on stdout.
# If job 1 fails or stops early, jobs 2 and 3 are cancelled
# (--kill-on-invalid-dep); submitting the same command again continues.
#
# Environment:
#   GM_SBATCH          sbatch options for all three jobs (e.g. "-p long -A proj")
#   GM_VOLUME_SBATCH   more options for job 1 (default: mpi.sbatch's, 4 tasks x 8 cpus)
#   GM_SHARE_SBATCH    more options for each array task (always one task:
#                      a share is one process; give it --cpus-per-task, memory)
#   GM_GLUE_SBATCH     more options for job 3 (default one task; give it the
#                      memory of the glue and final simplification; with
#                      --ntasks=R it is an MPI job that spreads leftover units)
#   GM_ARRAY_LIMIT     at most this many array tasks at once (sbatch --array=...%K)
#   GRAINMESH, GM_THREADS, GM_MEMORY_LIMIT, ...: passed on to mpi.sbatch (see there)
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
say() { echo "array.sh: $*" >&2; }
die() { say "error: $*"; exit 2; }

[ $# -ge 3 ] || die "usage: scripts/slurm/array.sh CONFIG OUTPUT N [RUN OPTIONS...]"
config="$(realpath "$1")" || die "configuration '$1' not found"
output="$(realpath -m "$2")"
shares="$3"
shift 3
[[ "$shares" =~ ^[1-9][0-9]*$ ]] || die "N must be a positive integer, not '$shares'"
[ -r "$config" ] || die "configuration '$config' not readable"
command -v sbatch >/dev/null 2>&1 || die "sbatch not found: run this on a Slurm submit host"

# First share index: the array runs tasks share_first .. share_first+N-1 and
# task I runs `--share I/N`.
share_first=0

mkdir -p "$output/logs"
unset GM_SHARES  # only the array tasks get it
read -r -a common <<<"${GM_SBATCH:-}"
read -r -a volume_opts <<<"${GM_VOLUME_SBATCH:-}"
read -r -a share_opts <<<"${GM_SHARE_SBATCH:-}"
read -r -a glue_opts <<<"${GM_GLUE_SBATCH:-}"

# sbatch --parsable prints "id" or "id;cluster".
submit() { local id; id="$(sbatch --parsable --chdir="$PWD" "$@")" || die "sbatch failed: sbatch $*"; echo "${id%%;*}"; }

volume_job="$(submit "${common[@]}" "${volume_opts[@]}" --job-name=gm-volume \
  --output="$output/logs/%x-%j.out" \
  "$here/mpi.sbatch" "$config" "$output" "$@" --stop-after volume)"
echo "volume $volume_job"

range="${share_first}-$((share_first + shares - 1))${GM_ARRAY_LIMIT:+%$GM_ARRAY_LIMIT}"
# A share is one process (grainmesh refuses --share under MPI): --ntasks=1
# comes last so it wins. The glue job defaults to one task but may be MPI.
shares_job="$(submit "${common[@]}" "${share_opts[@]}" --ntasks=1 --job-name=gm-share --array="$range" \
  --export=ALL,GM_SHARES="$shares" \
  --dependency="afterok:$volume_job" --kill-on-invalid-dep=yes \
  --output="$output/logs/%x-%A_%a.out" \
  "$here/mpi.sbatch" "$config" "$output" "$@")"
echo "shares $shares_job"

glue_job="$(submit "${common[@]}" --ntasks=1 "${glue_opts[@]}" --job-name=gm-glue \
  --dependency="afterok:$volume_job,afterany:$shares_job" --kill-on-invalid-dep=yes \
  --output="$output/logs/%x-%j.out" \
  "$here/mpi.sbatch" "$config" "$output" "$@")"
echo "glue $glue_job"
say "submitted volume $volume_job -> shares $shares_job (array $range) -> glue $glue_job; logs in $output/logs/"
