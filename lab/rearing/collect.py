#!/usr/bin/env python3
"""The rearing studies' numbers, member by member (issue 30, docs/REARING.md).

    python3 lab/rearing/collect.py runs/rearing-vergence-only [--aec target/debug/aec]

For every finished member trained from scratch or continued, runs `aec figures MEMBER
--no-joint-fits --out MEMBER/figures` once (skipped when its reward_landscape.json exists) and
prints a Markdown table: the vergence error at the first and the last test point (median of
|error|, deg), the depth of the reward landscape (the mean reward at zero vergence error minus
that at |error| >= 2 deg: 0 is flat), the binocularity of the trained atoms at t (eq. 11 of
Klimmasch et al. 2021: the share of the counted atoms with |b| < 0.5, and the mean b: negative
is the left eye), per scale, and the left eye's orientations (share of the counted fits in the
0 deg = vertical-stripe bin and in the 90 deg bin), and the share of the last test point's
trials that end with the error they started with ("kept still": such an agent scores the
median start error, 0.99 deg here, without verging at all). Test-only members (induced
aniseikonia) are listed with their vergence error.
"""

import argparse
import csv
import json
import math
import pathlib
import subprocess


def finished(member):
    summary = member / "summary.json"
    if not summary.exists():
        return None
    s = json.loads(summary.read_text())
    return s if s["iterations_done"] >= s["iterations_total"] else None


def kept_still(member):
    """The share of the last test point's trials that end with the vergence error they started
    with (within 0.05 deg): an agent that keeps its eyes still scores the trials' median start
    error, 0.99 deg on the vergence-only preset's 80 trials, which is no vergence at all."""
    baseline = None
    for line in (member / "config.toml").read_text().splitlines():
        if line.startswith("baseline"):
            baseline = float(line.split("=")[1])
    rows = list(csv.DictReader((member / "tests.csv").open()))
    if baseline is None or not rows:
        return float("nan")
    last = max(int(r["iteration"]) for r in rows)
    rows = [r for r in rows if int(r["iteration"]) == last]

    def start_error(r):
        angle = lambda d: math.degrees(2 * math.atan(baseline / 2 / float(d)))
        return abs(angle(r["stimulus_distance"]) - angle(r["fixation_distance"]))

    still = sum(1 for r in rows if abs(abs(float(r["vergence_error"])) - start_error(r)) < 0.05)
    return still / len(rows)


def landscape_depth(path):
    d = json.loads(path.read_text())["trained"]
    pairs = [(e, r) for e, r in zip(d["errors"], d["reward"]) if r is not None]
    zero = [r for e, r in pairs if abs(e) < 1e-9]
    far = [r for e, r in pairs if abs(e) >= 2.0]
    return zero[0] - sum(far) / len(far)


def binocularity(scale):
    h = scale["rearing"]["trained"]["binocularity_t"]
    shares, edges = h["shares"], h["edges"]
    centres = [(a + b) / 2 for a, b in zip(edges, edges[1:])]
    binocular = sum(s for s, c in zip(shares, centres) if abs(c) < 0.5)
    mean = sum(s * c for s, c in zip(shares, centres)) / max(sum(shares), 1e-12)
    return binocular, mean


def quantile(sorted_values, q):
    """Linear interpolation between the order statistics (numpy's default)."""
    if not sorted_values:
        return float("nan")
    x = q * (len(sorted_values) - 1)
    i = int(x)
    j = min(i + 1, len(sorted_values) - 1)
    return sorted_values[i] + (x - i) * (sorted_values[j] - sorted_values[i])


