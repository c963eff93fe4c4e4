#!/usr/bin/env python3
"""Which image content do the tracking errors follow? (issue #20: photographs never seen)

    python lab/photographs/photo_content.py EVALUATION:OVERRIDES [EVALUATION:OVERRIDES ...] [--out PNG]

Each argument names an `aec evaluate` output directory (its tests.csv) and, after a colon, the
texture overrides it was evaluated with as `key=value,key=value` (e.g.
`runs/photo-content/on-kodak:textures.folder=../shared/data/kodak-gray,textures.train=0,textures.test=24`),
so that the images are loaded in the order of tests.csv's `texture` column. Per test image it
prints the median |error| at the last iteration of its trials (vergence deg, pan and tilt
deg/iteration) and the mean |pan|, |tilt|, next to statistics of the image's centre (the
central 256 x 256 px of the 600 px texture: what the eyes see while they track, the stimulus
starting straight ahead and moving at most 7.5 deg) and of the whole image; then Spearman's rank
correlation of the mean |pan| and |tilt| with each statistic over all images of all sets, and
plots the strongest. Two sets that share images (two agents evaluated on the same photographs)
are compared image by image: do the same images defeat both? Needs `import aec` (crates/aec-py), numpy, scipy and matplotlib.
"""

import argparse
import csv
import importlib.util
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats as sstats

import aec

REPO = pathlib.Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("texture_statistics", REPO / "lab" / "photographs" / "texture_statistics.py")
texture_statistics = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(texture_statistics)


def parse_overrides(text):
    overrides, folder = {}, None
    for item in filter(None, text.split(",")):
        key, value = item.split("=", 1)
        if key == "textures.folder":
            folder = value
            continue
        overrides[key] = int(value) if value.lstrip("-").isdigit() else value
    return overrides, folder


def per_texture_errors(path):
    rows = list(csv.DictReader(open(path)))
    last = max(int(r["iteration"]) for r in rows)
    by_texture = {}
    for r in rows:
        if int(r["iteration"]) != last:
            continue
        by_texture.setdefault(int(r["texture"]), []).append(
            [abs(float(r[k])) for k in ("vergence_error", "pan_error", "tilt_error")]
        )
    return {t: np.asarray(v) for t, v in sorted(by_texture.items())}


