#!/usr/bin/env bash
# End-to-end test of the Slurm scripts on a one-node cluster on this machine
# (scripts/slurm/local_cluster.sh): synthesises a small sparse Voronoi volume,
# runs a single-process reference `grainmesh run`, then the same run through
# real Slurm jobs and compares the sha256 of surface.ply and surface.drc with
# the reference. Exits non-zero on any job failure or mismatch, saying why.
#
# Scenarios (--paths, default all):
#   mpi         one MPI job (mpi.sbatch, --ranks ranks)
#   array       the job-array path (array.sh: volume -> --shares tasks -> glue)
#   mpi-kill    a --stop-after volume job, then an MPI job whose rank 1 is
#               killed (kill -9) after its first facet batch (grainmesh's
#               --debug-pause-* hooks, which count every unit a process runs);
#               that job must fail, and a second submission of the same run
#               (--resume) must finish with the reference's outputs.
#               Needs --ranks >= 2.
#   array-dead  the job-array path with array task 1 cancelled before it
#               starts: the glue job must compute its units. Needs --shares >= 2.
#
#   scripts/slurm/test_local.sh [--binary PATH] [--work DIR] [--ranks R] [--shares N]
#                               [--paths LIST] [--size XxYxZ] [--grains G] [--keep]
#                               [--stop-cluster]
#
#   --binary PATH   grainmesh to test (default build/src/grainmesh); must be
#                   built with MPI for --ranks > 1
#   --work DIR      test folder (default: a new folder under /tmp, removed on
#                   success unless --keep)
#   --ranks R       MPI ranks of the MPI jobs (default 2)
#   --shares N      array tasks (default 2)
#   --paths LIST    comma-separated scenarios (default mpi,array,mpi-kill,array-dead)
#   --size, --grains  the synthetic volume (default 48x48x21, 60 grains)
#   --stop-cluster  tear the cluster down afterwards even if it was up before
#                   (it is torn down anyway when this script started it)
#
# Every job has 1 CPU per rank and the reference's memory budget
# (GM_MEMORY_LIMIT=config: 1GiB from the test configuration), so the outputs
# must be byte-identical. Needs root (it installs and starts Slurm).
# Environment: GM_TEST_TIMEOUT seconds to wait for the jobs (default 1200).
# The last line is "slurm: P passed, F failed".
set -euo pipefail

# Run by ctest (tests/CMakeLists.txt) as part of scripts/test.sh; exit code 77
# marks the test skipped: GRAINMESH_SKIP_SLURM_TEST=1, or not root and Slurm
# not installed.
if [ "${GRAINMESH_SKIP_SLURM_TEST:-0}" = 1 ]; then
  echo "test_local: skipped (GRAINMESH_SKIP_SLURM_TEST=1)"; exit 77
fi
if [ "$(id -u)" -ne 0 ] && ! command -v slurmctld >/dev/null 2>&1; then
  echo "test_local: skipped (needs root to install and start Slurm)"; exit 77
fi

repo="$(cd "$(dirname "$0")/../.." && pwd)"
here="$repo/scripts/slurm"
binary="$repo/build/src/grainmesh"
work="" keep=0 ranks=2 shares=2 size=48x48x21 grains=60 stop_cluster=0 paths=mpi,array,mpi-kill,array-dead
while [ $# -gt 0 ]; do
  case "$1" in
    --binary) binary="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    --ranks) ranks="$2"; shift 2 ;;
    --shares) shares="$2"; shift 2 ;;
    --paths) paths="$2"; shift 2 ;;
    --size) size="$2"; shift 2 ;;
    --grains) grains="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    --stop-cluster) stop_cluster=1; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "test_local: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done

say() { echo "test_local: $*" >&2; }
failures=() passes=0
fail() { say "FAIL: $*"; failures+=("$*"); }
pass() { passes=$((passes + 1)); }
wanted() { [[ ",$paths," == *",$1,"* ]]; }

binary="$(realpath "$binary")" || { say "binary not found"; exit 2; }
[ -x "$binary" ] || { say "binary '$binary' not executable"; exit 2; }
if [ -z "$work" ]; then work="$(mktemp -d /tmp/gm-slurm-test.XXXXXX)"; else mkdir -p "$work"; work="$(realpath "$work")"; fi
say "binary $binary, test folder $work, scenarios $paths"
if wanted mpi-kill && [ "$ranks" -lt 2 ]; then say "mpi-kill needs --ranks >= 2: skipped"; paths="${paths//mpi-kill/}"; fi
if wanted array-dead && [ "$shares" -lt 2 ]; then say "array-dead needs --shares >= 2: skipped"; paths="${paths//array-dead/}"; fi

