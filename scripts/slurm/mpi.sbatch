#!/usr/bin/env bash
# One grainmesh run as one Slurm job: every task of the allocation is an MPI
# rank of `grainmesh run` (rank 0 coordinates, interpolation gaps and facet
# batches are spread over the ranks, rank 0 glues and writes the outputs), and
# each rank runs SLURM_CPUS_PER_TASK TBB threads. See docs/cluster.md.
#
#   sbatch [SBATCH OPTIONS] scripts/slurm/mpi.sbatch CONFIG OUTPUT [RUN OPTIONS...]
#
#   CONFIG   run configuration (TOML), e.g. config/demo.toml
#   OUTPUT   output folder (passed as --set output.folder=...); its work/
#            subfolder holds the resumable state, so it must be on a filesystem
#            that every node of the job sees (not node-local /tmp)
#   RUN OPTIONS  more `grainmesh run` options, e.g. --set input.path="..."
#
# Relative paths are taken from the folder sbatch was called in. Command-line
# sbatch options override the #SBATCH defaults below, e.g.
#   sbatch -N 2 --ntasks-per-node=4 -c 8 --mem-per-cpu=3G -t 1-00:00:00 \
#     scripts/slurm/mpi.sbatch my.toml /shared/run1 --set input.path=\"/shared/in.h5\"
#
# The run always passes --resume (safe on a first run), so submitting the same
# command again after a failure, a dead node or the time limit continues from
# the units already in OUTPUT/work/.
#
# Environment (exported into the job by sbatch):
#   GRAINMESH          the binary (default: `grainmesh` on PATH, else
#                      build/src/grainmesh under the submit folder)
#   GM_LAUNCHER        auto (default) | srun | mpirun. auto: `srun --mpi=pmix`
#                      when this Slurm has the pmix plugin, otherwise mpirun
#                      (Open MPI starts its daemons through Slurm by itself)
#   GM_THREADS         TBB threads per rank (default SLURM_CPUS_PER_TASK)
#   GM_MEMORY_LIMIT    resources.memory_limit per rank: `slurm` (default) is
#                      GM_MEMORY_FRACTION (default 80) percent of the memory
#                      Slurm gives one task; `config` keeps the configuration's
#                      value; anything else (e.g. 6GiB) is passed as it is.
#                      The outputs depend on this budget (in-memory or block
#                      glue), so compare runs only at the same value.
#   GM_TIME_MARGIN     seconds before the job's time limit at which the run
#                      stops at a unit boundary (--max-time; exit code 5,
#                      resubmit to continue); 0 turns it off (default 300)
#   GM_SHARES          job-array use (scripts/slurm/array.sh): run only share
#                      SLURM_ARRAY_TASK_ID of GM_SHARES (--share I/N)
#   GM_DRY_RUN         1: print the launch command instead of running it
#
# Exit code: grainmesh's (docs/configuration.md); 5 means stopped early,
# resubmit to continue.
#
#SBATCH --job-name=grainmesh
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=8
# Memory: none asked here, so the cluster's default per CPU applies unless the
# command line gives --mem-per-cpu or --mem (an #SBATCH memory line would make
# sbatch reject the other form). grainmesh's budget follows whichever is given.
##SBATCH --mem-per-cpu=3G
#SBATCH --time=12:00:00
#SBATCH --output=grainmesh-%j.out
set -euo pipefail

log() { echo "[mpi.sbatch $(date +%H:%M:%S)] $*" >&2; }
die() { log "error: $*"; exit 2; }

[ $# -ge 2 ] || die "usage: sbatch scripts/slurm/mpi.sbatch CONFIG OUTPUT [RUN OPTIONS...]"
config="$1" output="$2"
shift 2
[ -n "${SLURM_JOB_ID:-}" ] || [ "${GM_DRY_RUN:-0}" = 1 ] || die "not inside a Slurm job: submit with sbatch"
[ -r "$config" ] || die "configuration '$config' not readable (from $(pwd))"

# A TOML basic string for --set (paths may hold spaces, quotes, backslashes).
toml_string() { local s="${1//\\/\\\\}"; s="${s//\"/\\\"}"; printf '"%s"' "$s"; }

gm="${GRAINMESH:-}"
if [ -z "$gm" ]; then
  if command -v grainmesh >/dev/null 2>&1; then gm="$(command -v grainmesh)"
  else gm="${SLURM_SUBMIT_DIR:-$PWD}/build/src/grainmesh"; fi
fi
[ -x "$gm" ] || die "grainmesh binary '$gm' not executable (set GRAINMESH)"

ntasks="${SLURM_NTASKS:-1}"
cpus="${SLURM_CPUS_PER_TASK:-}"

# Two copies of a binary without MPI would each run the whole pipeline into the
# same folder. A script (e.g. a wrapper) cannot be checked and is trusted.
if [ "$ntasks" -gt 1 ] && libraries="$(ldd "$gm" 2>/dev/null)" && [[ "$libraries" != *libmpi* ]]; then
  die "$ntasks tasks but '$gm' is not linked with MPI; rebuild with MPI support or submit with --ntasks=1"
fi

sets=(--set "output.folder=$(toml_string "$output")")

threads="${GM_THREADS:-$cpus}"
if [ -n "$threads" ]; then sets+=(--set "resources.threads=$threads")
else log "warning: no --cpus-per-task and no GM_THREADS: resources.threads stays as configured"; fi

# Memory Slurm gives one task, in MiB: --mem-per-cpu times cpus per task, or
# --mem (per node) over the most tasks any node runs.
task_memory_mib() {
  if [ -n "${SLURM_MEM_PER_CPU:-}" ]; then echo $((SLURM_MEM_PER_CPU * ${cpus:-1})); return; fi
  [ -n "${SLURM_MEM_PER_NODE:-}" ] || return 1
  local most=1 field count
  IFS=, read -r -a fields <<<"${SLURM_TASKS_PER_NODE:-1}"
  for field in "${fields[@]}"; do count="${field%%(*}"; [ "$count" -gt "$most" ] && most="$count"; done
  echo $((SLURM_MEM_PER_NODE / most))
}
memory="${GM_MEMORY_LIMIT:-slurm}"
case "$memory" in
  config) ;;
  slurm)
    if mib="$(task_memory_mib)" && [ "$mib" -gt 0 ]; then
      sets+=(--set "resources.memory_limit=\"$((mib * ${GM_MEMORY_FRACTION:-80} / 100))MiB\"")
    else
      log "warning: Slurm set no memory per task: resources.memory_limit stays as configured"
    fi ;;
  *) sets+=(--set "resources.memory_limit=$(toml_string "$memory")") ;;
