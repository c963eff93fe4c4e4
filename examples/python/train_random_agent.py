#!/usr/bin/env python3
"""A random policy in the binocular world: what the eyes see, the reward and the errors.

    pip install ./crates/aec-py matplotlib
    python examples/python/train_random_agent.py [--steps 120] [--out random_agent.png]

Runs `aec.BinocularEnv` (the paper's world and reward, procedural textures) for a few intervals
with uniformly random vergence, pan and tilt actions, and plots the two views at the start and
at the end of the first interval (with their whitened versions) and the AEC reward (minus the
coders' reconstruction error) over the steps; then, with the stimulus held at 1.5 m and the
eyes set to fixate other distances (`reset(options=...)`), the reward against the vergence
error: highest at zero error, the signal the AEC agent learns from.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import aec


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="random_agent.png")
    args = parser.parse_args()

    env = aec.BinocularEnv(whitened=False, render_mode="rgb_array")
    white = aec.BinocularEnv(whitened=True)
    obs, info = env.reset(seed=args.seed)
    white_obs, _ = white.reset(seed=args.seed)
    frames = [(obs["left"], obs["right"], white_obs["left"], white_obs["right"], info)]
    rewards = []
    rng = np.random.default_rng(args.seed)
    for step in range(args.steps):
        action = rng.integers(0, env.action_space.nvec)
        obs, reward, terminated, truncated, info = env.step(action)
        white_obs, *_ = white.step(action)
        rewards.append(reward)
        if step == env.interval - 2:
            frames.append((obs["left"], obs["right"], white_obs["left"], white_obs["right"], info))
        if truncated:
            obs, info = env.reset()
            white.reset()

    fig = plt.figure(figsize=(12, 8), constrained_layout=True)
    grid = fig.add_gridspec(3, 4)
    for row, (left, right, wl, wr, inf) in enumerate(frames[:2]):
        title = f"vergence error {inf['vergence_error']:+.2f} deg"
        for col, (image, name, cmap) in enumerate(
            [(left, "left", "gray"), (right, "right", "gray"), (wl, "left whitened", "RdBu_r"), (wr, "right whitened", "RdBu_r")]
        ):
            ax = fig.add_subplot(grid[row, col])
            limit = np.abs(image).max() if cmap != "gray" else None
            ax.imshow(image, cmap=cmap, vmin=-limit if limit else 0, vmax=limit if limit else 1)
            ax.set_title(f"{name} (step {inf['step']}): {title}" if col == 0 else name, fontsize=9)
            ax.axis("off")
    ax = fig.add_subplot(grid[2, :2])
    ax.plot(rewards, lw=1)
    ax.set_xlabel("step")
    ax.set_ylabel("AEC reward (-E)")
    ax.set_title("reward of a random policy (intervals of 40 steps)")
    ax2 = fig.add_subplot(grid[2, 2:])
    sweep = []
    for texture in range(3):
        for fixation in np.geomspace(0.6, 4.0, 25):
            options = dict(texture=texture, stimulus_distance=1.5, fixation_distance=fixation,
                           azimuth_velocity=0.0, elevation_velocity=0.0, depth_velocity=0.0)
            _, info = white.reset(options=options)
            sweep.append((texture, info["vergence_error"], info["aec_reward"]))
    sweep = np.array(sweep)
    for texture in range(3):
        rows = sweep[sweep[:, 0] == texture]
        ax2.plot(rows[:, 1], rows[:, 2], marker="o", ms=3, label=f"texture {texture}")
    ax2.axvline(0.0, color="k", lw=0.5)
    ax2.set_xlabel("vergence error (deg)")
    ax2.set_ylabel("AEC reward of the first frame")
    ax2.set_title("stimulus at 1.5 m, eyes fixating 0.6-4 m")
    ax2.legend(fontsize=8)
    fig.savefig(args.out, dpi=110)
    peaks = [sweep[sweep[:, 0] == t][np.argmax(sweep[sweep[:, 0] == t][:, 2]), 1] for t in range(3)]
    print(f"wrote {args.out}; the sweep's reward peaks at vergence errors "
          + ", ".join(f"{p:+.2f}" for p in peaks) + " deg (textures 0, 1, 2)")

if __name__ == "__main__":
    main()
