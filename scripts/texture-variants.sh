#!/usr/bin/env bash
# Issue #20: does what differs between the procedural textures and photographs explain the
# worse tracking on photographs? Tests the rf-investigation STD agents (3 seeds) on procedural
# test textures changed one statistic at a time, and on the 4 Kodak test photographs, and prints
# the medians (vergence deg, pan and tilt deg/iteration).
#   scripts/texture-variants.sh [AEC_BINARY] [STUDY_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
aec=${1:-target/release/aec}
study=${2:-runs/rf-investigation}
python=${PYTHON:-target/pyenv/bin/python}
"$python" scripts/texture_variants.py "$study/STD/seed-1" runs/texture-variants
for seed in 1 2 3; do
  run="$study/STD/seed-$seed"
  for config in studies/evaluations/texture-variants/*.toml studies/evaluations/kodak-test-images.toml; do
    name=$(basename "$config" .toml)
    out="runs/texture-variants-eval/STD-$seed-on-$name"
    [ -f "$out/evaluation.json" ] || "$aec" -q evaluate "$run" --config "$config" --out "$out"
  done
done
"$python" - <<'PY'
import json, pathlib
rows = {}
for path in sorted(pathlib.Path("runs/texture-variants-eval").glob("STD-*-on-*/evaluation.json")):
    seed, name = path.parent.name.split("-on-")
    s = json.loads(path.read_text())["summary"]
    rows.setdefault(name, []).append((s["vergence"]["median"], s["pan"]["median"], s["tilt"]["median"]))
print("| test set | seeds | vergence | pan | tilt |")
print("| --- | --- | --- | --- | --- |")
for name, values in rows.items():
    cells = [" / ".join(f"{v[k]:.3f}" for v in values) for k in range(3)]
    print(f"| {name} | {len(values)} | " + " | ".join(cells) + " |")
PY