esac

# Seconds left in this job (squeue %L: [days-]hours:minutes:seconds, or fewer fields).
time_left_seconds() {
  local left rest d=0 h=0 m=0 s=0
  left="$(squeue -h -j "$SLURM_JOB_ID" -o %L 2>/dev/null)" || return 1
  [[ "$left" =~ ^[0-9:-]+$ ]] || return 1
  rest="$left"
  if [[ "$rest" == *-* ]]; then d="${rest%%-*}"; rest="${rest#*-}"; fi
  IFS=: read -r -a parts <<<"$rest"
  case ${#parts[@]} in
    3) h="${parts[0]}" m="${parts[1]}" s="${parts[2]}" ;;
    2) m="${parts[0]}" s="${parts[1]}" ;;
    1) s="${parts[0]}" ;;
  esac
  echo $(( ((10#$d * 24 + 10#$h) * 60 + 10#$m) * 60 + 10#$s ))
}
extra=(--resume)
margin="${GM_TIME_MARGIN:-300}"
if [ "$margin" -gt 0 ] && [ -n "${SLURM_JOB_ID:-}" ] && left="$(time_left_seconds)"; then
  if [ "$left" -gt $((2 * margin)) ]; then extra+=(--max-time $((left - margin)))
  else log "warning: only ${left}s left in the job; no --max-time"; fi
fi

if [ -n "${GM_SHARES:-}" ]; then
  [ -n "${SLURM_ARRAY_TASK_ID:-}" ] || die "GM_SHARES set outside a job array"
  [ "$ntasks" -eq 1 ] || die "a share of a job array is one process, not $ntasks tasks (submit with --ntasks=1)"
  extra+=(--share "${SLURM_ARRAY_TASK_ID}/${GM_SHARES}")
fi

# Open MPI refuses to start as root unless told (containers, the local test cluster).
if [ "$(id -u)" -eq 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi

launcher="${GM_LAUNCHER:-auto}"
if [ "$launcher" = auto ]; then
  if srun --mpi=list 2>&1 | grep -qw pmix; then launcher=srun
  elif command -v mpirun >/dev/null 2>&1; then launcher=mpirun
  elif [ "$ntasks" -eq 1 ]; then launcher=srun
  else die "this Slurm has no pmix plugin and there is no mpirun: cannot start $ntasks ranks"; fi
fi
case "$launcher" in
  # -K: one rank dying ends the step instead of leaving the others waiting on it.
  srun) launch=(srun --mpi=pmix --kill-on-bad-exit=1 --ntasks="$ntasks" ${cpus:+--cpus-per-task="$cpus"}) ;;
  # Open MPI binds each rank to one core by default (np <= 2) or one socket,
  # which would squeeze a rank's TBB threads; the allocation confines the job.
  mpirun) launch=(mpirun -np "$ntasks" --bind-to none) ;;
  *) die "GM_LAUNCHER must be auto, srun or mpirun, not '$launcher'" ;;
esac

command=("${launch[@]}" "$gm" run "$config" "${sets[@]}" "$@" "${extra[@]}")
log "job ${SLURM_JOB_ID:-none}${SLURM_ARRAY_TASK_ID:+ (array task $SLURM_ARRAY_TASK_ID)}: $ntasks rank(s) x ${threads:-?} thread(s) on ${SLURM_JOB_NODELIST:-?}"
log "output folder $(realpath -m "$output")"
log "running: ${command[*]}"
[ "${GM_DRY_RUN:-0}" = 1 ] && exit 0

rc=0
"${command[@]}" || rc=$?
case $rc in
  0) log "done" ;;
  5) log "stopped at a unit boundary (exit 5): resubmit the same command to continue" ;;
  *) log "grainmesh exited with code $rc (see docs/configuration.md, exit codes; the run log is $(realpath -m "$output")/run.log)" ;;
esac
exit $rc