jobs=()  # every job id submitted, to wait for
cluster_was_up=0
sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && cluster_was_up=1
t0=$(date +%s)
bash "$here/local_cluster.sh" start
say "cluster ready after $(( $(date +%s) - t0 )) s"
finish() {
  if [ $stop_cluster -eq 1 ] || [ $cluster_was_up -eq 0 ]; then bash "$here/local_cluster.sh" stop || true; fi
}
trap finish EXIT
# Interrupted: cancel the jobs submitted so far (the EXIT trap then runs).
trap 'say "interrupted: cancelling ${jobs[*]:-no jobs}"; [ ${#jobs[@]} -eq 0 ] || scancel "${jobs[@]}" 2>/dev/null; exit 130' INT TERM

# The data and the configuration every run shares; each run gets its own output folder.
"$binary" synth voronoi --size "$size" --grains "$grains" --keep-every 5 --seed 7 -o "$work/voronoi.h5" >"$work/synth.log" 2>&1 ||
  { cat "$work/synth.log" >&2; say "synth failed"; exit 1; }
cat >"$work/test.toml" <<EOF
version = 1
[input]
path = "$work/voronoi.sparse.h5"
[output]
folder = "$work/unused"
[resources]
threads = 1
memory_limit = "1GiB"
EOF

say "reference: single-process grainmesh run"
t0=$(date +%s)
if ! "$binary" run "$work/test.toml" --set "output.folder=\"$work/reference\"" >"$work/reference.log" 2>&1; then
  tail -20 "$work/reference.log" >&2; say "FAIL: the reference run failed (log $work/reference.log)"; exit 1
fi
say "reference took $(( $(date +%s) - t0 )) s"

