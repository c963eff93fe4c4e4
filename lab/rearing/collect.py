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
0 deg = vertical-stripe bin and in the 90 deg bin). Test-only members (induced aniseikonia)
are listed with their vergence error.
"""

import argparse
import json
import pathlib
import subprocess


def finished(member):
    summary = member / "summary.json"
    if not summary.exists():
        return None
    s = json.loads(summary.read_text())
    return s if s["iterations_done"] >= s["iterations_total"] else None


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


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("study_dir", type=pathlib.Path)
    parser.add_argument("--aec", default="target/debug/aec")
    args = parser.parse_args()
    study = json.loads((args.study_dir / "study.json").read_text())
    print("| member | vergence deg (first -> last) | landscape depth | binocular coarse / fine "
          "| mean b coarse / fine | left 0 / 90 deg |")
    print("| --- | --- | --- | --- | --- | --- |")
    for m in study["members"]:
        member = args.study_dir / m["condition"] / f"seed-{m['seed']}"
        kind = m["kind"] if isinstance(m["kind"], str) else next(iter(m["kind"]))
        if kind == "evaluate":
            record = member / "evaluation.json"
            if record.exists():
                v = json.loads(record.read_text())["summary"]["vergence"]["median"]
                print(f"| {m['condition']}/seed-{m['seed']} (test only) | {v:.3f} | | | | |")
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
        print(f"| {m['condition']}/seed-{m['seed']} | {first:.3f} -> {last:.3f} | {depth:.3f} "
              f"| {b[0][0]:.2f} / {b[1][0]:.2f} | {b[0][1]:+.2f} / {b[1][1]:+.2f} "
              f"| {o[0] / total:.2f} / {o[i90] / total:.2f} |")


if __name__ == "__main__":
    main()
