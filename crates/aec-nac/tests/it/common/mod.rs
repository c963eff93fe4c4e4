//! Toy environments and a naive reference learner shared by the integration tests.
#![allow(dead_code)] // each test binary uses a different part of this module

use std::collections::VecDeque;

use rand::{Rng, RngExt};

/// One-hot vector of length `n` with a one at `i`.
pub fn one_hot(n: usize, i: usize) -> Vec<f32> {
    let mut v = vec![0.0; n];
    v[i] = 1.0;
    v
}

/// A contextual bandit: `n_states` one-hot contexts drawn uniformly, `n_actions` actions, one best
/// action per state paying about 1, the others paying less (fixed per state and action), plus
/// uniform noise of +-0.1. Rewards are delivered `delay` calls after the decision (`delay >= 1`).
pub struct Bandit {
    pub n_states: usize,
    pub n_actions: usize,
    pub best: Vec<usize>,
    pub mean_reward: Vec<f64>,
    state: usize,
    pending: VecDeque<f64>,
    delay: usize,
}

impl Bandit {
    pub fn new<R: Rng>(n_states: usize, n_actions: usize, delay: usize, rng: &mut R) -> Self {
        assert!(delay >= 1);
        let mut best = Vec::with_capacity(n_states);
        let mut mean_reward = Vec::with_capacity(n_states * n_actions);
        for _ in 0..n_states {
            let b = rng.random_range(0..n_actions);
            best.push(b);
            for a in 0..n_actions {
                mean_reward.push(if a == b {
                    1.0
                } else {
                    rng.random_range(0.0..0.6)
                });
            }
        }
        Self {
            n_states,
            n_actions,
            best,
            mean_reward,
            state: rng.random_range(0..n_states),
            pending: std::iter::repeat_n(0.0, delay - 1).collect(),
            delay,
        }
    }

    pub fn features(&self) -> Vec<f32> {
        one_hot(self.n_states, self.state)
    }

    /// Applies the decision for the current state and moves to the next state; returns the reward
    /// that comes with the next state (the reward of the decision `delay` calls back).
    pub fn play<R: Rng>(&mut self, action: usize, rng: &mut R) -> f64 {
        let r =
            self.mean_reward[self.state * self.n_actions + action] + rng.random_range(-0.1..0.1);
        self.pending.push_back(r);
        self.state = rng.random_range(0..self.n_states);
        self.pending.pop_front().unwrap_or(0.0)
    }
}

/// Action steps of the delayed control task.
pub const STEPS: [i32; 7] = [-4, -2, -1, 0, 1, 2, 4];
/// Largest error of the delayed control task.
pub const MAX_ERROR: i32 = 20;

/// A 1-D error shaped like the vergence problem: the action adds one of [`STEPS`] to the error,
/// and the sensor (state and reward) reports the error of the previous iteration, so an action
/// chosen at `t` shows in the state and reward of `t + 2` only. State: one-hot of the observed
/// error; reward: minus its magnitude, scaled to `[-1, 0]` (AEC's rewards are of order 1 too).
#[derive(Clone)]
pub struct DelayedError {
    observed: i32,
    current: i32,
}

impl DelayedError {
    pub fn new(start: i32) -> Self {
        Self {
            observed: start,
            current: start,
        }
    }

    pub fn features(&self) -> Vec<f32> {
        one_hot(
            (2 * MAX_ERROR + 1) as usize,
            (self.observed + MAX_ERROR) as usize,
        )
    }

    pub fn reward(&self) -> f64 {
        -f64::from(self.observed.abs()) / f64::from(MAX_ERROR)
    }

    pub fn error(&self) -> i32 {
        self.current
    }

    pub fn apply(&mut self, action: usize) {
        self.observed = self.current;
        self.current = (self.current + STEPS[action]).clamp(-MAX_ERROR, MAX_ERROR);
    }
}

/// A naive f64 implementation of the documented semantics: decisions in a queue, `zeta`
/// materialised, eqs. 8-14 written out. Actions are given (taken from the learner under test).
pub struct Reference {
    pub gamma: f64,
    pub xi: f64,
    pub alpha: f64,
    pub beta: f64,
    pub eta: f64,
    /// Actor weight decay `lambda`: `theta <- (1 - eta lambda) theta + eta w`.
    pub decay: f64,
    pub temperature: f64,
    pub delay: usize,
    /// Per-actor delays (empty: every actor uses `delay`).
    pub actor_delays: Vec<usize>,
    pub n: usize,
    pub actions_per_actor: Vec<usize>,
    pub critic: Vec<f64>,
    pub theta: Vec<Vec<f64>>,
    pub w: Vec<Vec<f64>>,
    pub j: f64,
    pub history: VecDeque<Decision>,
    pub last_delta: Option<f64>,
    /// Decisions credited so far.
    pub updates: usize,
}

