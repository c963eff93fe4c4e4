#!/usr/bin/env bash
# Kill campaign (issue 15): one run of a tiny configuration is killed at 20 moments (SIGKILL,
# SIGTERM and SIGINT; during start-up, training, test points and checkpoint writes) and
# continued each time (`aec train` again while the directory has no config.toml, `aec resume`
# after); at the end its files must be byte-identical to those of an uninterrupted run.
#
#   scripts/kill-campaign.sh [--aec PATH] [--seed N] [--kills N] [--skip KINDS] [--work DIR] [--keep]
#   scripts/kill-campaign.sh --print-config
#
#   --aec PATH      the aec binary (default: $AEC_BIN, else `cargo build --release` here)
#   --seed N        seed of the plan: signals, moments, delays (bash $RANDOM; default 15)
#   --run-seed N    seed of the run itself (default 3)
#   --kills N       number of kills, at least 14 (default 20)
#   --skip KINDS    comma-separated moment kinds to leave out of the plan (claim, config, retest,
#                   final; see below): a failure at one kind can be set aside to see whether the
#                   others hold
#   --work DIR      working directory (default: a new one under $TMPDIR); kept on failure
#   --keep          keep the working directory after a success too
#   --print-config  print the run's configuration (TOML) and exit
#
# The moment kinds of the plan:
#   start   a random delay after the process starts (a first `train`: mostly before config.toml)
#   claim   SIGKILL as soon as .aec-run appears (a `train`: the directory claimed, no config.toml)
#   config  SIGKILL as soon as config.toml appears (a `train`: between config.toml and seed)
#   test    a random moment in the first half of a test point (0, the middle, the end)
#   retest  SIGKILL as soon as checkpoint.bin.tmp appears after a test point that a graceful
#           signal made the run abandon (the checkpoint that follows the repeated test)
#   delay   a random delay (under a checkpoint period) after a given checkpoint
#   tmp     as soon as checkpoint.bin.tmp appears (the CSV rows are appended, the checkpoint
#           is being written)
#   ckpt    as soon as checkpoint.bin is replaced (its .tmp renamed; summary.json is written next)
#   final   SIGKILL as soon as checkpoint.bin is replaced after the last test point
# The plan is seeded; when a kill lands depends on the machine, so each kill's line says what
# the files and the log show it hit. A skipped claim or config becomes a start, a skipped
# retest or final a second kill during the same test point. Half of the kills are SIGKILL, a
# fifth SIGINT, the rest SIGTERM.
#
# Exit status: 0 every kill recovered and the files identical; 1 a check failed (aec exited
# wrongly, a resume was refused, a file differs); 2 a usage error, a missing tool, or a plan
# that could not be carried out (the run ended before a kill).

set -euo pipefail
shopt -s nullglob

# The configuration: ExperimentConfig::tiny() made longer, as tests/kill_resume.rs runs it.
readonly ITERATIONS=1200 CHECKPOINT_EVERY=100 TEST_POINTS=2
readonly MID_TEST=$((ITERATIONS / TEST_POINTS))

print_config() {
    cat <<EOF
# ExperimentConfig::tiny() with ${ITERATIONS} iterations, a checkpoint every ${CHECKPOINT_EVERY},
# test points at 0, ${MID_TEST} and ${ITERATIONS} and centred features, as tests/kill_resume.rs
# runs it (tests/kill_campaign.rs checks that the two agree). Every other key: the paper's value.
[training]
iterations = ${ITERATIONS}
interval = 20
metrics_window = 20
checkpoint_every = ${CHECKPOINT_EVERY}
test_points = ${TEST_POINTS}

[testing]
velocity_fractions = [1.0]
iterations = 3

[textures]
train = 3
test = 1
size = 128

[[scales]]
name = "coarse"
window = 128
reductions = 2
patch = 8
stride = 4
atoms = 40

[[scales]]
name = "fine"
window = 64
reductions = 0
patch = 8
stride = 4
atoms = 40

[agent]
feature_centering = 0.01
EOF
}

usage() {
    sed -n '2,/^$/{s/^# \{0,1\}//;p}' "${BASH_SOURCE[0]}"
    exit "${1:-0}"
}

