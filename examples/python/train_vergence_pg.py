#!/usr/bin/env python3
"""A tiny policy-gradient agent, written in NumPy, learns to verge on the AEC reward alone.

    pip install ./crates/aec-py matplotlib
    python examples/python/train_vergence_pg.py [--steps 20000] [--out vergence_pg.png]

The world is `configs/vergence_only.toml` (static stimulus, only the vergence joint) with its
intervals of 40 steps, as when this script was measured (the preset now has 10): the agent
sees the AEC features (per atom the mean squared coefficient of the two sparse coders, which
learn as it acts) and gets the paper's reward, minus the reconstruction error. It never sees
the vergence error. The learner is a linear softmax actor-critic with an average-reward TD error
(the shape of section 2.5, without the natural gradient), about 30 lines below. The script
tests the greedy policy before and after training (median |vergence error| at the end of 40
intervals of 10 steps from random fixations) and plots the training trace and the learned
policy (the action chosen against the vergence error).

Seen with the defaults (seed 1, 20 000 steps, 90 s on a loaded 2-core machine): the training
error falls from 2 deg to about 0.5 deg and the greedy test from 1.19 to 0.52 deg, so the
reward carries the vergence signal. But the policy is right only for negative errors (eyes
verged behind the stimulus); for positive ones it keeps converging until the joint limit resets
the gaze to a new random fixation: the "lottery" our Rust agent also found (docs/agent.md,
`agent.vergence_mask`). With `--mask` (only changes that stay within the joint range, as the
Rust agent's vergence mask) no lottery is left: it learns more slowly (training error 6 -> 1.6
deg in 20 000 steps, still falling; greedy test 0.66 deg) and the other half of the policy
(diverge when verged too near; it keeps still when verged too far). Neither is the paper's
diagonal (Figure 6): this learner is deliberately tiny; `aec.NaturalActorCritic` is the paper's.
"""

import argparse
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import aec

PRESET = pathlib.Path(__file__).resolve().parents[2] / "configs" / "vergence_only.toml"


class ActorCritic:
    """Softmax policy pi(a|s) = softmax(theta s), critic V(s) = w s, on standardised features."""

    def __init__(self, n_features, n_actions, rng, critic_rate=0.2, actor_rate=0.05, discount=0.3):
        self.theta = np.zeros((n_actions, n_features))
        self.w = np.zeros(n_features)
        self.mean = np.zeros(n_features)
        self.var = np.ones(n_features)
        self.avg_reward = None
        self.reward_var = None
        self.rng = rng
        self.alpha, self.beta, self.gamma = critic_rate / n_features, actor_rate / n_features, discount

    def state(self, features, learn):
        if learn:
            self.mean += 0.01 * (features - self.mean)
            self.var += 0.01 * ((features - self.mean) ** 2 - self.var)
        return (features - self.mean) / np.sqrt(self.var + 1e-12)

    def policy(self, s, allowed=None):
        z = self.theta @ s
        p = np.exp(z - z.max())
        if allowed is not None and allowed.any():
            p = np.where(allowed, p, 0.0)
        return p / p.sum()

    def act(self, s, greedy=False, allowed=None):
        p = self.policy(s, allowed)
        return int(np.argmax(p)) if greedy else int(self.rng.choice(len(p), p=p))

    def learn(self, s, a, reward, s_next, allowed=None):
        if self.avg_reward is None:
            self.avg_reward, self.reward_var = reward, 1e-4
        # The reward in units of its own spread: the coding error differs by a few percent
        # between fixating and not, and a texture change moves it more.
        self.reward_var += 0.001 * ((reward - self.avg_reward) ** 2 - self.reward_var)
        r = (reward - self.avg_reward) / np.sqrt(self.reward_var)
        delta = r + self.gamma * (self.w @ s_next) - self.w @ s
        self.avg_reward += 0.01 * (reward - self.avg_reward)
        self.w += self.alpha * delta * s
        grad = -self.policy(s, allowed)
        grad[a] += 1.0
        self.theta += self.beta * delta * np.outer(grad, s)


