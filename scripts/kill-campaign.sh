#!/usr/bin/env bash
# Kill campaign (issues 15, 33): one run of a tiny configuration is killed at 20 moments
# (SIGKILL, SIGTERM and SIGINT; during start-up, training, test points and checkpoint writes)
# and continued each time (`aec train` again while the directory has no config.toml, `aec
# resume` after); at the end its files must be byte-identical to those of an uninterrupted run.
#
#   scripts/kill-campaign.sh [--aec PATH] [--seed N] [--run-seed N] [--kills N] [--tries N]
#                            [--skip KINDS] [--work DIR] [--keep]
#   scripts/kill-campaign.sh [--aec PATH] --print-config
#
#   --aec PATH      the aec binary (default: $AEC_BIN, else `cargo build --release` here)
#   --seed N        seed of the plan: signals, moments (bash $RANDOM; default 15)
#   --run-seed N    seed of the run itself (default 3)
#   --kills N       number of kills, at least 14 (default 20)
#   --tries N       attempts at a planned moment before the kill falls back to the attempt's
#                   start (default 3; see "When the run ends first")
#   --skip KINDS    comma-separated moment kinds to leave out of the plan (claim, config, retest,
#                   final; see below): a failure at one kind can be set aside to see whether the
#                   others hold
#   --work DIR      working directory (default: a new one under $TMPDIR); kept on failure
#   --keep          keep the working directory after a success too
#   --print-config  print the run's configuration (TOML, by `aec config`) and exit
#
# Every kill is placed by an event the run reports, never by a delay: a line of its log (stderr
# is a file: plain progress lines) or a file appearing in the run directory. The moment kinds:
#   start   one of the start-up events the plan seed picks: the process started (SIGKILL
#           only: before aec's handlers), its first line, and for a `train` .aec-run, seed or
#           config.toml appearing
#   claim   SIGKILL as soon as .aec-run appears (a `train`: the directory claimed, no config.toml)
#   config  SIGKILL as soon as config.toml appears (a `train`: the run's last start-up file)
#   test    as the test point at the target starts ("test at N: K trials ..."); if the attempt
#           is past it, as it reports its next checkpoint
#   retest  SIGKILL as soon as checkpoint.bin.tmp appears after that test point started (after
#           a graceful signal abandoned it: the checkpoint that follows the repeated test)
#   train   as the run reports a checkpoint at or past the target (the signal lands in training)
#   tmp     as soon as checkpoint.bin.tmp appears at or past the target (the CSV rows are
#           appended, the checkpoint is being written)
#   ckpt    as soon as checkpoint.bin is replaced (its .tmp renamed; summary.json is written next)
#   final   SIGKILL as soon as checkpoint.bin is replaced after the last test point; if the run
#           gets to its end first, after its last file ("finished at iteration ...", stdout held)
# When a kill lands relative to its event depends on the machine, so each kill's line says what
# the files and the log show it hit. A skipped claim or config becomes a start, a skipped retest
# or final a second kill during the same test point. Half of the kills are SIGKILL, a fifth
# SIGINT, the rest SIGTERM.
#
# When the run ends first: an attempt's stdout is a FIFO kept full until its kill is placed, so
# aec cannot exit (it writes stdout only at its end) before the campaign lets it. A temporary
# file can still come and go unseen (the next one is then the moment), and a test point or a
# final checkpoint can pass before the signal lands; if the attempt runs to the end (exit 0),
# its files are compared with the uninterrupted run's (a recovery too), the run directory is
# put back as it was before the attempt, and the attempt is made again, up to --tries times,
# then with the kill at the attempt's first event (its first line; SIGKILL: as it starts). A
# graceful signal to a resume of a run already at its end, which has nothing left to stop,
# becomes a SIGKILL as it starts.
#
# Exit status: 0 every kill recovered and the files identical; 1 a check failed (aec exited
# wrongly, a resume was refused, a file differs, a kill could not be placed at all); 2 a usage
# error or a missing tool.

set -euo pipefail
shopt -s nullglob

# The configuration: ExperimentConfig::tiny() (`aec config --preset tiny`, its one definition)
# made longer, with test points at 0, MID_TEST and ITERATIONS and centred features, as
# tests/it/kill_resume.rs runs it (tests/it/kill_campaign.rs checks that the two agree).
readonly ITERATIONS=1200 CHECKPOINT_EVERY=100 TEST_POINTS=2
readonly MID_TEST=$((ITERATIONS / TEST_POINTS))

