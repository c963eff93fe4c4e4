//! Natural actor-critic with advantage parameters (Bhatnagar et al. 2009; Lelais et al. 2019,
//! section 2.5) for any linear feature vector.
//!
//! # The big picture
//!
//! A [`NaturalActorCritic`] holds one linear **critic** that learns the value of a feature vector
//! `s`, and any number of **actors**, each a softmax policy with linear logits over its own set of
//! actions. In AEC the features are the sparse coders' state vector (2 x 600 values), the reward is
//! minus the reconstruction error, and three actors (pan, tilt, vergence) choose among 13 actions
//! each; but nothing here knows about eyes: actions are plain indices into action sets held by the
//! caller, and any feature vector of fixed length works. The crate depends on no other `aec-*`
//! crate.
//!
//! The caller drives the learner once per iteration with [`NaturalActorCritic::step`] (learn from
//! the reward, then choose actions), tests it with [`NaturalActorCritic::act`] (choose only), and
//! calls [`NaturalActorCritic::begin_episode`] at every reset. The small traits [`Policy`] and
//! [`Learner`] let other code swap in another policy, such as the [`UniformRandomPolicy`] control.
//!
//! # The equations (numbers as in the paper)
//!
//! With `t` the iteration, `s_t` the features, `r_t` the reward that came with them, `d` the
//! [update delay](NacParams::update_delay) (the paper: 2) and the paper's default values:
//!
//! | eq. | update | parameter (default) |
//! |---|---|---|
//! | 9 | `J_t = (1 - xi) J_{t-1} + xi r_t` | [`avg_reward_rate`](NacParams::avg_reward_rate) `xi` (0.01) |
//! | 8 | `delta_t = r_t - J_t + gamma V_t(s_t) - V_{t-d}(s_{t-d})`, `V_t(s) = <theta_V, s>` | [`discount`](NacParams::discount) `gamma` (0.3) |
//! | 10 | `theta_V += alpha delta_t s_{t-d}` | [`critic_rate`](NacParams::critic_rate) `alpha` (0.4) |
//! | 11 | `pi_a = exp(z_a / T) / sum_n exp(z_n / T)`, `z_a = <theta_a, s>` | [`temperature`](NacParams::temperature) `T` (1) |
//! | 12 | `zeta_t = grad log pi(a_{t-d} \| s_{t-d}) = (onehot(a_{t-d}) - pi_{t-d}) (x) s_{t-d} / T` | |
//! | 13 | `w_t = w_{t-1} + beta (delta_t zeta_t - zeta_t (zeta_t^T w_{t-1}))` | [`natural_rate`](NacParams::natural_rate) `beta` (0.16) |
//! | 14 | `theta_A += eta w_t` | [`actor_rate`](NacParams::actor_rate) `eta` (0.4) |
//!
//! Every actor has its own `theta_A`, `w` and `zeta`; all share the critic's `delta`. The
//! advantage parameters `w` are a running least-squares fit of `delta` on `zeta` (eq. 13), which
//! makes `w` an estimate of the natural policy gradient without storing a Fisher matrix; the actor
//! follows it (eq. 14). `zeta` is never formed: because it is an outer product,
//! `zeta^T w = sum_a c_a <w_a, s>` with `c = (onehot(a) - pi) / T`, and eqs. 13 and 14 are one
//! fused pass over each action's row.
//!
//! # Timing: what one [`step`](NaturalActorCritic::step) does
//!
//! Call `t` receives `s_t` and `r_t`. It computes `V_t(s_t)` with the current critic, updates `J`
//! (eq. 9, on every call), and then, if the decision `(s_{t-d}, a_{t-d})` of call `t - d` is
//! remembered, updates critic and actors with eqs. 8, 10, 12-14. `V_{t-d}(s_{t-d})` in eq. 8 is the
//! value computed *when `s_{t-d}` was seen* (stored, not recomputed with the newer critic), and
//! `pi_{t-d}` in eq. 12 are the probabilities the action was drawn from (stored too). Then it
//! chooses `a_t` **with the weights just updated** and remembers `(s_t, a_t, V_t(s_t), pi_t)` in a
//! ring of `max(d, 1)` slots, in place of the decision it has just credited. This is the paper's
//! "learn, then act" order (and the order of the lab's published code).
//!
//! What `d` means, read as "the reward and state of call `t` are credited to the decision of call
//! `t - d`":
//! - `d = 2` (the paper): in AEC an action shows fully in the state only two iterations later,
//!   because `s_t` encodes the frames of `t` and `t - 1`.
//! - `d = 1`: the usual one-step actor-critic (`r_t` and `s_t` follow from `a_{t-1}`).
//! - `d = 0`: **immediate reward** (contextual bandits, or any task where a decision's whole
//!   consequence is its own reward). The reward of the decision at `s_t` depends on `a_t`, so it
//!   can only reach the learner with the *next* call: call `t + 1` credits the decision of call `t`,
//!   and both value terms of eq. 8 are taken at that decision's state, exactly as eq. 8 reads with
//!   `d = 0`: `delta = r - J + gamma V(s_t) - V(s_t)`. The features of call `t + 1` do not enter
//!   the update; they are only the next context. The critic then converges to
//!   `(E[r | s] - J) / (1 - gamma)` and `delta` to the advantage `r - E[r | s]`.
//!
//! # Resets
//!
//! [`begin_episode`](NaturalActorCritic::begin_episode) empties the history: the next `max(d, 1)`
//! calls make no update (they still update `J` and still choose and remember actions), so no update
//! credits a decision across a reset. The AEC agent calls it at every interval start.
//! [`step_ending_episode`](NaturalActorCritic::step_ending_episode) is a step that first credits
//! every decision still waiting for credit with this call's reward and state, then starts a new
//! episode: the AEC agent's first frame after a gaze reset, which the resetting decision caused.
//!
//! # Per-actor delays
//!
//! [`with_actor_delays`](NaturalActorCritic::with_actor_delays) gives each actor its own delay
//! `d_k` (eqs. 12-14 with `s_{t-d_k}`, `a_{t-d_k}` and `delta_k = r_t - J + gamma V(s_t) -
//! V(s_{t-d_k})`); the critic keeps `update_delay`.
//!
//! # Precision, determinism, checkpoints
//!
//! Weights, advantage parameters, features, values and probabilities are `f32` (they are the bulk
//! of the work and of a checkpoint); the reward, `J` and the arithmetic of `delta` are `f64`
//! (rewards are sums of errors of order 1 and `J` is a long low-pass, where `f32` rounding would
//! accumulate). The inner loops use a fixed summation order and no fused multiply-add, so a
//! seeded run gives the same bits on every machine (with or without AVX2). The learner owns no random number generator:
//! every call that needs randomness takes the caller's `rng` (one `f32` per actor for
//! [`ActionMode::Sample`], one index per actor for [`ActionMode::Uniform`], none for
//! [`ActionMode::Greedy`]; construction draws the initial weights). The whole learning state is
//! `Serialize`/`Deserialize`; checkpoint the generator with it and a resumed run is bit-identical to
//! an uninterrupted one. Deserialising checks that the parts fit together
//! ([`NacError::InconsistentState`] otherwise). Text formats must round-trip floats exactly
//! (serde_json: enable its `float_roundtrip` feature).
//!
//! The design decisions are written down in `docs/learner.md`.
//!
//! Weight initialisation is not given by the paper: [`WeightInit::DEFAULT`] is uniform on
//! `[-0.01, 0.01)` for critic and actors; the advantage parameters start at zero and `J` at
//! [`initial_avg_reward`](NacParams::initial_avg_reward) (0).
//!
//! # Cost
//!
//! A step allocates nothing and reads each actor weight and advantage parameter twice (once for
//! `zeta^T w`, once for the fused update and the next logits): about 4 multiply-adds per weight.
//! On x86-64 the two reductions run at AVX2 width when the CPU has AVX2 and FMA (the level that
//! aec-simd detects once per process; the dot product a pulp kernel, the fused row hand-written;
//! same bits as the portable code). Softmax probabilities below `1e-20` are set to exactly zero: no
//! `f32` draw could pick such an action, and a near-deterministic policy would otherwise fill the
//! update with slow subnormal numbers. For 3 actors x 13 actions x 1200 features a step takes
//! about 16 us of CPU time (budget 50 us); see `docs/PERFORMANCE.md` and `benches/step.rs`.
//!
//! # Example: a user-defined toy environment
//!
//! A contextual bandit: the context is one of four states (one-hot features), one actor chooses
//! among three actions and is paid 1 for the right one (`state % 3`), 0 otherwise. The reward of a
//! decision comes with the next context, so this is `d = 1` (`d = 0` would do too).
//!
//! ```
//! use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
//! use rand::{RngExt, SeedableRng};
//! use rand_chacha::ChaCha8Rng;
//!
//! struct Bandit { state: usize }
//! impl Bandit {
//!     fn features(&self) -> [f32; 4] {
//!         let mut s = [0.0; 4];
//!         s[self.state] = 1.0;
//!         s
//!     }
//!     /// Pays for `action` in the current state, then draws the next state.
//!     fn play(&mut self, action: usize, rng: &mut ChaCha8Rng) -> f64 {
//!         let reward = if action == self.state % 3 { 1.0 } else { 0.0 };
//!         self.state = rng.random_range(0..4);
//!         reward
//!     }
//! }
//!
//! let mut rng = ChaCha8Rng::seed_from_u64(7);
//! // The paper's rates are tuned for AEC's state vector (1200 small values); for unit one-hot
//! // features, ten times smaller actor and natural-gradient rates keep the softmax from
//! // committing to an action before the alternatives have been tried.
//! let params = NacParams::default()
//!     .update_delay(1)
//!     .actor_rate(0.04)
//!     .natural_rate(0.016)
//!     .check()?;
//! let mut nac = NaturalActorCritic::new(params, 4, &[3], &mut rng)?;
//! let mut env = Bandit { state: 0 };
//! let mut reward = 0.0;
//! for _ in 0..2000 {
//!     let action = nac.step(&env.features(), reward, ActionMode::Sample, &mut rng)?[0];
//!     reward = env.play(action, &mut rng);
//! }
//! for state in 0..4 {
//!     let env = Bandit { state };
//!     assert_eq!(nac.act(&env.features(), ActionMode::Greedy, &mut rng)?[0], state % 3);
//! }
//! # Ok::<(), aec_nac::NacError>(())
//! ```
#![warn(missing_docs)]

mod algorithm;
mod error;
mod hyperparams;
mod kernels;
mod policy;

pub use algorithm::NaturalActorCritic;
pub use error::{NacError, NacParamsError, Result};
pub use hyperparams::{MAX_UPDATE_DELAY, NacParams, NacValidParams, WeightInit};
pub use policy::{ActionMode, Learner, Policy, UniformRandomPolicy};
