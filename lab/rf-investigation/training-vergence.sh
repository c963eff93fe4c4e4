#!/usr/bin/env bash
# The training-time vergence error and gaze resets of every member of a study directory (the
# table behind "What the agent sees while it learns" in lab/rf-investigation/rf-investigation.reading.md):
# the mean of metrics.csv's vergence_error over the first 10^4 iterations and over the second
# half of training, and the mean gaze resets per metrics window.
#   lab/rf-investigation/training-vergence.sh runs/rf-investigation
set -euo pipefail
dir=${1:?usage: $0 STUDY_DIR}
printf '%-28s %12s %12s %16s\n' member "first 1e4" "second half" "resets/window"
for metrics in "$dir"/*/seed-*/metrics.csv; do
    member=${metrics#"$dir"/}
    member=${member%/metrics.csv}
    awk -F, -v m="$member" '
        NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
        { rows[NR] = $0; last = $col["iteration"] }
        END {
            for (r in rows) {
                split(rows[r], f, ",")
                it = f[col["iteration"]]
                if (it <= 10000) { a += f[col["vergence_error"]]; na++ }
                if (it > last / 2) { b += f[col["vergence_error"]]; nb++; g += f[col["gaze_resets"]] }
            }
            if (na && nb) printf "%-28s %12.3f %12.3f %16.1f\n", m, a / na, b / nb, g / nb
        }' "$metrics"
done
