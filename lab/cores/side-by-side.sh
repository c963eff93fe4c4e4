#!/usr/bin/env bash
# Issue #19: how a training run uses the machine's cores, alone and beside a second run.
# Times `aec train` of the paper's model (procedural textures, a test of 8 trials) for ITERATIONS
# iterations: one run alone on 1 and on 2 threads, then two runs side by side with 1 and with 2
# threads each. Prints wall and CPU seconds and ms per iteration. Needs a quiet machine.
#
#   lab/cores/side-by-side.sh [ITERATIONS]        # default 4000 (about 15 s per run alone)
set -euo pipefail
iterations=${1:-4000}
aec=${AEC_BIN:-target/release/aec}
[ -x "$aec" ] || cargo build --release --bin aec
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# test_points = 0 still tests before training: one texture, static trials (8 trials).
cat > "$work/config.toml" <<TOML
[training]
iterations = $iterations
test_points = 0

[testing]
max_textures = 1
velocity_fractions = [0.0]
TOML

# One timed run: THREADS NAME; prints "wall user sys" seconds.
run() {
    local threads=$1 name=$2
    /usr/bin/time -f "%e %U %S" -o "$work/$name.time" \
        env RAYON_NUM_THREADS="$threads" "$aec" train --config "$work/config.toml" \
        --seed 1 --out "$work/$name" -q > /dev/null
    cat "$work/$name.time"
}

report() {
    local label=$1 wall=$2 user=$3 sys=$4
    awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v n="$iterations" \
        'BEGIN { printf "%-40s wall %6.1f s  cpu %6.1f s (sys %4.1f)  %5.2f ms/iteration\n", l, w, u + s, s, 1000 * w / n }'
}

for threads in 1 2; do
    read -r wall user sys < <(run "$threads" "alone-$threads")
    report "one run alone, $threads thread(s)" "$wall" "$user" "$sys"
done
for threads in 1 2; do
    run "$threads" "a-$threads" > "$work/a.out" &
    run "$threads" "b-$threads" > "$work/b.out" &
    wait
    for side in a b; do
        read -r wall user sys < "$work/$side.out"
        report "two side by side, $threads thread(s) each: $side" "$wall" "$user" "$sys"
    done
done
