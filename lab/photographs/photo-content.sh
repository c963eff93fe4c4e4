#!/usr/bin/env bash
# Issue #20, photographs the agent never saw: which image content do the tracking errors follow?
# Trains the defaults 10^5 iterations (seed SEED) on the procedural textures (`std`) or on 20
# Kodak photographs (`kodak`), evaluates the agent on 23 of the 24 Kodak photographs and on 24
# procedural test textures (216 trials per image), then relates each image's errors to its
# content (lab/photographs/photo_content.py; docs/images/photo-content-*.png) and to how sharply the
# reward singles out zero slip on it (the slip_decoding example, lab/photographs/slip_reward.py;
# docs/images/slip-reward-*.png); once both agents of a seed are evaluated, compares them image
# by image.
#   lab/photographs/photo-content.sh [AEC_BINARY] [SEED] [std|kodak]
set -euo pipefail
cd "$(dirname "$0")/../.."
aec=${1:-target/release/aec}
seed=${2:-1}
training=${3:-std}
python=${PYTHON:-target/pyenv/bin/python}
root=runs/photo-content
name=$(echo "$training" | tr a-z A-Z)-$seed
run="$root/$name"
if [ ! -d "$run" ]; then
  "$aec" -q train --config "lab/photographs/train-$training.toml" --seed "$seed" --out "$run"
elif ! grep -q "^100000," "$run/tests.csv" 2>/dev/null; then
  "$aec" -q resume "$run"   # a killed run continues from its last checkpoint
fi
for set in kodak-all procedural-24; do
  out="$root/$name-on-$set"
  [ -f "$out/evaluation.json" ] || "$aec" -q evaluate "$run" \
    --config "lab/photographs/$set.toml" --out "$out"
done
"$python" lab/photographs/photo_content.py \
  "$root/$name-on-kodak-all:textures.folder=../shared/data/kodak-gray,textures.train=1,textures.test=23" \
  "$root/$name-on-procedural-24:textures.train=100,textures.test=24" \
  --out "docs/images/photo-content-$(echo "$name" | tr A-Z a-z).png"
# The reward's drop under slip on every image (slip_decoding's per-texture table), against the
# errors. Needs the example built: cargo build --release --example slip_decoding.
slip=target/release/examples/slip_decoding
sets=()
for set in kodak-all procedural-24; do
  for joint in pan tilt; do
    log="$root/$name-on-$set/slip-$joint.txt"
    [ -s "$log" ] || "$slip" "$run" "$joint" "lab/photographs/$set.toml" > "$log"
  done
  sets+=("${set%%-*}:$root/$name-on-$set:$root/$name-on-$set/slip-pan.txt:$root/$name-on-$set/slip-tilt.txt")
done
"$python" lab/photographs/slip_reward.py "${sets[@]}" \
  --out "docs/images/slip-reward-$(echo "$name" | tr A-Z a-z).png"
# Both agents of this seed evaluated: do the same photographs defeat both? (image by image)
if [ -f "$root/STD-$seed-on-kodak-all/evaluation.json" ] && [ -f "$root/KODAK-$seed-on-kodak-all/evaluation.json" ]; then
  kodak="textures.folder=../shared/data/kodak-gray,textures.train=1,textures.test=23"
  "$python" lab/photographs/photo_content.py "$root/STD-$seed-on-kodak-all:$kodak" \
    "$root/KODAK-$seed-on-kodak-all:$kodak" --out "$root/both-agents-$seed.png"
fi
