#!/usr/bin/env bash
# Issue 33: is the kill campaign flaky? Runs scripts/kill-campaign.sh at plan seeds FIRST..LAST
# one after the other and prints one line per campaign (plan seed, exit status, wall seconds,
# the summary line); a failed campaign's whole output is kept in $TMPDIR/kill-repeat-seed-N.log.
# Usage: lab/kill-campaign/repeat.sh AEC_BINARY [FIRST] [LAST]
set -uo pipefail
cd "$(dirname "$0")/../.."
aec=${1:?the aec binary}
first=${2:-1}
last=${3:-20}
for seed in $(seq "$first" "$last"); do
  start=$(date +%s.%N)
  out=$(bash scripts/kill-campaign.sh --aec "$aec" --seed "$seed" 2>&1)
  rc=$?
  took=$(echo "$(date +%s.%N) - $start" | bc)
  printf 'seed %2d  exit %d  %5.1f s  %s\n' "$seed" "$rc" "$took" "$(echo "$out" | tail -1)"
  if [ "$rc" -ne 0 ]; then
    echo "$out" > "${TMPDIR:-/tmp}/kill-repeat-seed-$seed.log"
  fi
done