export GRAINMESH="$binary" GM_MEMORY_LIMIT=config GM_TIME_MARGIN=0
per_rank=(--cpus-per-task=1 --mem-per-cpu=2G --time=30)
declare -A job_name=()  # id -> what it is, for messages
declare -A job_expect=() # id -> ok | dies | task1-cancelled
add_job() { jobs+=("$1"); job_name[$1]="$2"; job_expect[$1]="$3"; }
submit_mpi() {  # submit_mpi NAME OUTPUT [sbatch options...] -- [run options...]
  local name="$1" out="$2" id sbatch_opts=()
  shift 2
  while [ $# -gt 0 ] && [ "$1" != -- ]; do sbatch_opts+=("$1"); shift; done
  [ $# -gt 0 ] && shift
  id="$(sbatch --parsable --chdir="$work" --ntasks="$ranks" "${per_rank[@]}" --job-name="gm-$name" \
    --output="$work/$name-%j.out" "${sbatch_opts[@]}" "$here/mpi.sbatch" "$work/test.toml" "$out" "$@")"
  echo "${id%%;*}"
}
submit_array() {  # submit_array NAME OUTPUT; prints "volume ID" "shares ID" "glue ID"
  (cd "$work" && GM_VOLUME_SBATCH="--ntasks=$ranks ${per_rank[*]}" GM_SHARE_SBATCH="${per_rank[*]}" \
    GM_GLUE_SBATCH="${per_rank[*]}" bash "$here/array.sh" "$work/test.toml" "$2" "$shares")
}

if wanted mpi; then
  id="$(submit_mpi mpi "$work/mpi")"; add_job "$id" "mpi job" ok
  say "mpi: job $id ($ranks rank(s))"
fi
if wanted array; then
  submitted="$(submit_array array "$work/array")" || { say "FAIL: array.sh failed"; exit 1; }
  while read -r what id; do add_job "$id" "array $what job" ok; done <<<"$submitted"
  say "array: jobs $(tr '\n' ' ' <<<"$submitted")"
fi
pause_marker="$work/mpi-kill.pause" killed=0
if wanted mpi-kill; then
  rm -f "$pause_marker"
  # The volume first, so that the first unit rank 1 runs next is a facet batch.
  volume="$(submit_mpi mpi-kill "$work/mpi-kill" -- --stop-after volume)"
  add_job "$volume" "mpi-kill volume job" ok
  first="$(submit_mpi mpi-kill "$work/mpi-kill" --dependency="afterok:$volume" --kill-on-invalid-dep=yes -- \
    --debug-pause-after-batches 1 --debug-pause-marker "$pause_marker" --debug-pause-rank 1)"
  add_job "$first" "mpi-kill job (rank 1 killed)" dies
  again="$(submit_mpi mpi-kill "$work/mpi-kill" --dependency="afterany:$first")"
  add_job "$again" "mpi-kill resubmitted job" ok
  say "mpi-kill: job $volume (volume), job $first (rank 1 to be killed), then job $again (--resume)"
fi
if wanted array-dead; then
  submitted="$(submit_array array-dead "$work/array-dead")" || { say "FAIL: array.sh failed"; exit 1; }
  while read -r what id; do
    if [ "$what" = shares ]; then
      if scancel "${id}_1"; then add_job "$id" "array-dead shares job" task1-cancelled
      else fail "array-dead: scancel ${id}_1 failed"; add_job "$id" "array-dead shares job" ok; fi
    else add_job "$id" "array-dead $what job" ok; fi
  done <<<"$submitted"
  say "array-dead: jobs $(tr '\n' ' ' <<<"$submitted")(task 1 cancelled)"
fi

# Prints "STATE EXITCODE TASK STDOUT" for a job, one line per array task
# (TASK '-' for a plain job). Job records stay in slurmctld for MinJobAge
# (600 s in the local cluster).
job_states() {
  local line state code task stdout
  while read -r line; do
    state="$(grep -o 'JobState=[A-Z_]*' <<<"$line" | cut -d= -f2)"
    code="$(grep -o ' ExitCode=[0-9:]*' <<<"$line" | cut -d= -f2)"
    task="$(grep -o 'ArrayTaskId=[0-9-]*' <<<"$line" | cut -d= -f2)"
    stdout="$(grep -o 'StdOut=[^ ]*' <<<"$line" | cut -d= -f2)"
    echo "$state $code ${task:--} $stdout"
  done < <(scontrol show job -o "$1" 2>/dev/null)
}
deadline=$(( $(date +%s) + ${GM_TEST_TIMEOUT:-1200} ))
t0=$(date +%s)
while :; do
  if [ $killed -eq 0 ] && [ -s "$pause_marker" ]; then
    pid="$(cat "$pause_marker")"
    say "mpi-kill: rank 1 (pid $pid) paused after its first facet batch: kill -9"
    kill -9 "$pid" || true
    killed=1
  fi
  active=0
  for id in "${jobs[@]}"; do
    if job_states "$id" | grep -qE '^(PENDING|RUNNING|CONFIGURING|COMPLETING|REQUEUED|RESIZING|SUSPENDED) '; then active=1; fi
  done
  [ $active -eq 0 ] && break
  if [ "$(date +%s)" -gt "$deadline" ]; then
    fail "jobs still running after ${GM_TEST_TIMEOUT:-1200} s"; squeue >&2 || true; scancel "${jobs[@]}" || true; break
  fi
  sleep 2
done
say "jobs ended after $(( $(date +%s) - t0 )) s"

show_log() { [ -f "$1" ] && { say "  last lines of $1:"; tail -6 "$1" | sed 's/^/    /' >&2; }; return 0; }
for id in "${jobs[@]}"; do
  states="$(job_states "$id")"
  [ -n "$states" ] || { fail "${job_name[$id]} $id: no record left in slurmctld"; continue; }
  while read -r state code task stdout; do
    what="${job_name[$id]} $id"; [ "$task" = - ] || what="${job_name[$id]} ${id}_$task"
    case "${job_expect[$id]}" in
      dies)
        if [ "$state" = COMPLETED ]; then fail "$what completed: rank 1 never paused to be killed"
        elif [ $killed -eq 0 ]; then fail "$what ended $state without its rank being killed"; show_log "$stdout"
        else pass; say "$what ended $state after the kill, as expected"; fi ;;
      task1-cancelled)
        if [ "$task" = 1 ]; then
          if [ "$state" = CANCELLED ]; then pass; else fail "$what ended $state, expected CANCELLED"; fi
        elif [ "$state" != COMPLETED ] || [ "$code" != 0:0 ]; then fail "$what ended $state with exit code $code"; show_log "$stdout"
        else pass; fi ;;
      *)
        if [ "$state" != COMPLETED ] || [ "$code" != 0:0 ]; then fail "$what ended $state with exit code $code"; show_log "$stdout"
        else pass; fi ;;
    esac
  done <<<"$states"
  # slurmctld drops the record of an array task cancelled while pending.
  if [ "${job_expect[$id]}" = task1-cancelled ] && ! grep -q '^[A-Z_]* [0-9:]* 1 ' <<<"$states"; then
    pass; say "${job_name[$id]} ${id}_1 cancelled before it started (record gone), as intended"
  fi
done

compare() {  # compare SCENARIO FOLDER
  local name="$1" folder="$2" file ref got
  for file in surface.ply surface.drc; do
    if [ ! -f "$folder/$file" ]; then fail "$name: no $folder/$file"; continue; fi
    ref="$(sha256sum <"$work/reference/$file" | cut -d' ' -f1)"
    got="$(sha256sum <"$folder/$file" | cut -d' ' -f1)"
    if [ "$ref" = "$got" ]; then say "$name: $file identical to the reference (${ref:0:16})"; pass
    else fail "$name: $file differs from the reference ($got vs $ref)"; fi
  done
}
for scenario in mpi array mpi-kill array-dead; do
  if wanted "$scenario"; then compare "$scenario" "$work/$scenario"; fi
done

if [ ${#failures[@]} -gt 0 ]; then
  say "${#failures[@]} failure(s); job logs: $work/*.out, $work/*/logs/; run.log in each output folder"
  for f in "${failures[@]}"; do say "  - $f"; done
  echo "slurm: $passes passed, ${#failures[@]} failed"
  exit 1
fi
echo "slurm: $passes passed, 0 failed"
[ $keep -eq 1 ] || rm -rf "$work"
