#!/usr/bin/env python3
"""Speed of the Python binding, in one sitting (docs/PERFORMANCE.md, "From Python").

    OPENBLAS_NUM_THREADS=1 python crates/aec-py/bench/bench.py [--numpy ../shared/bench/mp_numpy.py]

1. The sparse step of both scales (K = 600, n = 256, P = 49 and 225, L = 10, eta = 0.5):
   `aec.SparseCoder.encode_and_learn` from Python, the same step called from Rust
   (`cargo run --release -p aec-sparse --example step_cpu_time -- STEPS both`, run by this
   script before and after), and the NumPy reference `mp_numpy.py` (one BLAS thread). All three
   as thread CPU time per step, median over blocks of 100 steps, as the Rust example measures.
2. Environment steps per second (wall clock): `aec.BinocularEnv` with and without the AEC
   features, and `aec.BinocularVectorEnv` with 2 and 4 worlds (Rust threads).
"""

import argparse
import importlib.util
import os
import pathlib
import re
import subprocess
import time

import numpy as np

import aec

REPO = pathlib.Path(__file__).resolve().parents[3]
BLOCK = 100


def blocks_median(step, steps):
    """Median and minimum thread CPU time (us) per call of `step`, over blocks of BLOCK calls."""
    per_step = []
    for b in range(max(steps // BLOCK, 1)):
        t0 = time.thread_time_ns()
        for i in range(BLOCK):
            step(b * BLOCK + i)
        per_step.append((time.thread_time_ns() - t0) / BLOCK / 1e3)
    return float(np.median(per_step)), float(np.min(per_step))


def rust_step(steps):
    out = subprocess.run(
        ["cargo", "run", "--release", "-q", "-p", "aec-sparse", "--example", "step_cpu_time", "--", str(steps), "both"],
        cwd=REPO, check=True, capture_output=True, text=True,
    ).stdout
    median, minimum = re.search(r"median\s+([\d.]+) us\s+min\s+([\d.]+) us", out).groups()
    return float(median), float(minimum)


def patches(rng, p):
    x = rng.standard_normal((256, p)).astype(np.float32)
    x -= x.mean(axis=0)
    return x / np.linalg.norm(x, axis=0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--numpy", default=str(REPO.parent / "shared" / "bench" / "mp_numpy.py"))
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--env-steps", type=int, default=400)
    args = parser.parse_args()
    rng = np.random.default_rng(1600)
    xc = [patches(rng, 49) for _ in range(8)]
    xf = [patches(rng, 225) for _ in range(8)]

    rows = []
    rust_before = rust_step(args.steps)
    rows.append(("Rust, `step_cpu_time` (before)", rust_before))
    for layout, convert in (("C order", np.ascontiguousarray), ("Fortran order", np.asfortranarray)):
        coarse = aec.SparseCoder(init="white_noise", seed=1)
        fine = aec.SparseCoder(init="white_noise", seed=2)
        bc, bf = [convert(x) for x in xc], [convert(x) for x in xf]

        def step(i):
            coarse.encode_and_learn(bc[i % 8])
            fine.encode_and_learn(bf[i % 8])

        step(0)
        rows.append((f"Python `aec.SparseCoder`, input in {layout}", blocks_median(step, args.steps)))
    rust_after = rust_step(args.steps)
    rows.append(("Rust, `step_cpu_time` (after)", rust_after))
    if os.path.exists(args.numpy):
        spec = importlib.util.spec_from_file_location("mp_numpy", args.numpy)
        mp = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mp)
        dicts = [mp.random_dictionary(np.random.default_rng(s), 256, 600) for s in (1, 2)]
        rows.append(
            ("NumPy reference `mp_numpy.full_step` (separate)",
             blocks_median(lambda i: mp.full_step(dicts, [xc[i % 8], xf[i % 8]], "separate"), max(args.steps // 4, BLOCK)))
        )
    rust = min(rust_before[0], rust_after[0])
    print("| sparse step, both scales | median (us) | min (us) | vs Rust (median) |")
    print("| --- | ---: | ---: | ---: |")
    for name, (median, minimum) in rows:
        print(f"| {name} | {median:.0f} | {minimum:.0f} | {median / rust:.2f}x |")

    print()
    print("| environment | steps/s (wall) | world-steps/s |")
    print("| --- | ---: | ---: |")
    cases = [
        ("`BinocularEnv` (views only)", lambda: aec.BinocularEnv(), 1),
        ("`BinocularEnv(features=True)`", lambda: aec.BinocularEnv(features=True), 1),
        ("`BinocularVectorEnv(num_envs=2)`", lambda: aec.BinocularVectorEnv(num_envs=2), 2),
        ("`BinocularVectorEnv(num_envs=4)`", lambda: aec.BinocularVectorEnv(num_envs=4), 4),
    ]
    for name, make, n in cases:
        env = make()
        env.reset(seed=1)
        action_rng = np.random.default_rng(0)
        actions = [env.action_space.sample() for _ in range(32)]
        for i in range(20):
            env.step(actions[i % 32])
        t0 = time.perf_counter()
        for i in range(args.env_steps):
            out = env.step(actions[int(action_rng.integers(32))])
            if n == 1 and out[3]:
                env.reset()
        rate = args.env_steps / (time.perf_counter() - t0)
        print(f"| {name} | {rate:.0f} | {rate * n:.0f} |")


if __name__ == "__main__":
    main()