def test(env, agent, rng, intervals=40, steps=10):
    """Median |vergence error| after `steps` greedy steps from random fixations."""
    finals = []
    for _ in range(intervals):
        obs, info = env.reset(options={"fixation_distance": float(rng.uniform(0.3, 3.0))})
        for _ in range(steps):
            s = agent.state(obs["features"].astype(np.float64), learn=False)
            obs, _, _, _, info = env.step(np.array([agent.act(s, greedy=True)]))
        finals.append(abs(info["vergence_error"]))
    return float(np.median(finals))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="vergence_pg.png")
    parser.add_argument("--mask", action="store_true",
                        help="choose only vergence changes that stay within the joint range (the Rust agent's agent.vergence_mask)")
    args = parser.parse_args()

    env = aec.BinocularEnv(config=PRESET, overrides={"training.interval": 40}, features=True)
    values = env.action_values[0]
    rng = np.random.default_rng(args.seed)
    agent = ActorCritic(env.observation_space["features"].shape[0], len(values), rng)
    obs, info = env.reset(seed=args.seed)
    before = test(env, agent, np.random.default_rng(100))
    obs, info = env.reset(seed=args.seed)
    s = agent.state(obs["features"].astype(np.float64), learn=True)
    trace, started = [], time.time()

    def allowed(info):
        low, high = info["vergence_headroom"]
        return (values >= low) & (values <= high) if args.mask else None

    for step in range(args.steps):
        mask = allowed(info)
        a = agent.act(s, allowed=mask)
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        s_next = agent.state(obs["features"].astype(np.float64), learn=True)
        agent.learn(s, a, reward, s_next, mask)
        trace.append(abs(info["vergence_error"]))
        s = s_next
        if truncated:
            obs, info = env.reset()
            s = agent.state(obs["features"].astype(np.float64), learn=True)
        if (step + 1) % 2000 == 0:
            recent = np.median(trace[-2000:])
            print(f"step {step + 1}: median |vergence error| of the last 2000 steps {recent:.3f} deg "
                  f"({time.time() - started:.0f} s)", flush=True)
    after = test(env, agent, np.random.default_rng(100))
    print(f"greedy test, median |vergence error| after 10 steps: before {before:.3f} deg, after {after:.3f} deg")

    # The policy: greedy action against the vergence error, stimulus at 1.5 m.
    probe = []
    for fixation in np.geomspace(0.4, 3.0, 41):
        obs, info = env.reset(options={"stimulus_distance": 1.5, "fixation_distance": float(fixation)})
        obs, _, _, _, info = env.step(np.array([int(np.argmin(np.abs(values)))]))
        s = agent.state(obs["features"].astype(np.float64), learn=False)
        probe.append((info["vergence_error"], values[agent.act(s, greedy=True)]))
    probe = np.array(probe)
    outside = np.abs(probe[:, 0]) > 0.25
    right_sign = np.mean(np.sign(probe[outside, 1]) == -np.sign(probe[outside, 0]))
    print(f"policy probe: {right_sign:.0%} of the greedy actions at |error| > 0.25 deg turn the eyes towards the stimulus")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    window = 1000
    starts = np.arange(0, len(trace) - window + 1, window // 4)
    medians = [np.median(trace[i:i + window]) for i in starts]
    ax1.plot(starts + window, medians)
    ax1.set_yscale("log")
    ax1.set_xlabel("training step")
    ax1.set_ylabel(f"|vergence error| (deg), median of {window} steps")
    ax1.set_title(f"training; greedy test median {before:.2f} -> {after:.2f} deg")
    ax2.plot(probe[:, 0], probe[:, 1], "o", ms=4, label="greedy action")
    ax2.plot(probe[:, 0], np.clip(-probe[:, 0], values.min(), values.max()), "k--", lw=0.8, label="ideal: -error")
    ax2.set_xlabel("vergence error (deg)")
    ax2.set_ylabel("vergence change (deg)")
    ax2.set_title(f"learned policy, stimulus at 1.5 m ({right_sign:.0%} right sign)")
    ax2.legend()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
