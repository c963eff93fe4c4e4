#!/usr/bin/env bash
# A study run as SLURM job arrays on a real (local, single-node) SLURM, killed and re-submitted:
# `aec study slurm` writes the study directory and its sbatch scripts, submit.sh submits the
# train array and the evaluate array after it; once a member's task has written a checkpoint
# the task is killed (scancel of the array task, or kill -9 of its aec process); when the queue
# is empty submit.sh is run again, and when that is done too every member must be finished and
# the killed member's files byte-identical to those of an uninterrupted `aec train` of its
# configuration and seed.
#
#   scripts/slurm-study-test.sh [scancel|kill9] [--study FILE] [--work DIR] [--keep]
#                               [--timeout SECONDS] [--delay SECONDS] [--no-slurm-start]
#
#   scancel           kill the task with `scancel JOBID_TASK` (SIGTERM, SIGKILL after KillWait;
#                     the default)
#   kill9             kill -9 the task's aec process (the task ends FAILED)
#   --study FILE      the study (default studies/smoke.toml)
#   --work DIR        working directory (default: a new one under $TMPDIR); kept on failure
#   --keep            keep the working directory after a success too
#   --timeout S       longest wait for each phase (default 1800)
#   --delay S         wait S seconds (fractions allowed) after the checkpoint before the kill
#                     (default 0: at once, between two checkpoints)
#   --no-slurm-start  use the SLURM that runs (default: scripts/slurm-local.sh start, as root)
#
# Environment: AEC, the aec binary (default target/release/aec). SLURM is left as it was
# found: when this script started it, it stops it again at the end.
#
# Exit status: 0 all checks passed; 1 a check failed (a command failed, a member is not
# finished, a file differs; the working directory is kept); 2 a usage error, a missing tool,
# or a test that could not be carried out (no task to kill before the train array ended).

set -euo pipefail
shopt -s nullglob

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"

AEC=${AEC:-target/release/aec}
MODE=scancel
STUDY=studies/smoke.toml
WORK=""
KEEP=0
TIMEOUT=1800
DELAY=0
SLURM_START=1

usage() {
    sed -n '2,/^$/{s/^# \{0,1\}//;p}' "$0" >&2
    exit 2
}

while (($#)); do
    case $1 in
    scancel | kill9) MODE=$1 ;;
    --study) STUDY=${2:?--study needs a file}; shift ;;
    --work) WORK=${2:?--work needs a directory}; shift ;;
    --keep) KEEP=1 ;;
    --timeout) TIMEOUT=${2:?--timeout needs seconds}; shift ;;
    --delay) DELAY=${2:?--delay needs seconds}; shift ;;
    --no-slurm-start) SLURM_START=0 ;;
    -h | --help) usage ;;
    *) echo "slurm-study-test: unknown argument $1" >&2; usage ;;
    esac
    shift
done

T0=$SECONDS
say() { printf '[%4ds] %s\n' $((SECONDS - T0)) "$*"; }
# die MESSAGE [STATUS]: the working directory is kept.
die() {
    printf '[%4ds] FAIL: %s\n' $((SECONDS - T0)) "$1" >&2
    exit "${2:-1}"
}

