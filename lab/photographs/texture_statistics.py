#!/usr/bin/env python3
"""How the procedural textures differ from photographs (issue #20: tracking on unseen photos).

    python lab/photographs/texture_statistics.py [--photos ../shared/data/kodak-gray] [--out docs/images/texture-statistics.png]

Loads the default procedural textures (`aec.load_textures()`, as a run of the paper's
configuration sees them) and a folder of photographs through the same loader (`textures=`),
and compares per image: the slope alpha of the radially averaged amplitude spectrum
(|F(f)| ~ f^-alpha; natural images about 1), the RMS contrast, the share of flat pixels
(gradient magnitude below 1/255), and the share of gradient energy in horizontal and vertical
orientations. Prints a table (mean +- SD over images) and plots the mean spectra.
Needs `import aec` (crates/aec-py) and matplotlib.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import aec

REPO = pathlib.Path(__file__).resolve().parents[2]


def spectrum(image):
    """Radially averaged amplitude spectrum (frequencies in cycles/pixel, amplitudes)."""
    x = image - image.mean()
    window = np.outer(np.hanning(x.shape[0]), np.hanning(x.shape[1]))
    amplitude = np.abs(np.fft.fftshift(np.fft.fft2(x * window)))
    h, w = x.shape
    fy, fx = np.meshgrid(np.fft.fftshift(np.fft.fftfreq(h)), np.fft.fftshift(np.fft.fftfreq(w)), indexing="ij")
    radius = np.hypot(fx, fy)
    edges = np.geomspace(4.0 / min(h, w), 0.5, 30)
    index = np.digitize(radius.ravel(), edges)
    sums = np.bincount(index, weights=amplitude.ravel(), minlength=len(edges) + 1)[1:len(edges)]
    counts = np.bincount(index, minlength=len(edges) + 1)[1:len(edges)]
    centres = np.sqrt(edges[:-1] * edges[1:])
    keep = counts > 0
    return centres[keep], sums[keep] / counts[keep]


def statistics(image):
    f, a = spectrum(image)
    fit = (f > 0.01) & (f < 0.25)
    alpha = -np.polyfit(np.log(f[fit]), np.log(a[fit]), 1)[0]
    gy, gx = np.gradient(image)
    magnitude = np.hypot(gx, gy)
    energy = magnitude**2
    angle = np.degrees(np.arctan2(gy, gx)) % 180.0
    # Gradient direction 0 deg = a vertical edge; 90 deg = a horizontal edge.
    vertical = energy[(angle < 15) | (angle > 165)].sum() / energy.sum()
    horizontal = energy[np.abs(angle - 90) < 15].sum() / energy.sum()
    return dict(
        alpha=alpha,
        rms_contrast=image.std() / max(image.mean(), 1e-6),
        flat=(magnitude < 1.0 / 255).mean(),
        vertical_edges=vertical,
        horizontal_edges=horizontal,
    ), (f, a)


def describe(images):
    rows, spectra = zip(*(statistics(np.asarray(im, dtype=np.float64)) for im in images))
    table = {key: (np.mean([r[key] for r in rows]), np.std([r[key] for r in rows])) for key in rows[0]}
    f = spectra[0][0]
    mean_spectrum = np.exp(np.mean([np.log(a / a[0]) for _, a in spectra], axis=0))
    return table, f, mean_spectrum


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", default=str(REPO.parent / "shared" / "data" / "kodak-gray"))
    parser.add_argument("--out", default=str(REPO / "docs" / "images" / "texture-statistics.png"))
    args = parser.parse_args()
    procedural = aec.load_textures()
    photos = aec.load_textures(overrides={"textures.train": 20, "textures.test": 4}, textures=args.photos)
    sets = {
        f"procedural ({len(procedural['train'])} train + {len(procedural['test'])} test)": procedural["train"] + procedural["test"],
        f"photographs ({len(photos['train']) + len(photos['test'])}, {pathlib.Path(args.photos).name})": photos["train"] + photos["test"],
    }
    described = {name: describe(images) for name, images in sets.items()}
    keys = list(next(iter(described.values()))[0])
    print("| statistic | " + " | ".join(described) + " |")
    print("| --- |" + " ---: |" * len(described))
    for key in keys:
        cells = [f"{t[key][0]:.3f} +- {t[key][1]:.3f}" for t, _, _ in described.values()]
        print(f"| {key} | " + " | ".join(cells) + " |")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for name, (table, f, a) in described.items():
        ax1.loglog(f, a, label=f"{name}: alpha {table['alpha'][0]:.2f}")
    ax1.set_xlabel("spatial frequency (cycles/pixel)")
    ax1.set_ylabel("amplitude (relative to the lowest band)")
    ax1.set_title("radially averaged amplitude spectrum, mean over images")
    ax1.legend(fontsize=8)
    width = 0.35
    for i, (name, (table, _, _)) in enumerate(described.items()):
        means = [table[k][0] for k in keys[1:]]
        sds = [table[k][1] for k in keys[1:]]
        ax2.bar(np.arange(len(means)) + i * width, means, width, yerr=sds, label=name.split(" (")[0])
    ax2.set_xticks(np.arange(len(keys) - 1) + width / 2, keys[1:], rotation=15, fontsize=8)
    ax2.set_title("per-image statistics (mean +- SD)")
    ax2.legend(fontsize=8)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
