#!/usr/bin/env bash
# Issue #20, photographs the agent never saw, both ways at 3 seeds: the Kodak-trained
# rf-investigation agents on the procedural test textures (`aec evaluate`), then per seed the
# medians (and mean |pan|, |tilt|) of every agent on its own test set and on the other one, and
# the STD agents' change on the Kodak photographs against their own tests (the 20 % goal).
# The STD-on-Kodak evaluations come from lab/photographs/texture-variants.sh (run it first).
#   lab/photographs/cross-tests.sh [AEC_BINARY] [STUDY_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
aec=${1:-target/release/aec}
study=${2:-runs/rf-investigation}
python=${PYTHON:-target/pyenv/bin/python}
for seed in 1 2 3; do
  out="runs/rf-investigation-eval/kodak-$seed-on-procedural"
  [ -f "$out/evaluation.json" ] || "$aec" -q evaluate "$study/kodak/seed-$seed" \
    --config lab/photographs/procedural-test-textures.toml --out "$out"
done
STUDY="$study" "$python" - <<'PY'
import csv, os, pathlib
import numpy as np

def last_point(path):
    rows = list(csv.DictReader(open(path)))
    last = max(int(r["iteration"]) for r in rows)
    rows = [r for r in rows if int(r["iteration"]) == last]
    error = lambda k: np.abs([float(r[k]) for r in rows])
    return dict(vergence=np.median(error("vergence_error")), pan=np.median(error("pan_error")),
                tilt=np.median(error("tilt_error")), mean_pan=error("pan_error").mean(),
                mean_tilt=error("tilt_error").mean())

study = pathlib.Path(os.environ["STUDY"])
cases = []
for seed in (1, 2, 3):
    cases.append((f"kodak {seed}", "own Kodak tests", study / f"kodak/seed-{seed}/tests.csv"))
    cases.append((f"kodak {seed}", "procedural", pathlib.Path(f"runs/rf-investigation-eval/kodak-{seed}-on-procedural/tests.csv")))
    cases.append((f"STD {seed}", "own procedural tests", study / f"STD/seed-{seed}/tests.csv"))
    cases.append((f"STD {seed}", "Kodak", pathlib.Path(f"runs/texture-variants-eval/STD-{seed}-on-kodak-test-images/tests.csv")))
print("| agent | tested on | vergence | pan | tilt | mean |pan| | mean |tilt| |")
print("| --- | --- | --- | --- | --- | --- | --- |")
results = {}
for agent, tested, path in cases:
    if not path.exists():
        print(f"| {agent} | {tested} | missing: {path} | | | | |")
        continue
    r = results[(agent, tested)] = last_point(path)
    print(f"| {agent} | {tested} | {r['vergence']:.3f} | {r['pan']:.3f} | {r['tilt']:.3f} | {r['mean_pan']:.3f} | {r['mean_tilt']:.3f} |")
print()
for seed in (1, 2, 3):
    own, photos = results.get((f"STD {seed}", "own procedural tests")), results.get((f"STD {seed}", "Kodak"))
    if own and photos:
        change = {k: photos[k] / own[k] - 1 for k in ("vergence", "pan", "tilt")}
        print(f"STD seed {seed} on Kodak vs its own tests: " + ", ".join(f"{k} {v:+.0%}" for k, v in change.items()))
PY