def disparity_tuning(figures, scale):
    """Claim 5: the atoms of `scale` ("coarse", "fine") whose two halves are both fitted
    (each leaves <= 0.2 of its energy unexplained) and binocular (|b| < 0.5, eq. 11): their share
    of all atoms, and the median and interquartile range of their preferred horizontal
    disparity in degrees (the left and right fits' offset along the Gabor's axis)."""
    tuning = json.loads((figures / "tuning.json").read_text())
    deg_per_px = next(s["deg_per_px"] for s in tuning["scales"] if s["scale"] == scale)
    rows = list(csv.DictReader((figures / f"atoms_{scale}_trained.csv").open()))
    tuned = [
        float(r["disparity_t_px"]) * deg_per_px
        for r in rows
        if r["binocularity_t"] not in ("", "nan")
        and float(r["unexplained_left_t"]) <= 0.2
        and float(r["unexplained_right_t"]) <= 0.2
        and abs(float(r["binocularity_t"])) < 0.5
        and r["disparity_t_px"] not in ("", "nan")
    ]
    tuned.sort()
    median = quantile(tuned, 0.5)
    iqr = quantile(tuned, 0.75) - quantile(tuned, 0.25)
    return len(tuned) / max(len(rows), 1), median, iqr


def print_disparity_table(study_dir, study):
    print()
    print("| member | disparity-tuned coarse / fine | median disparity deg coarse / fine "
          "| IQR deg coarse / fine |")
    print("| --- | --- | --- | --- |")
    for m in study["members"]:
        member = study_dir / m["condition"] / f"seed-{m['seed']}"
        figures = member / "figures"
        if not (figures / "atoms_fine_trained.csv").exists():
            continue
        c, f = disparity_tuning(figures, "coarse"), disparity_tuning(figures, "fine")
        print(f"| {m['condition']}/seed-{m['seed']} | {c[0]:.2f} / {f[0]:.2f} "
              f"| {c[1]:+.2f} / {f[1]:+.2f} | {c[2]:.2f} / {f[2]:.2f} |")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("study_dir", type=pathlib.Path)
    parser.add_argument("--aec", default="target/debug/aec")
    parser.add_argument("--disparity", action="store_true",
                        help="also print the disparity table of claim 5 (from the figures)")
    args = parser.parse_args()
    study = json.loads((args.study_dir / "study.json").read_text())
    print("| member | vergence deg (first -> last) | kept still | landscape depth "
          "| binocular coarse / fine | mean b coarse / fine | left 0 / 90 deg |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for m in study["members"]:
        member = args.study_dir / m["condition"] / f"seed-{m['seed']}"
        kind = m["kind"] if isinstance(m["kind"], str) else next(iter(m["kind"]))
        if kind == "evaluate":
            record = member / "evaluation.json"
            if record.exists():
                v = json.loads(record.read_text())["summary"]["vergence"]["median"]
                print(f"| {m['condition']}/seed-{m['seed']} (test only) | {v:.3f} "
                      f"| {kept_still(member):.2f} | | | | |")
            continue
        s = finished(member)
        if s is None:
            continue
        figures = member / "figures"
        if not (figures / "reward_landscape.json").exists():
            subprocess.run([args.aec, "figures", str(member), "--no-joint-fits", "--out",
                            str(figures)], check=True, stdout=subprocess.DEVNULL)
        tests = s["tests"]
        first, last = tests[0]["vergence"]["median"], tests[-1]["vergence"]["median"]
        depth = landscape_depth(figures / "reward_landscape.json")
        tuning = json.loads((figures / "tuning.json").read_text())
        b = [binocularity(scale) for scale in tuning["scales"]]
        o = tuning["orientation_left_pooled"]["trained"]
        total = max(sum(o), 1)
        i90 = tuning["orientation_left_pooled"]["bin_centres_deg"].index(90.0)
        print(f"| {m['condition']}/seed-{m['seed']} | {first:.3f} -> {last:.3f} "
              f"| {kept_still(member):.2f} | {depth:.3f} "
              f"| {b[0][0]:.2f} / {b[1][0]:.2f} | {b[0][1]:+.2f} / {b[1][1]:+.2f} "
              f"| {o[0] / total:.2f} / {o[i90] / total:.2f} |")
    if args.disparity:
        print_disparity_table(args.study_dir, study)


if __name__ == "__main__":
    main()
