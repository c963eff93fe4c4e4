#!/usr/bin/env python3
"""Procedural test textures changed one statistic at a time, for `aec evaluate` (issue #20).

    python lab/photographs/texture_variants.py runs/rf-investigation/STD/seed-1 runs/texture-variants
    lab/photographs/texture-variants.sh                      # writes them and runs every evaluation

Takes the first 8 test textures of the trained run (procedural, never trained on) and writes
each variant as 8-bit PNGs into OUT/<variant>/: `original` (the PNG round trip, the control),
`blur-1` and `blur-2` (Gaussian low-pass, sigma 1 and 2 px: the photographs' steeper spectra),
`contrast-0.75` (deviations from the mean scaled by 0.75: the photographs' lower contrast).
`lab/photographs/texture-variants/<variant>.toml` tests a run on a folder of them.
"""

import argparse
import pathlib

import numpy as np
from PIL import Image

import aec


def gaussian_blur(image, sigma):
    """Separable Gaussian low-pass with reflected borders."""
    radius = int(np.ceil(3 * sigma))
    x = np.arange(-radius, radius + 1)
    kernel = np.exp(-(x**2) / (2 * sigma**2))
    kernel /= kernel.sum()
    padded = np.pad(image, radius, mode="reflect")
    rows = np.apply_along_axis(lambda r: np.convolve(r, kernel, mode="valid"), 1, padded)
    return np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="valid"), 0, rows)


VARIANTS = {
    "original": lambda im: im,
    "blur-1": lambda im: gaussian_blur(im, 1.0),
    "blur-2": lambda im: gaussian_blur(im, 2.0),
    "contrast-0.75": lambda im: im.mean() + 0.75 * (im - im.mean()),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a trained run on the procedural textures")
    parser.add_argument("out", help="where the variant folders go (under runs/: generated data)")
    parser.add_argument("--count", type=int, default=8)
    args = parser.parse_args()
    textures = aec.load_textures(run=args.run)["test"][: args.count]
    for name, change in VARIANTS.items():
        folder = pathlib.Path(args.out) / name
        folder.mkdir(parents=True, exist_ok=True)
        for i, image in enumerate(textures):
            pixels = np.clip(change(np.asarray(image, dtype=np.float64)), 0.0, 1.0)
            Image.fromarray(np.round(pixels * 255).astype(np.uint8)).save(folder / f"test-{i}.png")
        print(f"wrote {len(textures)} images to {folder}")


if __name__ == "__main__":
    main()
