#!/usr/bin/env bash
# Does a study keep both cores busy? Runs the same 4 members (the paper's agent, 10^4
# iterations, test points before and after on 2 test textures) once with --jobs 1 and once with
# --jobs 2 and prints both wall times; docs/PERFORMANCE.md records the result. Run it on a quiet
# machine: anything else running makes both numbers meaningless.
#
#   lab/cores/study-speed.sh [AEC binary, default target/release/aec]
set -euo pipefail
AEC=${1:-target/release/aec}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
args=(--seeds 4 --length 10000 --set training.test_points=1 --set textures.test=2)
for jobs in 1 2; do
    start=$(date +%s.%N)
    "$AEC" --quiet study run "$ROOT/studies/paper-figure5a.toml" --out "$WORK/jobs-$jobs" \
        --jobs "$jobs" "${args[@]}" > /dev/null
    end=$(date +%s.%N)
    printf 'jobs %s: %.1f s for 4 members\n' "$jobs" "$(echo "$end - $start" | bc)"
done
# The members of both studies must be the same runs.
for m in "$WORK"/jobs-1/STD/seed-*; do
    cmp "$m/checkpoint.bin" "$WORK/jobs-2/STD/$(basename "$m")/checkpoint.bin"
done
echo "same checkpoints with 1 and 2 jobs"