print_config() {
    "$AEC" config --preset tiny --set "training.iterations=${ITERATIONS}" \
        --set "training.checkpoint_every=${CHECKPOINT_EVERY}" \
        --set "training.test_points=${TEST_POINTS}" --set agent.feature_centering=0.01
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
TRIES=3
SKIP=","
WORK=""
KEEP=0
PRINT_CONFIG=0
while (($#)); do
    case $1 in
    --aec) AEC=${2:?--aec needs a path}; shift 2 ;;
    --seed) PLAN_SEED=${2:?--seed needs a number}; shift 2 ;;
    --run-seed) RUN_SEED=${2:?--run-seed needs a number}; shift 2 ;;
    --kills) KILLS=${2:?--kills needs a number}; shift 2 ;;
    --tries) TRIES=${2:?--tries needs a number}; shift 2 ;;
    --skip) SKIP=",${2:?--skip needs kinds},"; shift 2 ;;
    --work) WORK=${2:?--work needs a directory}; shift 2 ;;
    --keep) KEEP=1; shift ;;
    --print-config) PRINT_CONFIG=1; shift ;;
    -h | --help) usage 0 ;;
    *) echo "kill-campaign: unknown argument $1" >&2; usage 2 >&2 ;;
    esac
done
[[ $PLAN_SEED =~ ^[0-9]+$ && $RUN_SEED =~ ^[0-9]+$ ]] || die "seeds must be whole numbers"
if ! [[ $KILLS =~ ^[0-9]+$ ]] || ((KILLS < 14)); then die "--kills must be a whole number, at least 14"; fi
if ! [[ $TRIES =~ ^[0-9]+$ ]] || ((TRIES < 1)); then die "--tries must be a whole number, at least 1"; fi
# shellcheck disable=SC2086 # split the list on purpose
for kind in ${SKIP//,/ }; do
    case $kind in
    claim | config | retest | final) ;;
    *) die "--skip: $kind cannot be skipped (claim, config, retest, final can)" ;;
    esac
done
for tool in python3 cmp mkfifo tail; do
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
if ((PRINT_CONFIG)); then
    print_config
    exit 0
fi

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
SNAPSHOT=$WORK/before-attempt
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

PID="" TAIL_PID=""
SUCCESS=0
cleanup() {
    local p
    for p in "$PID" "$TAIL_PID"; do
        if [[ -n $p ]] && kill -0 "$p" 2>/dev/null; then
            kill -KILL "$p" 2>/dev/null || true
        fi
    done
    if ((SUCCESS && !KEEP)); then
        rm -rf "$WORK"
    else
        echo "working directory kept: $WORK (logs in $WORK/logs)"
    fi
}
trap cleanup EXIT
trap 'exit 2' INT TERM


# ---------------------------------------------------------------------------------------------
# Time, sleeping and random numbers, without forking.