def content(image, centre=256):
    """Statistics of the central crop (prefixed c_) and of the whole image."""
    h, w = image.shape
    top, left = (h - centre) // 2, (w - centre) // 2
    crop = image[top : top + centre, left : left + centre]
    out = {}
    for prefix, x in (("c_", crop), ("", image)):
        values, _ = texture_statistics.statistics(x)
        gy, gx = np.gradient(x)
        values["gradient_rms"] = float(np.sqrt(np.mean(gx**2 + gy**2)))
        # Pan slip shows through horizontal intensity changes, tilt slip through vertical ones
        # (the aperture problem): each one's share of the gradient energy.
        values["x_gradient_share"] = float(np.sum(gx**2) / max(np.sum(gx**2 + gy**2), 1e-12))
        out.update({prefix + k: float(v) for k, v in values.items()})
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("evaluations", nargs="+")
    parser.add_argument("--out", default=str(REPO / "docs" / "images" / "photo-content.png"))
    args = parser.parse_args()
    records = []
    for spec in args.evaluations:
        directory, _, text = spec.partition(":")
        overrides, folder = parse_overrides(text)
        loaded = aec.load_textures(overrides=overrides, textures=folder)
        errors = per_texture_errors(pathlib.Path(directory) / "tests.csv")
        for t, e in errors.items():
            image = np.asarray(loaded["test"][t], dtype=np.float64)
            records.append(
                dict(
                    set=pathlib.Path(directory).name,
                    name=loaded["test_names"][t],
                    trials=len(e),
                    vergence=float(np.median(e[:, 0])),
                    pan=float(np.median(e[:, 1])),
                    tilt=float(np.median(e[:, 2])),
                    mean_pan=float(e[:, 1].mean()),
                    mean_tilt=float(e[:, 2].mean()),
                    **content(image),
                )
            )
    keys = [k for k in records[0] if k not in ("set", "name", "trials", "vergence", "pan", "tilt", "mean_pan", "mean_tilt")]
    print("| set | image | vergence | pan | tilt | mean \\|pan\\| | mean \\|tilt\\| | centre: flat | centre: RMS contrast | centre: gradient RMS | centre: x-gradient share | centre: alpha |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in records:
        print(
            f"| {r['set']} | {r['name']} | {r['vergence']:.3f} | {r['pan']:.3f} | {r['tilt']:.3f} | "
            f"{r['mean_pan']:.3f} | {r['mean_tilt']:.3f} | {r['c_flat']:.2f} | {r['c_rms_contrast']:.2f} | "
            f"{r['c_gradient_rms']:.4f} | {r['c_x_gradient_share']:.2f} | {r['c_alpha']:.2f} |"
        )
    sets = sorted({r["set"] for r in records})
    print("\nper set, mean over images (mean |pan|, mean |tilt|, centre flat share, centre gradient RMS):")
    for s in sets:
        rs = [r for r in records if r["set"] == s]
        print(
            f"  {s}: {np.mean([r['mean_pan'] for r in rs]):.3f}, {np.mean([r['mean_tilt'] for r in rs]):.3f}, "
            f"{np.mean([r['c_flat'] for r in rs]):.2f}, {np.mean([r['c_gradient_rms'] for r in rs]):.4f}"
        )
    print("\nSpearman rho over all images (and within each set) of mean |pan| / mean |tilt| with:")
    correlations = {}
    for k in keys:
        x = np.array([r[k] for r in records])
        row = []
        for target in ("mean_pan", "mean_tilt"):
            y = np.array([r[target] for r in records])
            rho, p = sstats.spearmanr(x, y)
            within = []
            for s in sets:
                idx = [i for i, r in enumerate(records) if r["set"] == s]
                within.append(sstats.spearmanr(x[idx], y[idx])[0])
            row.append((rho, p, within))
        correlations[k] = row
        cells = "; ".join(
            f"{t}: {rho:+.2f} (p {p:.1e}; within {', '.join(f'{w:+.2f}' for w in within)})"
            for t, (rho, p, within) in zip(("pan", "tilt"), row)
        )
        print(f"  {k:>22}: {cells}")
    for i, a in enumerate(sets):
        for b in sets[i + 1 :]:
            shared = sorted({r["name"] for r in records if r["set"] == a} & {r["name"] for r in records if r["set"] == b})
            if len(shared) < 5:
                continue
            pick = lambda s, k: [next(r[k] for r in records if r["set"] == s and r["name"] == n) for n in shared]
            cells = "; ".join(
                f"{k}: Spearman {sstats.spearmanr(pick(a, k), pick(b, k))[0]:+.2f}, means {np.mean(pick(a, k)):.3f} / {np.mean(pick(b, k)):.3f}"
                for k in ("mean_pan", "mean_tilt", "vergence")
            )
            print(f"\nthe same {len(shared)} images in {a} and {b}: {cells}")
    strongest = sorted(keys, key=lambda k: -abs(correlations[k][0][0]))[:3]
    fig, axes = plt.subplots(1, len(strongest), figsize=(4.2 * len(strongest), 3.6), constrained_layout=True)
    for ax, k in zip(np.atleast_1d(axes), strongest):
        for s in sets:
            rs = [r for r in records if r["set"] == s]
            ax.scatter([r[k] for r in rs], [r["mean_pan"] for r in rs], label=s, s=18)
        ax.set_xlabel(k.replace("c_", "centre: "))
        ax.set_ylabel("mean |pan error| (deg/iteration)")
        ax.set_title(f"Spearman {correlations[k][0][0]:+.2f}")
        ax.legend(fontsize=7)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