die() {
    echo "kill-campaign: $*" >&2
    exit 2
}

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
AEC=${AEC_BIN:-}
PLAN_SEED=15
RUN_SEED=3
KILLS=20
SKIP=","
WORK=""
KEEP=0
while (($#)); do
    case $1 in
    --aec) AEC=${2:?--aec needs a path}; shift 2 ;;
    --seed) PLAN_SEED=${2:?--seed needs a number}; shift 2 ;;
    --run-seed) RUN_SEED=${2:?--run-seed needs a number}; shift 2 ;;
    --kills) KILLS=${2:?--kills needs a number}; shift 2 ;;
    --skip) SKIP=",${2:?--skip needs kinds},"; shift 2 ;;
    --work) WORK=${2:?--work needs a directory}; shift 2 ;;
    --keep) KEEP=1; shift ;;
    --print-config) print_config; exit 0 ;;
    -h | --help) usage 0 ;;
    *) echo "kill-campaign: unknown argument $1" >&2; usage 2 >&2 ;;
    esac
done
[[ $PLAN_SEED =~ ^[0-9]+$ && $RUN_SEED =~ ^[0-9]+$ ]] || die "seeds must be whole numbers"
if ! [[ $KILLS =~ ^[0-9]+$ ]] || ((KILLS < 14)); then die "--kills must be a whole number, at least 14"; fi
# shellcheck disable=SC2086 # split the list on purpose
for kind in ${SKIP//,/ }; do
    case $kind in
    claim | config | retest | final) ;;
    *) die "--skip: $kind cannot be skipped (claim, config, retest, final can)" ;;
    esac
done
for tool in python3 cmp mkfifo; do
    command -v "$tool" >/dev/null || die "needs $tool"
done