[[ -x $AEC ]] || die "aec binary $AEC not found or not executable (cargo build --release)" 2
AEC=$(cd "$(dirname "$AEC")" && pwd)/$(basename "$AEC")
export AEC
[[ -f $STUDY ]] || die "study $STUDY not found" 2
STUDY=$(cd "$(dirname "$STUDY")" && pwd)/$(basename "$STUDY")
[[ $TIMEOUT =~ ^[0-9]+$ ]] || die "--timeout wants whole seconds, not $TIMEOUT" 2
[[ $DELAY =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--delay wants seconds, not $DELAY" 2
command -v cmp >/dev/null || die "cmp not found" 2

# ---- SLURM --------------------------------------------------------------------------------------

# slurm-local.sh start installs SLURM if need be and is idempotent; it needs root. This script
# stops SLURM at its end only if SLURM did not answer before.
STARTED_SLURM=0
if ((SLURM_START)) && [[ $(id -u) -eq 0 ]]; then
    scontrol ping >/dev/null 2>&1 || STARTED_SLURM=1
    say "scripts/slurm-local.sh start"
    scripts/slurm-local.sh start || die "could not start SLURM" 2
fi
for tool in sbatch squeue scancel scontrol sinfo; do
    command -v "$tool" >/dev/null || die "$tool not found: SLURM is not installed (run as root)" 2
done
scontrol ping >/dev/null 2>&1 ||
    die "slurmctld does not answer (scontrol ping): scripts/slurm-local.sh start, as root" 2

# ---- the working directory, clean-up ------------------------------------------------------------

if [[ -z $WORK ]]; then
    WORK=$(mktemp -d "${TMPDIR:-/tmp}/aec-slurm-study.XXXXXX")
else
    mkdir -p "$WORK"
    [[ -z $(ls -A "$WORK") ]] || die "--work $WORK is not empty" 2
fi
WORK=$(cd "$WORK" && pwd)
DIR=$WORK/study
JOBS=() # array job ids this script submitted (cancelled on exit if still queued)

on_exit() {
    local status=$?
    # A failed test leaves no job of its own running.
    local ours
    ours=$(our_jobs 2>/dev/null | awk '{print $1}' | sort -u | tr '\n' ' ') || ours=""
    if [[ -n ${ours// /} ]]; then
        echo "cancelling the jobs left in the queue: $ours" >&2
        # shellcheck disable=SC2086
        scancel $ours 2>/dev/null || true
    fi
    cd "$ROOT"
    if ((STARTED_SLURM)); then
        "$ROOT"/scripts/slurm-local.sh stop >/dev/null 2>&1 || true
    fi
    if ((status == 0 && !KEEP)); then
        rm -rf "$WORK"
    else
        echo "working directory kept: $WORK" >&2
    fi
    echo "time taken: $((SECONDS - T0)) s ($MODE)" >&2
    exit "$status"
}
trap on_exit EXIT

# ---- the queue ----------------------------------------------------------------------------------

# Lines "ARRAYJOBID JOBID STATE REASON" of the queued or running jobs this script submitted.
our_jobs() {
    ((${#JOBS[@]})) || return 0
    squeue -h -o '%F %i %T %r' | awk -v ids=" ${JOBS[*]} " 'index(ids, " " $1 " ")'
}

# Waits until no job of ours is queued or running. A job that stays pending because its
# dependency can never be satisfied (afterok on a train array with a killed task) is reported
# and cancelled: the round is over, but submit.sh left it behind, which is a failure (counted
# in LEFT_BEHIND).
LEFT_BEHIND=0
wait_queue_empty() {
    local what=$1 deadline=$((SECONDS + TIMEOUT)) jobs active
    while ((SECONDS < deadline)); do
        jobs=$(our_jobs)
        [[ -z $jobs ]] && return 0
        active=$(awk '$4 != "DependencyNeverSatisfied"' <<<"$jobs")
        if [[ -z $active ]]; then
            printf '%s\n' "$jobs" >&2
            say "FAIL: after $what these jobs stay pending for good (DependencyNeverSatisfied):" \
                "submit.sh should not leave them (--kill-on-invalid-dep=yes, or afterany);" \
                "cancelling them"
            LEFT_BEHIND=$((LEFT_BEHIND + 1))
            # The array job ids (a pending range prints as 123_[0-3], a glob).
            # shellcheck disable=SC2046
            scancel $(awk '{print $1}' <<<"$jobs" | sort -u) || true
            sleep 1
        fi
        sleep 2
    done
    squeue >&2 || true
    die "$what: the queue still holds our jobs after ${TIMEOUT}s"
}

# Runs submit.sh and adds the array job ids it prints (`train JOBID`, `evaluate JOBID`) to JOBS.
submit() {
    local out train evaluate
    out=$(bash "$DIR/slurm/submit.sh") || die "submit.sh failed"
    printf '%s\n' "$out" | sed 's/^/  submit.sh: /'
    train=$(awk '$1 == "train" {print $2}' <<<"$out" | cut -d';' -f1)
    evaluate=$(awk '$1 == "evaluate" {print $2}' <<<"$out" | cut -d';' -f1)
    [[ $train =~ ^[0-9]+$ ]] || die "submit.sh printed no 'train JOBID' line"
    JOBS+=("$train")
    TRAIN=$train
    if [[ $evaluate =~ ^[0-9]+$ ]]; then
        JOBS+=("$evaluate")
    else
        say "note: submit.sh printed no 'evaluate JOBID' line"
    fi
}

# ---- the study ----------------------------------------------------------------------------------

say "aec study slurm $STUDY --out $DIR ($MODE)"
"$AEC" study slurm "$STUDY" --out "$DIR" --partition debug --time 0:30:00 --cpus-per-task 1 ||
    die "aec study slurm failed"
# The resolved study (study.toml, or study.json) and the scripts; evaluate.sbatch only when
# the study has test-only members.
[[ -f $DIR/study.toml || -f $DIR/study.json ]] || die "aec study slurm wrote no study file in $DIR"
for f in slurm/train.sbatch slurm/submit.sh; do
    [[ -f $DIR/$f ]] || die "aec study slurm wrote no $DIR/$f"
done
[[ -f $DIR/slurm/evaluate.sbatch ]] || say "note: no slurm/evaluate.sbatch (no test-only members?)"

# The task logs go where the sbatch scripts say; submit from the working directory so that
# relative defaults (slurm-%A_%a.out) land in it too.
cd "$WORK"
say "round 1: bash $DIR/slurm/submit.sh"
submit
TRAIN1=$TRAIN

# ---- the kill -----------------------------------------------------------------------------------

# A trained member whose train task runs and has written a checkpoint that is not its last
# (summary.json, written after each checkpoint, says how far it is): the writer's pid is in the
# member's lock file .aec-run (held while it runs), the task is in the process's environment.
# Sets VICTIM (the member's directory), PID and TASK (ARRAYJOBID_TASKID).
find_victim() {
    local ckpt member pid env array task at total
    for ckpt in "$DIR"/*/seed-*/checkpoint.bin; do
        member=${ckpt%/checkpoint.bin}
        at=$(sed -n 's/.*"iterations_done": *\([0-9]*\).*/\1/p' "$member/summary.json" 2>/dev/null)
        total=$(sed -n 's/.*"iterations_total": *\([0-9]*\).*/\1/p' "$member/summary.json" 2>/dev/null)
        [[ $at =~ ^[0-9]+$ && $total =~ ^[0-9]+$ ]] || continue
        ((at < total)) || continue
        [[ -s $member/.aec-run ]] || continue
        pid=$(tr -dc '0-9' <"$member/.aec-run")
        [[ -n $pid && -r /proc/$pid/environ ]] || continue
        tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -q -- '--train' || continue
        env=$(tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null) || continue
        array=$(sed -n 's/^SLURM_ARRAY_JOB_ID=//p' <<<"$env")
        task=$(sed -n 's/^SLURM_ARRAY_TASK_ID=//p' <<<"$env")
        [[ $array == "$TRAIN1" && $task =~ ^[0-9]+$ ]] || continue
        VICTIM=$member PID=$pid TASK=${array}_$task
        return 0
    done
    return 1
}

deadline=$((SECONDS + TIMEOUT))
until find_victim; do
    ((SECONDS < deadline)) || die "no train task with a checkpoint after ${TIMEOUT}s" 2
    if [[ -z $(our_jobs | awk -v t="$TRAIN1" '$1 == t') ]]; then
        die "the train array ended before a task could be killed (members too short?)" 2
    fi
    sleep 0.2
done
MEMBER=${VICTIM#"$DIR"/}
SEED=${MEMBER##*/seed-}
if [[ $DELAY != 0 ]]; then
    say "member $MEMBER (task $TASK) has a checkpoint; killing it in ${DELAY}s"
    sleep "$DELAY"
fi
say "killing member $MEMBER (task $TASK, aec pid $PID) by $MODE"
case $MODE in
scancel) scancel "$TASK" || die "scancel $TASK failed (the task ended first?)" 2 ;;
kill9) kill -9 "$PID" || die "kill -9 $PID failed (the process ended first)" 2 ;;
esac

say "waiting for round 1 to leave the queue"
wait_queue_empty "round 1"
# How SLURM saw the killed task (without accounting, scontrol knows a finished task for
# MinJobAge seconds only).
info=$(scontrol show job "$TASK" 2>/dev/null |
    grep -Eo 'JobState=[A-Z_]+|Reason=[A-Za-z]+|ExitCode=[0-9:]+' | tr '\n' ' ') || true
echo "  task $TASK: ${info:-no longer known to slurmctld}"
set +e
"$AEC" study status "$DIR"
status=$?
set -e
case $status in
3) say "round 1 left the study unfinished, as it should (status exit 3)" ;;
0) say "note: round 1 finished every member: the kill came after $MEMBER's last checkpoint" ;;
*) die "aec study status exited $status after round 1" ;;
esac

# ---- round 2 ------------------------------------------------------------------------------------

say "round 2: bash $DIR/slurm/submit.sh"
submit
wait_queue_empty "round 2"
set +e
"$AEC" study status "$DIR"
status=$?
set -e
((status == 0)) || die "aec study status exited $status after round 2: a member is not finished"

# ---- the uninterrupted reference ----------------------------------------------------------------

say "reference: aec train --config $MEMBER/config.toml --seed $SEED"
"$AEC" train --config "$VICTIM/config.toml" --seed "$SEED" --out "$WORK/reference" \
    >"$WORK/reference.log" 2>&1 || { tail -n 20 "$WORK/reference.log" >&2; die "aec train failed"; }

FAILED=$LEFT_BEHIND
for f in metrics.csv tests.csv checkpoint.bin; do
    if cmp "$VICTIM/$f" "$WORK/reference/$f"; then
        echo "PASS $f ($MEMBER)"
    else
        echo "FAIL $f ($MEMBER differs from the uninterrupted run)"
        FAILED=$((FAILED + 1))
    fi
done
((LEFT_BEHIND == 0)) || echo "FAIL submit.sh left $LEFT_BEHIND job(s) pending for good after a kill"
((FAILED == 0)) || die "$FAILED check(s) failed"
say "PASS: $MEMBER killed by $MODE, re-submitted, identical to an uninterrupted run"