pub struct Decision {
    pub s: Vec<f64>,
    pub actions: Vec<usize>,
    pub value: f64,
    pub pi: Vec<Vec<f64>>,
}

/// Softmax policy of eq. 11 in f64: `theta` row-major (`n_actions` x `n`).
pub fn softmax_policy(theta: &[f64], s: &[f64], temperature: f64) -> Vec<f64> {
    let n = s.len();
    let z: Vec<f64> = theta
        .chunks(n)
        .map(|row| row.iter().zip(s).map(|(a, b)| a * b).sum::<f64>() / temperature)
        .collect();
    let max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = z.iter().map(|v| (v - max).exp()).collect();
    let sum: f64 = e.iter().sum();
    e.into_iter().map(|v| v / sum).collect()
}

impl Reference {
    /// `Learner::step`: credits the oldest decision once `max(d, 1)` are pending.
    pub fn step(&mut self, s: &[f32], r: f64, actions: &[usize]) {
        self.step_with(s, r, actions, false);
    }

    /// `step_ending_episode`: credits every pending decision, oldest first, with `r` and no
    /// successor value, then starts a new episode with this decision.
    pub fn step_ending_episode(&mut self, s: &[f32], r: f64, actions: &[usize]) {
        self.step_with(s, r, actions, true);
    }

    fn step_with(&mut self, s: &[f32], r: f64, actions: &[usize], ends_episode: bool) {
        let s: Vec<f64> = s.iter().map(|&v| f64::from(v)).collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let value_now = dot(&self.critic, &s);
        self.j = (1.0 - self.xi) * self.j + self.xi * r;
        self.last_delta = None;
        // Indices into the history (oldest first) that a component with delay `d` credits now.
        let len = self.history.len();
        let credited = |d: usize| -> Vec<usize> {
            let d = d.max(1);
            if ends_episode {
                (len - len.min(d)..len).collect()
            } else if len >= d {
                vec![len - d]
            } else {
                Vec::new()
            }
        };
        let delta_of = |old: &Decision, d: usize, j: f64, gamma: f64| {
            let next = if d == 0 { old.value } else { value_now };
            r - j + gamma * next - old.value
        };
        for i in credited(self.delay) {
            let old = &self.history[i];
            let delta = delta_of(old, self.delay, self.j, self.gamma);
            self.last_delta = Some(delta);
            self.updates += 1;
            for (c, x) in self.critic.iter_mut().zip(&old.s) {
                *c += self.alpha * delta * x;
            }
        }
        for k in 0..self.actions_per_actor.len() {
            let d = self.actor_delays.get(k).copied().unwrap_or(self.delay);
            for i in credited(d) {
                let old = &self.history[i];
                let delta = delta_of(old, d, self.j, self.gamma);
                let na = self.actions_per_actor[k];
                let mut zeta = vec![0.0; na * self.n];
                for a in 0..na {
                    let onehot = if a == old.actions[k] { 1.0 } else { 0.0 };
                    for i in 0..self.n {
                        zeta[a * self.n + i] =
                            (onehot - old.pi[k][a]) * old.s[i] / self.temperature;
                    }
                }
                let zeta_w = dot(&zeta, &self.w[k]);
                for (wi, zi) in self.w[k].iter_mut().zip(&zeta) {
                    *wi += self.beta * (delta * zi - zi * zeta_w);
                }
                for (ti, wi) in self.theta[k].iter_mut().zip(&self.w[k]) {
                    *ti = (1.0 - self.eta * self.decay) * *ti + self.eta * wi;
                }
            }
        }
        if ends_episode {
            self.history.clear();
        }
        let slots = self
            .actor_delays
            .iter()
            .fold(self.delay, |a, &b| a.max(b))
            .max(1);
        if self.history.len() == slots {
            self.history.pop_front();
        }
        let pi = self
            .theta
            .iter()
            .map(|t| softmax_policy(t, &s, self.temperature))
            .collect();
        self.history.push_back(Decision {
            s,
            actions: actions.to_vec(),
            value: value_now,
            pi,
        });
    }
}