if [[ -z $AEC ]]; then
    echo "building the release binary (cargo build --release --bin aec) ..."
    (cd "$ROOT" && cargo build --release --bin aec) || die "the build failed"
    target_dir=$(cd "$ROOT" && cargo metadata --format-version 1 --no-deps |
        python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
    AEC=$target_dir/release/aec
fi
[[ -x $AEC ]] || die "$AEC is not an executable"
AEC=$(cd "$(dirname "$AEC")" && pwd)/$(basename "$AEC")

if [[ -z $WORK ]]; then
    WORK=$(mktemp -d "${TMPDIR:-/tmp}/aec-kill-campaign.XXXXXX")
else
    mkdir -p "$WORK"
    WORK=$(cd "$WORK" && pwd)
    [[ -z $(ls -A "$WORK") ]] || die "--work $WORK is not empty"
fi
CONFIG=$WORK/tiny.toml
REFERENCE=$WORK/reference
RUN=$WORK/killed
mkdir -p "$WORK/logs"
print_config >"$CONFIG"
mkfifo "$WORK/.sleep"
exec {SLEEP_FD}<>"$WORK/.sleep"

# A non-interactive shell starts background commands with SIGINT ignored; aec installs its
# handlers anyway, but a child should see the signals as a terminal's job does.
DEFAULT_SIGNALS=()
if env --default-signal=INT,QUIT true 2>/dev/null; then
    DEFAULT_SIGNALS=(env "--default-signal=INT,QUIT")
fi

PID=""
SUCCESS=0
cleanup() {
    if [[ -n $PID ]] && kill -0 "$PID" 2>/dev/null; then
        kill -KILL "$PID" 2>/dev/null || true
    fi
    if ((SUCCESS && !KEEP)); then
        rm -rf "$WORK"
    else
        echo "working directory kept: $WORK (logs in $WORK/logs)"
    fi
}
trap cleanup EXIT
trap 'exit 2' INT TERM

# ---------------------------------------------------------------------------------------------
# Time, sleeping and random numbers, without forking (kills are timed to the millisecond).

now() { NOW=${EPOCHREALTIME//[!0-9]/}; NOW=$((10#$NOW)); } # microseconds
sleep_ms() {
    local s
    printf -v s '%d.%03d' $(($1 / 1000)) $(($1 % 1000))
    read -r -t "$s" -u "$SLEEP_FD" _ || true
}
# R = a random whole number in [lo, hi)
rand_between() { R=$(($1 + (RANDOM * 32768 + RANDOM) % ($2 > $1 ? $2 - $1 : 1))); }

# ---------------------------------------------------------------------------------------------
# The attempt under way: its process and what its log (plain progress lines) says.

readonly RE_RESUME='^aec resume: .* at iteration ([0-9]+) of [0-9]+ \('
readonly RE_CHECKPOINT='^iteration ([0-9]+)/[0-9]+ '
readonly RE_TEST_START='^test at ([0-9]+): [0-9]+ trials'
readonly RE_TEST_DONE='^test at +([0-9]+): \|vergence\|'
readonly RE_INTERRUPTED='^interrupted at iteration ([0-9]+) of [0-9]+: checkpoint written'

LOG_FD=""
ATTEMPT=-1 # the reference run is attempt 0
declare -a CK_TIME=()

start_attempt() { # $1: train | resume; $2: iteration the resume must start at (or "")
    MODE=$1
    EXPECT_START=$2
    ATTEMPT=$((ATTEMPT + 1))
    local name
    printf -v name '%s/logs/%02d-%s' "$WORK" "$ATTEMPT" "${3:-$MODE}"
    LOG=$name.err
    : >"$LOG"
    if [[ $MODE == train ]]; then
        "${DEFAULT_SIGNALS[@]}" "$AEC" train --config "$CONFIG" --seed "$RUN_SEED" --out "$RUN" \
            </dev/null >"$name.out" 2>>"$LOG" &
    else
        "${DEFAULT_SIGNALS[@]}" "$AEC" resume "$RUN" </dev/null >"$name.out" 2>>"$LOG" &
    fi
    PID=$!
    now
    T0=$NOW
    [[ -n $LOG_FD ]] && exec {LOG_FD}<&-
    exec {LOG_FD}<"$LOG"
    PARTIAL="" HEADER="" CUR=-1 TEST_AT="" TEST_STARTED=-1 TEST_T0=0
    INTERRUPTED="" START_MISMATCH=""
}

on_line() {
    local line=$1
    now
    if [[ $line =~ $RE_RESUME ]]; then
        HEADER=resume CUR=${BASH_REMATCH[1]}
        if [[ -n $EXPECT_START && $CUR != "$EXPECT_START" ]]; then
            START_MISMATCH="resume starts at $CUR, checkpoint.bin holds $EXPECT_START"
        fi
    elif [[ $line == "aec train: "* ]]; then
        HEADER=train
    elif [[ $line =~ $RE_CHECKPOINT ]]; then
        CUR=${BASH_REMATCH[1]}
        CK_TIME[CUR]=$NOW
    elif [[ $line =~ $RE_TEST_START ]]; then
        TEST_AT=${BASH_REMATCH[1]} TEST_STARTED=${BASH_REMATCH[1]} TEST_T0=$NOW
    elif [[ $line =~ $RE_TEST_DONE ]]; then
        TEST_MS=$(((NOW - TEST_T0) / 1000)) TEST_AT=""
    elif [[ $line =~ $RE_INTERRUPTED ]]; then
        INTERRUPTED=${BASH_REMATCH[1]}
    fi
}

pump() { # reads the lines the log has so far (a line cut between two writes waits)
    local chunk
    while :; do
        if IFS= read -r -u "$LOG_FD" chunk; then
            on_line "$PARTIAL$chunk"
            PARTIAL=""
        else
            PARTIAL+=$chunk
            return 0
        fi
    done
}

alive() { # the process runs (not exited, not a zombie)
    kill -0 "$PID" 2>/dev/null || return 1
    [[ -d /proc/$PID ]] || return 0
    local stat
    IFS= read -r stat 2>/dev/null <"/proc/$PID/stat" || return 1
    stat=${stat##*) }
    [[ ${stat:0:1} != Z ]]
}

ATTEMPT_LIMIT_US=$((600 * 1000000))
watchdog() {
    now
    if ((NOW - T0 > ATTEMPT_LIMIT_US)); then
        kill -KILL "$PID" 2>/dev/null || true
        fail "attempt $ATTEMPT (aec $MODE) still runs after $((ATTEMPT_LIMIT_US / 1000000)) s" \
            "(log: $LOG)"
    fi
}

# wait_for COND: until the function COND succeeds (0) or the process ends (1), every 2 ms.
wait_for() {
    while :; do
        pump
        "$1" && return 0
        if ! alive; then
            pump
            "$1" && return 0
            return 1
        fi
        watchdog
        sleep_ms 2
    done
}

# busy_for FILE: until FILE exists (0) or the process ends (1), polling without pause (a
# checkpoint's temporary file can exist for less than a millisecond).
busy_for() {
    local i=0
    while ! [[ -e $1 ]]; do
        if ((++i % 4096 == 0)); then
            if ! alive; then
                [[ -e $1 ]]
                return
            fi
            watchdog
        fi
    done
}

# busy_for_summary: until summary.json.tmp exists or checkpoint.bin.tmp, once seen, is gone
# (renamed: the summary is written next), or the process ends (1).
busy_for_summary() {
    local i=0 seen=0
    while :; do
        [[ -e $RUN/summary.json.tmp ]] && return 0
        if [[ -e $RUN/checkpoint.bin.tmp ]]; then
            seen=1
        elif ((seen)); then
            return 0
        fi
        if ((++i % 4096 == 0)); then
            alive || return 1
            watchdog
        fi
    done
}

# wait_until US: until the time NOW reaches US (0), or the process ends (1).
wait_until() {
    while :; do
        pump
        alive || return 1
        now
        ((NOW < $1)) || return 0
        local left=$((($1 - NOW) / 1000))
        sleep_ms $((left < 2 ? left : 2))
    done
}

# BOUND: the longest delay (ms) of a kill in training: under a checkpoint period, and short
# enough not to pass LAST_CK (after it the run soon ends).
delay_bound() {
    local left=$(((LAST_CK - CUR) * PERIOD_MS / CHECKPOINT_EVERY))
    BOUND=$((PERIOD_MS * 9 / 10))
    ((left >= BOUND)) || BOUND=$((left > 20 ? left : 20))
}
at_target() { [[ -n $HEADER ]] && ((CUR >= TARGET)); }
test_or_past() { ((TEST_STARTED >= TARGET)) || ((CUR > TARGET)); }
last_test_started() { ((TEST_STARTED >= ITERATIONS)); }

# ---------------------------------------------------------------------------------------------
# Reading a run directory.

# CK = the iteration in checkpoint.bin ("none" without one), PAST = rows of the CSV files past
# it. The iteration is the second field of the payload, after the seed (bincode varints).
inspect_run() {
    local out
    out=$(python3 - "$RUN" <<'EOF' || echo "unreadable "
import os, sys
run = sys.argv[1]
path = os.path.join(run, "checkpoint.bin")
if not os.path.exists(path):
    print("none", "")
    sys.exit(0)
data = open(path, "rb").read()
if data[:8] != b"AECCKPT\0":
    print("bad-magic", "")
    sys.exit(0)
payload, i = data[24:], 0
def varint():
    global i
    first = payload[i]
    if first < 251:
        i += 1
        return first
    width = {251: 2, 252: 4, 253: 8}[first]
    value = int.from_bytes(payload[i + 1:i + 1 + width], "little")
    i += 1 + width
    return value
varint()  # the seed
iteration = varint()
past = []
for name in ("metrics.csv", "tests.csv"):
    csv = os.path.join(run, name)
    if not os.path.exists(csv):
        continue
    text = open(csv).read()
    lines = text.split("\n")
    cut = "" if text.endswith("\n") or not text else " and a line cut short"
    rows = [l for l in lines[1:-1] if l.split(",")[0].isdigit() and int(l.split(",")[0]) > iteration]
    if rows or cut:
        past.append(f"{name}: {len(rows)} rows past the checkpoint{cut}")
print(iteration, "; ".join(past))
EOF
    )
    CK=${out%% *}
    PAST=${out#* }
}

# ---------------------------------------------------------------------------------------------
# The plan: KIND, SIG and TARGET (an iteration) of every kill.

RANDOM=$PLAN_SEED
skipped() { [[ $SKIP == *",$1,"* ]]; }
declare -a PLAN_KIND=() PLAN_SIG=() PLAN_TARGET=()
plan() { PLAN_KIND[$1]=$2 PLAN_SIG[$1]=$3 PLAN_TARGET[$1]=$4; }

# Fixed: the first kills at the start, the kills at each test point (a graceful one, then a
# SIGKILL as the checkpoint after the repeated test is written) and the final kill.
N=$KILLS
M=$((6 + (N - 10) / 2)) # the kill during the middle test point
LAST_CK=$((ITERATIONS - CHECKPOINT_EVERY))
plan_or() { # plan_or SLOT KIND REPLACEMENT SIGNAL TARGET: KIND unless it is skipped
    if skipped "$2"; then plan "$1" "$3" "$4" "$5"; else plan "$1" "$2" "$4" "$5"; fi
}
plan_or 1 claim start KILL 0
plan 2 start KILL 0
plan_or 3 config start KILL 0
plan 4 test INT 0
plan_or 5 retest test KILL 0
plan "$M" test TERM "$MID_TEST"
plan_or $((M + 1)) retest test KILL "$MID_TEST"
plan $((N - 2)) test TERM "$ITERATIONS"
plan_or $((N - 1)) retest test KILL "$ITERATIONS"
plan_or "$N" final test KILL "$ITERATIONS"

# The other kills: kinds and signals shuffled, so that of all kills half are SIGKILL, a fifth
# SIGINT and the rest SIGTERM; targets spread over the checkpoints between the test points
# (the checkpoint right after a test point is the fixed kills'), up to LAST_CK -
# CHECKPOINT_EVERY (a kill after that could come after the end).
free=()
for ((k = 6; k <= N - 3; k++)); do
    [[ -z ${PLAN_KIND[k]:-} ]] && free+=("$k")
done
kinds=(start)
cycle=(delay tmp delay ckpt delay tmp)
while ((${#kinds[@]} < ${#free[@]})); do
    kinds+=("${cycle[(${#kinds[@]} - 1) % ${#cycle[@]}]}")
done
n_int=$((N / 5 - 1))
n_kill=$((N / 2 - 7))
signals=()
for ((j = 0; j < ${#free[@]}; j++)); do
    if ((j < n_kill)); then signals+=(KILL); elif ((j < n_kill + n_int)); then signals+=(INT); else signals+=(TERM); fi
done
shuffle() { # shuffles the array named $1 (Fisher-Yates)
    local -n a=$1
    local j r t
    for ((j = ${#a[@]} - 1; j > 0; j--)); do
        r=$((RANDOM % (j + 1)))
        t=${a[j]} a[j]=${a[r]} a[r]=$t
    done
}
shuffle kinds
shuffle signals
before=() after=()
for k in "${free[@]}"; do
    if ((k < M)); then before+=("$k"); else after+=("$k"); fi
done
spread() { # spread FIRST LAST SLOTS...: targets from FIRST to LAST (checkpoints), in order
    local first=$1 last=$2 j=0
    shift 2
    local count=$# steps=$(((last - first) / CHECKPOINT_EVERY + 1))
    for k in "$@"; do
        PLAN_TARGET[k]=$((first + CHECKPOINT_EVERY * ((2 * j + 1) * steps / (2 * count))))
        j=$((j + 1))
    done
}
spread "$CHECKPOINT_EVERY" $((MID_TEST - CHECKPOINT_EVERY)) "${before[@]}"
spread $((MID_TEST + CHECKPOINT_EVERY)) $((LAST_CK - CHECKPOINT_EVERY)) "${after[@]}"
for ((j = 0; j < ${#free[@]}; j++)); do
    k=${free[j]}
    PLAN_KIND[k]=${kinds[j]} PLAN_SIG[k]=${signals[j]}
done

plan_text=""
for ((k = 1; k <= N; k++)); do
    plan_text+=" $k:${PLAN_KIND[k]}/${PLAN_SIG[k]}"
    [[ ${PLAN_KIND[k]} == start || ${PLAN_KIND[k]} == claim ]] || plan_text+="@${PLAN_TARGET[k]}"
done

# ---------------------------------------------------------------------------------------------
# Failing, with what is needed to reproduce.

fail() {
    echo "FAILED: $*" >&2
    echo "  run directory: $RUN; reference: $REFERENCE; attempt logs: $WORK/logs" >&2
    echo "  campaign: $0 --seed $PLAN_SEED --run-seed $RUN_SEED --kills $KILLS --aec $AEC${SKIP:+ --skip ${SKIP:1:-1}}" >&2
    exit 1
}
if [[ $SKIP == "," ]]; then SKIP=""; fi

sig_name() { echo "SIG$1"; }

# ---------------------------------------------------------------------------------------------
# The reference run, which also times the phases the plan's delays are drawn from.

now
CAMPAIGN_T0=$NOW
echo "aec: $AEC"
echo "configuration: $CONFIG (tiny, $ITERATIONS iterations, checkpoint every $CHECKPOINT_EVERY," \
    "test points at 0, $MID_TEST, $ITERATIONS); run seed $RUN_SEED; plan seed $PLAN_SEED"
echo "plan (kind/signal@iteration):$plan_text"
RUN_SAVED=$RUN
RUN=$REFERENCE
start_attempt train "" reference
busy_for "$RUN/config.toml" || true
now
T_CONFIG_MS=$(((NOW - T0) / 1000))
TEST_MS=0
wait_for false || true
rc=0
wait "$PID" 2>/dev/null || rc=$?
PID=""
pump
now
REF_MS=$(((NOW - T0) / 1000))
((rc == 0)) || fail "the reference run exited with $rc (log: $LOG)"
if [[ -n ${CK_TIME[MID_TEST - CHECKPOINT_EVERY]:-} && -n ${CK_TIME[CHECKPOINT_EVERY]:-} ]]; then
    PERIOD_MS=$(((CK_TIME[MID_TEST - CHECKPOINT_EVERY] - CK_TIME[CHECKPOINT_EVERY]) / 1000 /
        (MID_TEST / CHECKPOINT_EVERY - 2)))
else
    PERIOD_MS=$((REF_MS * CHECKPOINT_EVERY / ITERATIONS))
fi
((TEST_MS > 0)) || TEST_MS=20
((T_CONFIG_MS > 0)) || T_CONFIG_MS=20
RUN=$RUN_SAVED
printf 'reference run: %.1f s; config.toml after %d ms, a checkpoint period %d ms, a test point %d ms\n' \
    "$((REF_MS))e-3" "$T_CONFIG_MS" "$PERIOD_MS" "$TEST_MS"
ATTEMPT_LIMIT_US=$(((REF_MS * 20 + 60000) * 1000))

# ---------------------------------------------------------------------------------------------
# The campaign.

count_kill=0 count_term=0 count_int=0 hit_test=0 hit_write=0 hit_start=0 plain_training=0
printf '%-6s %-8s %-15s %-58s %-5s %-10s %s\n' kill signal attempt moment exit checkpoint \
    "what the files and log show"
next_mode=train
expect=""
no_checkpoint=0
for ((k = 1; k <= N; k++)); do
    kind=${PLAN_KIND[k]} sig=${PLAN_SIG[k]} TARGET=${PLAN_TARGET[k]}
    start_attempt "$next_mode" "$expect"
    if [[ $MODE == train ]]; then attempt="train"; else attempt="resume from $expect"; fi
    ((no_checkpoint)) && attempt="resume, no ckpt"
    reached=0 from="?" moment=""
    [[ ($kind == claim || $kind == config) && $MODE != train ]] && kind=start
    # Past the last checkpoint before the end, the next checkpoint is the final one: the kills
    # between the test points become short delays there (the fixed kills deal with the end).
    if [[ $kind == tmp || $kind == ckpt ]] && ((${expect:-0} >= LAST_CK)); then kind=delay; fi
    case $kind in
    start)
        if [[ $sig == KILL ]]; then lo=0; else lo=30; fi # a signal before main() would be the default action
        rand_between "$lo" $((T_CONFIG_MS > lo + 10 ? T_CONFIG_MS : lo + 10))
        wait_until $((T0 + R * 1000)) && reached=1
        moment="+$R ms after the start"
        ;;
    claim)
        busy_for "$RUN/.aec-run" && reached=1
        moment="as .aec-run appeared"
        ;;
    config)
        busy_for "$RUN/config.toml" && reached=1
        moment="as config.toml appeared"
        ;;
    test)
        if wait_for test_or_past; then
            reached=1
            if ((TEST_STARTED >= TARGET)); then
                rand_between 0 $((TEST_MS / 2 > 1 ? TEST_MS / 2 : 1))
                wait_until $((TEST_T0 + R * 1000)) || reached=0
                moment="+$R ms into the test point at $TEST_STARTED"
            else
                delay_bound
                rand_between 0 "$BOUND"
                from=$CUR
                now
                wait_until $((NOW + R * 1000)) || reached=0
                moment="+$R ms after checkpoint $from (test at $TARGET passed)"
            fi
        fi
        ;;
    delay)
        if wait_for at_target; then
            reached=1
            delay_bound
            rand_between 0 "$BOUND"
            from=$CUR
            now
            wait_until $((NOW + R * 1000)) || reached=0
            moment="+$R ms after checkpoint $from"
        fi
        ;;
    tmp | retest)
        if wait_for at_target && from=$CUR && busy_for "$RUN/checkpoint.bin.tmp"; then
            reached=1
        fi
        moment="as checkpoint.bin.tmp appeared (after $from)"
        ;;
    ckpt)
        if wait_for at_target && from=$CUR && busy_for_summary; then
            reached=1
        fi
        moment="as checkpoint.bin was replaced (after $from)"
        ;;
    final)
        # From the start of the last test point on, polled without pause: the checkpoint that
        # follows it is written and renamed within milliseconds of the test's end.
        if wait_for last_test_started && busy_for_summary; then
            reached=1
        fi
        moment="as checkpoint.bin was replaced after the last test"
        ;;
    esac
    pump
    test_at_signal=$TEST_AT header_at_signal=$HEADER
    now
    at_ms=$(((NOW - T0) / 1000))
    if ((reached)) && alive; then
        kill -s "$sig" "$PID" 2>/dev/null || reached=0
    else
        reached=0
    fi
    rc=0
    wait "$PID" 2>/dev/null || rc=$?
    PID=""
    pump
    if ((rc == 0)); then
        echo "kill-campaign: plan miss: the run ended (exit 0) before kill $k/$N ($kind," \
            "$(sig_name "$sig")) took effect; try another --seed" >&2
        exit 2
    fi
    if ((!reached)); then
        fail "kill $k/$N: attempt $ATTEMPT (aec $MODE) exited with $rc before the signal:" \
            "$(tail -n 3 "$LOG")"
    fi
    [[ -z $START_MISMATCH ]] || fail "kill $k/$N: $START_MISMATCH"

    # What the kill hit, from the files and the log.
    hits=()
    if ! [[ -e $RUN/config.toml ]]; then
        hits+=("no config.toml yet")
        hit_start=$((hit_start + 1))
    elif ! [[ -e $RUN/seed ]]; then
        hits+=("config.toml without seed")
        hit_start=$((hit_start + 1))
    fi
    if [[ $MODE == resume && -z $header_at_signal ]]; then
        hits+=("resume start-up")
        hit_start=$((hit_start + 1))
    fi
    in_test=0 in_write=0
    if [[ -n $test_at_signal ]]; then
        in_test=1
        if [[ $sig == KILL ]]; then hits+=("test at $test_at_signal under way"); fi
    fi
    case $kind in
    tmp | retest) in_write=1 hits+=("signalled with checkpoint.bin.tmp there") ;;
    ckpt | final) in_write=1 hits+=("signalled after the checkpoint's rename") ;;
    esac
    left=()
    for f in "$RUN"/*.tmp; do left+=("${f##*/}"); done
    if ((${#left[@]})); then
        hits+=("left ${left[*]}")
        case " ${left[*]} " in *" checkpoint.bin.tmp "* | *" summary.json.tmp "*) in_write=1 ;; esac
    fi
    inspect_run
    if [[ -n $PAST ]]; then
        hits+=("$PAST")
        in_write=1
    fi
    case $sig in
    KILL)
        count_kill=$((count_kill + 1))
        ((rc == 137)) || fail "kill $k/$N: SIGKILL, but aec exited with $rc (log: $LOG)"
        ;;
    TERM | INT)
        if [[ $sig == TERM ]]; then want=143 count_term=$((count_term + 1)); else want=130 count_int=$((count_int + 1)); fi
        ((rc == want)) || fail "kill $k/$N: $(sig_name "$sig") made aec exit with $rc, not $want:" \
            "$(tail -n 3 "$LOG")"
        grep -qF "continue with: aec resume $RUN" "$LOG" ||
            fail "kill $k/$N: after $(sig_name "$sig") the log does not name the resume command" \
                "(aec resume $RUN): $(tail -n 3 "$LOG")"
        [[ $INTERRUPTED == "$CK" ]] ||
            fail "kill $k/$N: aec says it checkpointed at ${INTERRUPTED:-?}, checkpoint.bin holds $CK"
        ((${#left[@]} == 0)) || fail "kill $k/$N: a graceful exit left ${left[*]}"
        if [[ -n $TEST_AT ]]; then hits+=("test at $TEST_AT abandoned"); fi
        hits+=("interrupted at $INTERRUPTED")
        ;;
    esac
    ((in_test)) && hit_test=$((hit_test + 1))
    ((in_write)) && hit_write=$((hit_write + 1))
    if ((!in_test && !in_write)) && [[ -e $RUN/seed && -n $header_at_signal ]]; then
        plain_training=$((plain_training + 1))
    fi
    what=training
    ((${#hits[@]} == 0)) || printf -v what '%s; ' "${hits[@]}"
    printf '%2d/%-3d %-8s %-15s %-58s %-5s %-10s %s\n' "$k" "$N" "$(sig_name "$sig")" "$attempt" \
        "$moment (at +${at_ms} ms)" "$rc" "$CK" "${what%; }"
    no_checkpoint=0
    if [[ -e $RUN/config.toml ]]; then
        next_mode=resume expect=$CK
        if [[ $CK == none ]]; then expect=0 no_checkpoint=1; fi
    else
        next_mode=train expect=""
    fi
done

# The last attempt runs to the end.
start_attempt "$next_mode" "$expect"
rc=0
wait_for false || true
wait "$PID" 2>/dev/null || rc=$?
PID=""
pump
((rc == 0)) || fail "the last attempt (aec $MODE) exited with $rc: $(tail -n 3 "$LOG")"
[[ -z $START_MISMATCH ]] || fail "last attempt: $START_MISMATCH"
echo "after kill $N: aec $MODE from ${expect:-the start} ran to the end (exit 0)"

# ---------------------------------------------------------------------------------------------
# The files, against the reference run.

differ=()
for f in checkpoint.bin metrics.csv tests.csv config.toml seed; do
    cmp -s "$REFERENCE/$f" "$RUN/$f" || differ+=("$f")
done
snapshots=("$REFERENCE"/dictionaries/*.npy)
((${#snapshots[@]})) || differ+=("the reference run wrote no dictionaries/*.npy")
for f in "${snapshots[@]}"; do
    cmp -s "$f" "$RUN/dictionaries/${f##*/}" || differ+=("dictionaries/${f##*/}")
done
summary=$(python3 - "$REFERENCE/summary.json" "$RUN/summary.json" <<'EOF' || echo "summary.json unreadable"
import json, sys
try:
    a, b = (json.load(open(p)) for p in sys.argv[1:3])
except (OSError, ValueError) as e:
    print(f"summary.json: {e}")
    sys.exit(0)
for d in (a, b):
    d.pop("wall_seconds", None)
if a != b:
    def show(value):
        if isinstance(value, list):
            return f"{len(value)} entries (iterations {[v.get('iteration') for v in value]})"
        return repr(value)
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    print("summary.json (without wall_seconds): " + "; ".join(
        f"{k} is {show(b.get(k))} where the reference has {show(a.get(k))}" for k in keys))
EOF
)
[[ -z $summary ]] || differ+=("$summary")
left=()
for f in "$RUN"/*.tmp "$RUN"/dictionaries/*.tmp; do left+=("${f#"$RUN"/}"); done
((${#left[@]} == 0)) || differ+=("temporary files left: ${left[*]}")
if ((${#differ[@]})); then
    fail "every kill was resumed, but the files differ from the reference run: ${differ[*]}"
fi

now
wall=$(((NOW - CAMPAIGN_T0 + 500000) / 1000000))
echo "signals: $count_kill SIGKILL, $count_term SIGTERM, $count_int SIGINT; during a test point:" \
    "$hit_test, during a checkpoint write: $hit_write, during a start-up (no config.toml or seed," \
    "or before resume's first line): $hit_start, in training: $plain_training; $ATTEMPT attempts; wall time $wall s"
echo "$N/$N kills recovered, files identical"
SUCCESS=1
