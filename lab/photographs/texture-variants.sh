#!/usr/bin/env bash
# Issue #20: does what differs between the procedural textures and photographs explain the
# worse tracking on photographs? Tests the rf-investigation STD agents (3 seeds) on procedural
# test textures changed one statistic at a time, and on the 4 Kodak test photographs, and prints
# the medians (vergence deg, pan and tilt deg/iteration).
#   lab/photographs/texture-variants.sh [AEC_BINARY] [STUDY_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
aec=${1:-target/release/aec}
study=${2:-runs/rf-investigation}
python=${PYTHON:-target/pyenv/bin/python}
"$python" lab/photographs/texture_variants.py "$study/STD/seed-1" runs/texture-variants
for seed in 1 2 3; do
  run="$study/STD/seed-$seed"
  for config in lab/photographs/texture-variants/*.toml lab/photographs/kodak-test-images.toml; do
    name=$(basename "$config" .toml)
    out="runs/texture-variants-eval/STD-$seed-on-$name"
    [ -f "$out/evaluation.json" ] || "$aec" -q evaluate "$run" --config "$config" --out "$out"
  done
done
"$python" - <<'PY'
import csv, json, pathlib
import numpy as np
rows = {}
for path in sorted(pathlib.Path("runs/texture-variants-eval").glob("STD-*-on-*/evaluation.json")):
    seed, name = path.parent.name.split("-on-")
    s = json.loads(path.read_text())["summary"]
    trials = list(csv.DictReader(open(path.parent / "tests.csv")))
    mean = lambda k: np.mean([abs(float(r[k])) for r in trials])
    rows.setdefault(name, []).append((s["vergence"]["median"], s["pan"]["median"], s["tilt"]["median"],
                                      mean("pan_error"), mean("tilt_error")))
print("| test set | seeds | vergence median | pan median | tilt median | mean |pan| | mean |tilt| |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for name, values in rows.items():
    cells = [" / ".join(f"{v[k]:.3f}" for v in values) for k in range(3)]
    means = [f"{np.mean([v[k] for v in values]):.3f}" for k in (3, 4)]
    print(f"| {name} | {len(values)} | " + " | ".join(cells + means) + " |")
PY
