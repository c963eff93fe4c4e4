#!/usr/bin/env python3
"""Does the reward tell the slip on each image? (issue #20: photographs never seen)

    python lab/photographs/slip_reward.py LABEL:EVALUATION:PAN_LOG:TILT_LOG [...] [--out PNG]

Each argument names a set of test images: a label, the `aec evaluate` output directory of the
agent on those images (its tests.csv) and the outputs of
`cargo run --release --example slip_decoding -- RUN pan|tilt TEXTURES_CONFIG` for the same agent
and images (their per-texture table: how much the reward drops for slips of 0.5-4 deg/s against
zero slip). Prints, per set and joint, the range of the drop and Spearman's rank correlation of
each image's drop with its mean |error| at the last iteration of its trials, and plots one
against the other (one panel per joint, one colour per set). Needs numpy, scipy and matplotlib.
"""

import argparse
import csv
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats as sstats

ROW = re.compile(r"\s+(\d+)\s+(\S+)\s+(-?[\d.]+)\s+(-?[\d.]+)$")


def drops(log):
    """Per texture index: (name, reward at zero slip, mean drop) from a slip_decoding log."""
    out = {}
    with open(log) as f:
        for line in f:
            m = ROW.match(line)
            if m:
                out[int(m.group(1))] = (m.group(2), float(m.group(3)), float(m.group(4)))
    if not out:
        raise SystemExit(f"{log}: no per-texture table (an old slip_decoding output?)")
    return out


def mean_abs_errors(evaluation, joint):
    by_texture = {}
    with open(f"{evaluation}/tests.csv") as f:
        for r in csv.DictReader(f):
            by_texture.setdefault(int(r["texture"]), []).append(abs(float(r[f"{joint}_error"])))
    return {t: float(np.mean(v)) for t, v in by_texture.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("sets", nargs="+", help="LABEL:EVALUATION:PAN_LOG:TILT_LOG")
    parser.add_argument("--out", default="slip-reward.png")
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4.0), constrained_layout=True)
    for k, spec in enumerate(args.sets):
        label, evaluation, *logs = spec.split(":")
        if len(logs) != 2:
            raise SystemExit(f"{spec}: expected LABEL:EVALUATION:PAN_LOG:TILT_LOG")
        for ax, joint, log in zip(axes, ["pan", "tilt"], logs):
            d, e = drops(log), mean_abs_errors(evaluation, joint)
            textures = sorted(set(d) & set(e))
            x = np.array([d[t][2] for t in textures])
            y = np.array([e[t] for t in textures])
            rho, p = sstats.spearmanr(x, y)
            print(
                f"{label} {joint}: {len(textures)} images, drop {x.min():.4f}-{x.max():.4f} "
                f"(mean {x.mean():.4f}), mean |error| {y.mean():.3f}; Spearman(drop, |error|) "
                f"{rho:+.2f} (p = {p:.2g})"
            )
            ax.scatter(x, y, s=18, color=f"C{k}", label=f"{label} (Spearman {rho:+.2f})")
            worst = textures[int(np.argmax(y))]
            ax.annotate(d[worst][0].removesuffix(".png"), (d[worst][2], e[worst]), fontsize=7)
    for ax, joint in zip(axes, ["pan", "tilt"]):
        ax.set_xlabel(f"reward drop for {joint} slips of 0.5-4 deg/s")
        ax.set_ylabel(f"mean |{joint} error| (deg/iteration)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("Per image: how sharply the reward singles out zero slip, and the tracking error")
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