now() { NOW=${EPOCHREALTIME//[!0-9]/}; NOW=$((10#$NOW)); } # microseconds
sleep_ms() {
    local s
    printf -v s '%d.%03d' $(($1 / 1000)) $(($1 % 1000))
    read -r -t "$s" -u "$SLEEP_FD" _ || true
}

# ---------------------------------------------------------------------------------------------
# The attempt under way: its process, what its log (plain progress lines) says, and its
# stdout, a FIFO kept full so that aec (which writes stdout only at its end) cannot exit before
# release_attempt.

readonly RE_RESUME='^aec resume: .* at iteration ([0-9]+) of [0-9]+ \('
readonly RE_CHECKPOINT='^iteration ([0-9]+)/[0-9]+ '
readonly RE_TEST_START='^test at ([0-9]+): [0-9]+ trials'
readonly RE_TEST_DONE='^test at +([0-9]+): \|vergence\|'
readonly RE_INTERRUPTED='^interrupted at iteration ([0-9]+) of [0-9]+: checkpoint written'
readonly RE_FINISHED='^finished at iteration ([0-9]+) of [0-9]+$'

LOG_FD=""
OUT_FD=""
ATTEMPT=-1 # the reference run is attempt 0
OUT_FIFO=$WORK/.stdout

# hold_stdout: a new FIFO for the attempt's stdout, filled to capacity (FILL bytes) while the
# campaign holds it open (OUT_FD) for reading.
hold_stdout() {
    rm -f "$OUT_FIFO"
    mkfifo "$OUT_FIFO"
    exec {OUT_FD}<>"$OUT_FIFO"
    FILL=$(python3 - "$OUT_FIFO" <<'PY'
import os, sys
fd = os.open(sys.argv[1], os.O_WRONLY | os.O_NONBLOCK)
n = 0
for size in (4096, 1):
    while True:
        try:
            n += os.write(fd, b"\n" * size)
        except BlockingIOError:
            break
print(n)
PY
    ) || die "could not fill the stdout FIFO"
}

start_attempt() { # $1: train | resume; $2: iteration the resume must start at (or ""); $3: log name
    MODE=$1
    EXPECT_START=$2
    ATTEMPT=$((ATTEMPT + 1))
    local name
    printf -v name '%s/logs/%02d-%s' "$WORK" "$ATTEMPT" "${3:-$MODE}"
    LOG=$name.err
    OUT=$name.out
    : >"$LOG"
    # What the directory holds before the attempt: put back if the attempt runs to the end.
    rm -rf "$SNAPSHOT"
    if [[ -e $RUN ]]; then cp -a "$RUN" "$SNAPSHOT"; fi
    HAD_CLAIM=0 HAD_SEED=0
    [[ -e $RUN/.aec-run ]] && HAD_CLAIM=1
    [[ -e $RUN/seed ]] && HAD_SEED=1
    hold_stdout
    if [[ $MODE == train ]]; then
        "${DEFAULT_SIGNALS[@]}" "$AEC" train --config "$CONFIG" --seed "$RUN_SEED" --out "$RUN" \
            </dev/null >"$OUT_FIFO" 2>>"$LOG" {OUT_FD}>&- &
    else
        "${DEFAULT_SIGNALS[@]}" "$AEC" resume "$RUN" </dev/null >"$OUT_FIFO" 2>>"$LOG" {OUT_FD}>&- &
    fi
    PID=$!
    now
    T0=$NOW
    [[ -n $LOG_FD ]] && exec {LOG_FD}<&-
    exec {LOG_FD}<"$LOG"
    PARTIAL="" HEADER="" CUR=-1 NEW_CK=0 TEST_AT="" TEST_STARTED=-1
    INTERRUPTED="" FINISHED="" ENDED=0 START_MISMATCH=""
}

# release_attempt: lets aec write its stdout (into OUT, without the filling) and waits for it;
# RC = its exit status.
release_attempt() {
    local rd
    exec {rd}<"$OUT_FIFO"
    tail -c +$((FILL + 1)) <&"$rd" >"$OUT" {OUT_FD}>&- &
    TAIL_PID=$!
    exec {rd}<&- {OUT_FD}<&-
    OUT_FD=""
    RC=0
    wait "$PID" 2>/dev/null || RC=$?
    PID=""
    wait "$TAIL_PID" 2>/dev/null || true
    TAIL_PID=""
    rm -f "$OUT_FIFO"
    pump
}

on_line() {
    local line=$1
    if [[ $line =~ $RE_RESUME ]]; then
        HEADER=resume CUR=${BASH_REMATCH[1]}
        if [[ -n $EXPECT_START && $CUR != "$EXPECT_START" ]]; then
            START_MISMATCH="resume starts at $CUR, checkpoint.bin holds $EXPECT_START"
        fi
    elif [[ $line == "aec train: "* ]]; then
        HEADER=train
    elif [[ $line =~ $RE_CHECKPOINT ]]; then
        CUR=${BASH_REMATCH[1]} NEW_CK=1
    elif [[ $line =~ $RE_TEST_START ]]; then
        TEST_AT=${BASH_REMATCH[1]} TEST_STARTED=${BASH_REMATCH[1]}
    elif [[ $line =~ $RE_TEST_DONE ]]; then
        TEST_AT=""
    elif [[ $line =~ $RE_INTERRUPTED ]]; then
        INTERRUPTED=${BASH_REMATCH[1]} ENDED=1
    elif [[ $line =~ $RE_FINISHED ]]; then
        FINISHED=${BASH_REMATCH[1]} ENDED=1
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
# going: the process runs and has not reported its end (it may wait on stdout)
going() { ((!ENDED)) && alive; }

ATTEMPT_LIMIT_US=$((600 * 1000000))
watchdog() {
    now
    if ((NOW - T0 > ATTEMPT_LIMIT_US)); then
        kill -KILL "$PID" 2>/dev/null || true
        fail "attempt $ATTEMPT (aec $MODE) still runs after $((ATTEMPT_LIMIT_US / 1000000)) s" \
            "(log: $LOG)"
    fi
}

# wait_for COND: until the function COND succeeds (0) or the run ends (1), every 2 ms.
wait_for() {
    while :; do
        pump
        "$1" && return 0
        if ! going; then
            pump
            "$1" && return 0
            return 1
        fi
        watchdog
        sleep_ms 2
    done
}

# busy_for FILE: until FILE exists (0) or the run ends (1), polling without pause (a
# checkpoint's temporary file can exist for less than a millisecond).
busy_for() {
    local i=0
    while ! [[ -e $1 ]]; do
        if ((++i % 2048 == 0)); then
            pump
            if ! going; then
                [[ -e $1 ]]
                return
            fi
            watchdog
        fi
    done
}

# busy_for_summary: until summary.json.tmp exists or checkpoint.bin.tmp, once seen, is gone
# (renamed: the summary is written next), or the run ends (1).
busy_for_summary() {
    local i=0 seen=0
    while :; do
        [[ -e $RUN/summary.json.tmp ]] && return 0
        if [[ -e $RUN/checkpoint.bin.tmp ]]; then
            seen=1
        elif ((seen)); then
            return 0
        fi
        if ((++i % 2048 == 0)); then
            pump
            going || return 1
            watchdog
        fi
    done
}

header_seen() { [[ -n $HEADER ]]; }
at_target() { [[ -n $HEADER ]] && ((CUR >= TARGET)); }
checkpoint_at_target() { ((NEW_CK && CUR >= TARGET)); }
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
# The plan: KIND, SIG and TARGET (an iteration) of every kill, and PICK (which start-up event a
# start kill takes).

RANDOM=$PLAN_SEED
skipped() { [[ $SKIP == *",$1,"* ]]; }
declare -a PLAN_KIND=() PLAN_SIG=() PLAN_TARGET=() PLAN_PICK=()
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
# CHECKPOINT_EVERY.
free=()
for ((k = 6; k <= N - 3; k++)); do
    [[ -z ${PLAN_KIND[k]:-} ]] && free+=("$k")
done
kinds=(start)
cycle=(train tmp train ckpt train tmp)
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
for ((k = 1; k <= N; k++)); do PLAN_PICK[k]=$RANDOM; done

plan_text=""
for ((k = 1; k <= N; k++)); do
    plan_text+=" $k:${PLAN_KIND[k]}/${PLAN_SIG[k]}"
    [[ ${PLAN_KIND[k]} == start || ${PLAN_KIND[k]} == claim || ${PLAN_KIND[k]} == config ]] ||
        plan_text+="@${PLAN_TARGET[k]}"
done

# pick_start: KIND = the start-up event a start kill of slot k takes in this attempt (the
# events that can still happen: a file there before the attempt cannot appear).
pick_start() {
    local options=()
    [[ $sig == KILL ]] && options+=(spawn)
    options+=(header)
    if [[ $MODE == train ]]; then
        ((HAD_CLAIM)) || options+=(claim)
        ((HAD_SEED)) || options+=(seed)
        options+=(config)
    fi
    kind=${options[PLAN_PICK[k] % ${#options[@]}]}
}

# ---------------------------------------------------------------------------------------------
# Failing, with what is needed to reproduce.

fail() {
    echo "FAILED: $*" >&2
    echo "  run directory: $RUN; reference: $REFERENCE; attempt logs: $WORK/logs" >&2
    echo "  campaign: $0 --seed $PLAN_SEED --run-seed $RUN_SEED --kills $KILLS --tries $TRIES --aec $AEC${SKIP:+ --skip ${SKIP:1:-1}}" >&2
    exit 1
}
if [[ $SKIP == "," ]]; then SKIP=""; fi

sig_name() { echo "SIG$1"; }

# compare_run: DIFFER = how the files of $RUN differ from the reference run's (empty: equal).
compare_run() {
    DIFFER=()
    local f
    for f in checkpoint.bin metrics.csv tests.csv config.toml seed; do
        cmp -s "$REFERENCE/$f" "$RUN/$f" || DIFFER+=("$f")
    done
    local snapshots=("$REFERENCE"/dictionaries/*.npy)
    ((${#snapshots[@]})) || DIFFER+=("the reference run wrote no dictionaries/*.npy")
    for f in "${snapshots[@]}"; do
        cmp -s "$f" "$RUN/dictionaries/${f##*/}" || DIFFER+=("dictionaries/${f##*/}")
    done
    local summary
    summary=$(python3 - "$REFERENCE/summary.json" "$RUN/summary.json" <<'PY' || echo "summary.json unreadable"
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
PY
    )
    [[ -z $summary ]] || DIFFER+=("$summary")
    local left=()
    for f in "$RUN"/*.tmp "$RUN"/dictionaries/*.tmp; do left+=("${f#"$RUN"/}"); done
    ((${#left[@]} == 0)) || DIFFER+=("temporary files left: ${left[*]}")
}

# ---------------------------------------------------------------------------------------------
# The reference run.

now
CAMPAIGN_T0=$NOW
echo "aec: $AEC"
echo "configuration: $CONFIG (tiny, $ITERATIONS iterations, checkpoint every $CHECKPOINT_EVERY," \
    "test points at 0, $MID_TEST, $ITERATIONS); run seed $RUN_SEED; plan seed $PLAN_SEED"
echo "plan (kind/signal@iteration):$plan_text"
RUN_SAVED=$RUN
RUN=$REFERENCE
start_attempt train "" reference
wait_for false || true
release_attempt
now
REF_MS=$(((NOW - T0) / 1000))
((RC == 0)) || fail "the reference run exited with $RC (log: $LOG)"
[[ $FINISHED == "$ITERATIONS" ]] ||
    fail "the reference run's log does not end with 'finished at iteration $ITERATIONS' (log: $LOG)"
RUN=$RUN_SAVED
printf 'reference run: %.1f s\n' "$((REF_MS))e-3"
ATTEMPT_LIMIT_US=$(((REF_MS * 20 + 60000) * 1000))

# ---------------------------------------------------------------------------------------------
# The campaign.

count_kill=0 count_term=0 count_int=0 hit_test=0 hit_write=0 hit_start=0 plain_training=0
missed=0
printf '%-6s %-8s %-22s %-58s %-5s %-10s %s\n' kill signal attempt moment exit checkpoint \
    "what the files and log show"
next_mode=train
expect=""
no_checkpoint=0
for ((k = 1; k <= N; k++)); do
    sig=${PLAN_SIG[k]}
    try=1
    while :; do
        kind=${PLAN_KIND[k]} TARGET=${PLAN_TARGET[k]}
        start_attempt "$next_mode" "$expect"
        if [[ $MODE == train ]]; then attempt="train"; else attempt="resume from $expect"; fi
        ((no_checkpoint)) && attempt="resume, no ckpt"
        ((try > 1)) && attempt+=" (try $try)"
        reached=0 from="?" moment=""
        [[ ($kind == claim || $kind == config) && $MODE != train ]] && kind=start
        # Past the last checkpoint before the end, the next checkpoint is the final one: a kill
        # between the test points goes to the last test point.
        if [[ $kind == train || $kind == tmp || $kind == ckpt ]] && ((${expect:-0} >= LAST_CK)); then
            kind=test TARGET=$ITERATIONS
        fi
        # The planned moment missed --tries times: the attempt's first event. A resume of a run
        # whose checkpoint is at its end has nothing left for a graceful signal to stop (it
        # rewrites the summary and exits 0 whenever the signal lands): a SIGKILL as it starts
        # instead, which always lands (stdout is held).
        if ((try > TRIES)); then
            if [[ $sig != KILL && $MODE == resume && ${expect:-0} -ge $ITERATIONS ]]; then
                sig=KILL
            fi
            if [[ $sig == KILL ]]; then kind=spawn; else kind=header; fi
        fi
        [[ $kind == start ]] && pick_start
        case $kind in
        spawn)
            reached=1
            moment="as the process started"
            ;;
        header)
            wait_for header_seen && reached=1
            moment="as its first line appeared"
            ;;
        claim)
            busy_for "$RUN/.aec-run" && reached=1
            moment="as .aec-run appeared"
            ;;
        seed)
            busy_for "$RUN/seed" && reached=1
            moment="as seed appeared"
            ;;
        config)
            busy_for "$RUN/config.toml" && reached=1
            moment="as config.toml appeared"
            ;;
        test)
            if wait_for test_or_past; then
                reached=1
                if ((TEST_STARTED >= TARGET)); then
                    moment="as the test point at $TEST_STARTED started"
                elif ((NEW_CK)); then
                    moment="as checkpoint $CUR was reported (test at $TARGET passed)"
                else
                    moment="as the resume from $CUR began (test at $TARGET passed)"
                fi
            fi
            ;;
        train)
            wait_for checkpoint_at_target && reached=1
            moment="as checkpoint $CUR was reported"
            ;;
        tmp | retest)
            if [[ $kind == tmp ]]; then wait_for at_target; else wait_for test_or_past; fi &&
                from=$CUR && busy_for "$RUN/checkpoint.bin.tmp" && reached=1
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
            # follows it is written and renamed within milliseconds of the test's end. Missed,
            # the run is held at its end (stdout): after its last file.
            if wait_for last_test_started && busy_for_summary; then
                reached=1
                moment="as checkpoint.bin was replaced after the last test"
            elif [[ -n $FINISHED ]] && alive; then
                reached=1
                moment="after the last file (finished at $FINISHED), before exit"
            fi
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
        release_attempt
        ((RC == 0)) || break
        # The run ended (exit 0) before the signal took effect: a recovery as well, to be
        # checked; then the directory as it was, and the attempt again.
        compare_run
        ((${#DIFFER[@]} == 0)) || fail "kill $k/$N: attempt $ATTEMPT (aec $MODE) ran to the end" \
            "before its kill, and its files differ from the reference run's: ${DIFFER[*]}"
        printf '%2d/%-3d %-8s %-22s %-58s %-5s %-10s %s\n' "$k" "$N" "$(sig_name "$sig")" "$attempt" \
            "${moment:-$kind} (at +${at_ms} ms)" 0 "-" \
            "the run ended first, its files equal the reference's; directory put back"
        missed=$((missed + 1))
        rm -rf "$RUN"
        if [[ -e $SNAPSHOT ]]; then cp -a "$SNAPSHOT" "$RUN"; fi
        ((try <= TRIES)) || fail "kill $k/$N could not be placed: the run ended first" \
            "$try times, the last at its first event (log: $LOG)"
        try=$((try + 1))
    done
    if ((!reached)); then
        fail "kill $k/$N: attempt $ATTEMPT (aec $MODE) exited with $RC before the signal:" \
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
        ((RC == 137)) || fail "kill $k/$N: SIGKILL, but aec exited with $RC (log: $LOG)"
        ;;
    TERM | INT)
        if [[ $sig == TERM ]]; then want=143 count_term=$((count_term + 1)); else want=130 count_int=$((count_int + 1)); fi
        ((RC == want)) || fail "kill $k/$N: $(sig_name "$sig") made aec exit with $RC, not $want:" \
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
    printf '%2d/%-3d %-8s %-22s %-58s %-5s %-10s %s\n' "$k" "$N" "$(sig_name "$sig")" "$attempt" \
        "$moment (at +${at_ms} ms)" "$RC" "$CK" "${what%; }"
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
wait_for false || true
release_attempt
((RC == 0)) || fail "the last attempt (aec $MODE) exited with $RC: $(tail -n 3 "$LOG")"
[[ -z $START_MISMATCH ]] || fail "last attempt: $START_MISMATCH"
echo "after kill $N: aec $MODE from ${expect:-the start} ran to the end (exit 0)"

# ---------------------------------------------------------------------------------------------
# The files, against the reference run.

compare_run
if ((${#DIFFER[@]})); then
    fail "every kill was resumed, but the files differ from the reference run: ${DIFFER[*]}"
fi

now
wall=$(((NOW - CAMPAIGN_T0 + 500000) / 1000000))
echo "signals: $count_kill SIGKILL, $count_term SIGTERM, $count_int SIGINT; during a test point:" \
    "$hit_test, during a checkpoint write: $hit_write, during a start-up (no config.toml or seed," \
    "or before resume's first line): $hit_start, in training: $plain_training; $ATTEMPT attempts" \
    "($missed ran to the end first and were made again); wall time $wall s"
echo "$N/$N kills recovered, files identical"
SUCCESS=1
