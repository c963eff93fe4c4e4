#!/bin/sh
# What monocular deprivation's blur costs a whole vergence-only run (issue #30): the preset,
# N iterations without test points, plain and with the right eye blurred (33 px isotropic),
# side by side on one thread each (so both see the same machine), timed by `aec train`'s
# summary.json (wall_seconds).
#   lab/rearing/cost/run.sh target/release/aec [N]
set -eu
aec=$1
n=${2:-6000}
out=$(mktemp -d)
common="--set training.iterations=$n --set training.test_points=0"
"$aec" --quiet config configs/vergence_only.toml $common > "$out/plain.toml"
"$aec" --quiet config configs/vergence_only.toml $common \
    --set world.optics.right.blur_sigma_x_px=33.0 --set world.optics.right.blur_sigma_y_px=33.0 > "$out/md.toml"
for c in plain md; do
    RAYON_NUM_THREADS=1 "$aec" --quiet train --config "$out/$c.toml" --out "$out/$c" > /dev/null &
done
wait
for c in plain md; do
    printf '%s: %s s for %s iterations\n' "$c" \
        "$(sed -n 's/.*"wall_seconds": \([0-9.]*\).*/\1/p' "$out/$c/summary.json")" "$n"
done
rm -rf "$out"
