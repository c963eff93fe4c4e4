//! The learner: [`NaturalActorCritic`], one linear critic and any number of softmax actors.

use rand::{Rng, RngExt};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{NacError, Result};
use crate::hyperparams::{NacValidParams, WeightInit};
use crate::kernels::{advantage_actor_row, argmax, axpy, dot, sample_index, softmax_in_place};
use crate::policy::{ActionMode, Learner, Policy, check_actions, check_features};

/// Natural actor-critic with advantage parameters (Bhatnagar et al. 2009) as in section 2.5 of
/// Lelais et al. (2019): a linear critic with average reward and a delayed TD error
/// (eqs. 8-10), and softmax actors with linear logits (eq. 11) that follow the natural gradient
/// through their advantage parameters (eqs. 12-14). All actors share the critic's TD error.
///
/// The crate docs give the equations and the exact timing of [`step`](Self::step); in short,
/// each call learns from the reward that came with the features (crediting the decision taken
/// `d` calls earlier), then chooses the new actions with the updated weights.
///
/// The whole learning state (weights, advantage parameters, average reward, the decision history
/// and the counters) is `Serialize`/`Deserialize`; deserialising checks that the parts fit
/// together. The random number generator is the caller's: checkpoint it alongside (e.g. a
/// `rand_chacha` generator with its `serde` feature), and a resumed run is bit-identical to an
/// uninterrupted one.
#[derive(Debug, Clone)]
pub struct NaturalActorCritic {
    state: LearnerState,
    /// `offsets[k]..offsets[k + 1]` are actor `k`'s rows in the stacked weight matrices.
    offsets: Vec<usize>,
    scratch: Scratch,
}

/// Everything that a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LearnerState {
    params: NacValidParams,
    n_features: usize,
    actions_per_actor: Vec<usize>,
    /// Critic weights `theta_V` (eq. 10), length `n_features`.
    critic: Vec<f32>,
    /// Actor weights `theta_A` of all actors stacked: row `offsets[k] + a` is the weight vector of
    /// action `a` of actor `k` (eq. 11's `theta_a`), row-major, `n_features` per row.
    actor_weights: Vec<f32>,
    /// Advantage parameters `w` (eq. 13), same layout as `actor_weights`.
    advantage: Vec<f32>,
    /// Average reward `J` (eq. 9).
    avg_reward: f64,
    history: History,
    /// Calls of `step` so far.
    steps: u64,
    /// Calls of `step` that updated the weights.
    updates: u64,
    /// TD error of the last `step`, `None` if it made no update.
    td_error: Option<f32>,
}

/// The last `max(d, 1)` decisions: a ring of slots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct History {
    /// Features `s` of each slot, `n_features` per slot.
    features: Vec<f32>,
    /// Chosen action of each actor, `n_actors` per slot.
    actions: Vec<usize>,
    /// Softmax probabilities `pi` of all actors at the time of the decision, `total_actions` per
    /// slot.
    probabilities: Vec<f32>,
    /// Critic value `V(s)` computed when `s` was seen (before that step's critic update).
    values: Vec<f32>,
    /// Slot of the most recent decision.
    newest: usize,
    /// Number of valid decisions since the last reset (at most the number of slots).
    len: usize,
}

/// Per-call buffers; never carry information from one call to the next.
#[derive(Debug, Clone)]
struct Scratch {
    /// Logits (then probabilities) of all actors, `total_actions`.
    logits: Vec<f32>,
    /// Per-row coefficients of the natural-gradient update, `total_actions`.
    gains: Vec<f32>,
    /// Actions returned by `act`, `n_actors`.
    actions: Vec<usize>,
}

fn slots_for(update_delay: usize) -> usize {
    update_delay.max(1)
}

fn draw_weights<R: Rng + ?Sized>(weights: &mut [f32], init: WeightInit, rng: &mut R) {
    match init {
        WeightInit::Zero => weights.fill(0.0),
        WeightInit::Uniform { half_width } => {
            for w in weights {
                *w = (2.0 * rng.random::<f32>() - 1.0) * half_width;
            }
        }
    }
}

impl NaturalActorCritic {
    /// A learner for feature vectors of length `n_features` with one actor per entry of
    /// `actions_per_actor` (actor `k` chooses among `actions_per_actor[k]` actions).
    ///
    /// The weights are drawn from `rng` as the params say: first the critic's `n_features` values,
    /// then every actor's weights, actor by actor, action by action. Advantage parameters start at
    /// zero, the average reward at `initial_avg_reward`, the history empty.
    ///
    /// # Errors
    /// [`NacError::NoFeatures`], [`NacError::NoActors`], [`NacError::NoActions`].
    pub fn new<R: Rng + ?Sized>(
        params: NacValidParams,
        n_features: usize,
        actions_per_actor: &[usize],
        rng: &mut R,
    ) -> Result<Self> {
        if n_features == 0 {
            return Err(NacError::NoFeatures);
        }
        check_actions(actions_per_actor)?;
        let total: usize = actions_per_actor.iter().sum();
        let slots = slots_for(params.update_delay());
        let mut critic = vec![0.0; n_features];
        draw_weights(&mut critic, params.critic_init(), rng);
        let mut actor_weights = vec![0.0; total * n_features];
        draw_weights(&mut actor_weights, params.actor_init(), rng);
        let state = LearnerState {
            params,
            n_features,
            actions_per_actor: actions_per_actor.to_vec(),
            critic,
            advantage: vec![0.0; total * n_features],
            actor_weights,
            avg_reward: params.initial_avg_reward(),
            history: History {
                features: vec![0.0; slots * n_features],
                actions: vec![0; slots * actions_per_actor.len()],
                probabilities: vec![0.0; slots * total],
                values: vec![0.0; slots],
                newest: slots - 1,
                len: 0,
            },
            steps: 0,
            updates: 0,
            td_error: None,
        };
        Self::from_state(state)
    }

    /// Checks a (deserialised) state and derives the offsets and buffers.
    fn from_state(state: LearnerState) -> Result<Self> {
        let bad = |what| Err(NacError::InconsistentState { what });
        if state.n_features == 0 {
            return Err(NacError::NoFeatures);
        }
        check_actions(&state.actions_per_actor)?;
        let n = state.n_features;
        let n_actors = state.actions_per_actor.len();
        let Some(total) = state
            .actions_per_actor
            .iter()
            .try_fold(0usize, |acc, &k| acc.checked_add(k))
        else {
            return bad("action counts overflow");
        };
        let Some(matrix_len) = total.checked_mul(n) else {
            return bad("weight matrix size overflows");
        };
        if state.critic.len() != n {
            return bad("critic length differs from n_features");
        }
        if state.actor_weights.len() != matrix_len {
            return bad("actor weight length differs from total actions x n_features");
        }
        if state.advantage.len() != matrix_len {
            return bad("advantage parameter length differs from total actions x n_features");
        }
        if !state.avg_reward.is_finite() {
            return bad("average reward is not finite");
        }
        let slots = slots_for(state.params.update_delay());
        let h = &state.history;
        if Some(h.features.len()) != slots.checked_mul(n)
            || Some(h.actions.len()) != slots.checked_mul(n_actors)
            || Some(h.probabilities.len()) != slots.checked_mul(total)
            || h.values.len() != slots
        {
            return bad("history sizes do not match the update delay and the learner's shape");
        }
        if h.newest >= slots || h.len > slots {
            return bad("history position out of range");
        }
        for slot in h.actions.chunks_exact(n_actors) {
            if slot
                .iter()
                .zip(&state.actions_per_actor)
                .any(|(&a, &count)| a >= count)
            {
                return bad("history holds an action index past its actor's action count");
            }
        }
        let mut offsets = Vec::with_capacity(n_actors + 1);
        offsets.push(0);
        for &k in &state.actions_per_actor {
            offsets.push(offsets[offsets.len() - 1] + k);
        }
        Ok(Self {
            scratch: Scratch {
                logits: vec![0.0; total],
                gains: vec![0.0; total],
                actions: vec![0; n_actors],
            },
            offsets,
            state,
        })
    }

    /// One training iteration, allocation-free. `features` is `s_t`, `reward` is `r_t`, the reward
    /// that came with `s_t` (in AEC: minus the reconstruction error of the frame that `s_t`
    /// encodes). In this order:
    ///
    /// 1. check the inputs (on error nothing changes);
    /// 2. `V(s_t) = <theta_V, s_t>` with the critic as it is (eq. 8's `V_t(s_t)`);
    /// 3. `J <- (1 - xi) J + xi r_t` (eq. 9), on every call;
    /// 4. if the history holds the decision `(s_{t-d}, a_{t-d}, V(s_{t-d}), pi_{t-d})` taken after
    ///    the last [`begin_episode`](Self::begin_episode): the TD error
    ///    `delta = r_t - J + gamma V(s_t) - V(s_{t-d})` (eq. 8, with the stored value and the
    ///    updated `J`), the critic update `theta_V += alpha delta s_{t-d}` (eq. 10), and for every
    ///    actor `zeta = (onehot(a_{t-d}) - pi_{t-d}) (x) s_{t-d} / T` (eq. 12, with the
    ///    probabilities stored at decision time), `w += beta (delta zeta - zeta (zeta^T w))`
    ///    (eq. 13) and `theta_A += eta w` (eq. 14);
    /// 5. choose `a_t` from `s_t` with the weights just updated, as `mode` says;
    /// 6. remember `(s_t, a_t, V(s_t), pi_t)` (the `pi_t` of the updated softmax actors, whatever the
    ///    mode) in place of the oldest decision.
    ///
    /// With `d = 0` the credited decision is the previous call's, and both value terms of eq. 8
    /// are its stored value: `delta = r_t - J + (gamma - 1) V(s_{t-1})` (see the crate docs).
    /// Learning from `Greedy` or `Uniform` actions is off-policy (eq. 12 is still the gradient of
    /// the softmax actor's log-probability, but the actions do not follow it); train with `Sample`.
    ///
    /// Returns the chosen action index of each actor.
    ///
    /// # Errors
    /// [`NacError::FeatureLength`], [`NacError::NonFiniteFeature`], [`NacError::NonFiniteReward`].
    pub fn step<R: Rng + ?Sized>(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut R,
    ) -> Result<&[usize]> {
        let st = &mut self.state;
        check_features(features, st.n_features)?;
        if !reward.is_finite() {
            return Err(NacError::NonFiniteReward { value: reward });
        }
        let p = st.params;
        let n = st.n_features;
        let n_actors = st.actions_per_actor.len();
        let total = self.scratch.logits.len();
        let slots = st.history.values.len();
        let inv_temperature = (1.0 / p.temperature()) as f32;

        let value_now = dot(&st.critic, features);
        let xi = p.avg_reward_rate();
        st.avg_reward = (1.0 - xi) * st.avg_reward + xi * reward;

        // The oldest slot: the credited decision when the history is full, and the slot that the
        // new decision overwrites.
        let slot = (st.history.newest + 1) % slots;
        if st.history.len == slots {
            let h = &st.history;
            let value_then = h.values[slot];
            let bootstrap = if p.update_delay() == 0 {
                value_then
            } else {
                value_now
            };
            let delta = (reward - st.avg_reward + p.discount() * f64::from(bootstrap)
                - f64::from(value_then)) as f32;
            st.td_error = Some(delta);
            st.updates += 1;
            let s_old = &h.features[slot * n..(slot + 1) * n];
            axpy(&mut st.critic, p.critic_rate() as f32 * delta, s_old);

            let beta = p.natural_rate() as f32;
            let eta = p.actor_rate() as f32;
            let keep = (1.0 - p.actor_rate() * p.actor_decay()) as f32;
            for k in 0..n_actors {
                let rows = self.offsets[k]..self.offsets[k + 1];
                let chosen = h.actions[slot * n_actors + k];
                let pi_then = &h.probabilities[slot * total + rows.start..slot * total + rows.end];
                // zeta = c (x) s_old with c_a = (onehot(chosen)_a - pi_a) / T, so
                // zeta^T w = sum_a c_a <w_a, s_old>.
                let mut zeta_dot_w = 0.0f32;
                for (a, row) in rows.clone().enumerate() {
                    let onehot = if a == chosen { 1.0 } else { 0.0 };
                    let c = (onehot - pi_then[a]) * inv_temperature;
                    self.scratch.gains[row] = c;
                    zeta_dot_w += c * dot(&st.advantage[row * n..(row + 1) * n], s_old);
                }
                let scale = beta * (delta - zeta_dot_w);
                for row in rows {
                    let range = row * n..(row + 1) * n;
                    self.scratch.logits[row] = advantage_actor_row(
                        &mut st.advantage[range.clone()],
                        &mut st.actor_weights[range],
                        s_old,
                        features,
                        scale * self.scratch.gains[row],
                        eta,
                        keep,
                    );
                }
            }
        } else {
            st.td_error = None;
            for (row, z) in self.scratch.logits.iter_mut().enumerate() {
                *z = dot(&st.actor_weights[row * n..(row + 1) * n], features);
            }
        }

        let h = &mut st.history;
        h.features[slot * n..(slot + 1) * n].copy_from_slice(features);
        h.values[slot] = value_now;
        for k in 0..n_actors {
            let rows = self.offsets[k]..self.offsets[k + 1];
            let logits = &self.scratch.logits[rows.clone()];
            let probabilities =
                &mut h.probabilities[slot * total + rows.start..slot * total + rows.end];
            probabilities.copy_from_slice(logits);
            softmax_in_place(probabilities, inv_temperature);
            h.actions[slot * n_actors + k] = match mode {
                ActionMode::Greedy => argmax(logits),
                ActionMode::Sample => sample_index(probabilities, rng.random::<f32>()),
                ActionMode::Uniform => rng.random_range(0..rows.len()),
            };
        }
        h.newest = slot;
        h.len = (h.len + 1).min(slots);
        st.steps += 1;
        Ok(&h.actions[slot * n_actors..(slot + 1) * n_actors])
    }

    /// Chooses one action per actor for `features` without learning and without touching the
    /// history (testing, policy probes). Allocation-free.
    ///
    /// # Errors
    /// [`NacError::FeatureLength`], [`NacError::NonFiniteFeature`].
    pub fn act<R: Rng + ?Sized>(
        &mut self,
        features: &[f32],
        mode: ActionMode,
        rng: &mut R,
    ) -> Result<&[usize]> {
        let st = &self.state;
        check_features(features, st.n_features)?;
        let n = st.n_features;
        let inv_temperature = (1.0 / st.params.temperature()) as f32;
        for (row, z) in self.scratch.logits.iter_mut().enumerate() {
            *z = dot(&st.actor_weights[row * n..(row + 1) * n], features);
        }
        for (k, action) in self.scratch.actions.iter_mut().enumerate() {
            let logits = &mut self.scratch.logits[self.offsets[k]..self.offsets[k + 1]];
            *action = match mode {
                ActionMode::Greedy => argmax(logits),
                ActionMode::Sample => {
                    softmax_in_place(logits, inv_temperature);
                    sample_index(logits, rng.random::<f32>())
                }
                ActionMode::Uniform => rng.random_range(0..logits.len()),
            };
        }
        Ok(&self.scratch.actions)
    }

    /// Forgets the decision history, so that the next `max(d, 1)` calls of
    /// [`step`](Self::step) make no update: no update ever credits a decision taken before the
    /// reset. Call it at the start of every episode (in AEC: every interval start and gaze reset).
    /// Weights, advantage parameters, the average reward and the counters are kept.
    pub fn begin_episode(&mut self) {
        self.state.history.len = 0;
        self.state.td_error = None;
    }

    /// The softmax probabilities of eq. 11 for `features`, written actor after actor into `out`
    /// (length: the total number of actions; actor `k` occupies
    /// [`actor_rows(k)`](Self::actor_rows)).
    ///
    /// # Errors
    /// [`NacError::FeatureLength`], [`NacError::NonFiniteFeature`], [`NacError::OutputLength`].
    pub fn probabilities(&self, features: &[f32], out: &mut [f32]) -> Result<()> {
        let st = &self.state;
        check_features(features, st.n_features)?;
        if out.len() != self.scratch.logits.len() {
            return Err(NacError::OutputLength {
                expected: self.scratch.logits.len(),
                actual: out.len(),
            });
        }
        let n = st.n_features;
        for (row, z) in out.iter_mut().enumerate() {
            *z = dot(&st.actor_weights[row * n..(row + 1) * n], features);
        }
        let inv_temperature = (1.0 / st.params.temperature()) as f32;
        for k in 0..st.actions_per_actor.len() {
            softmax_in_place(
                &mut out[self.offsets[k]..self.offsets[k + 1]],
                inv_temperature,
            );
        }
        Ok(())
    }

    /// The critic's value `V(s) = <theta_V, s>` of `features`.
    ///
    /// # Errors
    /// [`NacError::FeatureLength`], [`NacError::NonFiniteFeature`].
    pub fn value(&self, features: &[f32]) -> Result<f32> {
        check_features(features, self.state.n_features)?;
        Ok(dot(&self.state.critic, features))
    }

    /// The checked parameters.
    pub fn params(&self) -> NacValidParams {
        self.state.params
    }

    /// Length of the feature vectors.
    pub fn n_features(&self) -> usize {
        self.state.n_features
    }

    /// Number of actions of each actor.
    pub fn actions_per_actor(&self) -> &[usize] {
        &self.state.actions_per_actor
    }

    /// Number of actors.
    pub fn n_actors(&self) -> usize {
        self.state.actions_per_actor.len()
    }

    /// Actor `k`'s rows in the stacked matrices and in the output of
    /// [`probabilities`](Self::probabilities).
    ///
    /// # Errors
    /// [`NacError::NoSuchActor`].
    pub fn actor_rows(&self, actor: usize) -> Result<std::ops::Range<usize>> {
        if actor >= self.n_actors() {
            return Err(NacError::NoSuchActor {
                actor,
                n_actors: self.n_actors(),
            });
        }
        Ok(self.offsets[actor]..self.offsets[actor + 1])
    }

    fn actor_range(&self, actor: usize) -> Result<std::ops::Range<usize>> {
        let rows = self.actor_rows(actor)?;
        let n = self.state.n_features;
        Ok(rows.start * n..rows.end * n)
    }

    /// Critic weights `theta_V` (eq. 10).
    pub fn critic_weights(&self) -> &[f32] {
        &self.state.critic
    }

    /// Mutable critic weights (to load or probe a critic).
    pub fn critic_weights_mut(&mut self) -> &mut [f32] {
        &mut self.state.critic
    }

    /// Actor `k`'s weights `theta_A` (eqs. 11, 14): row-major, one row of `n_features` weights per
    /// action.
    ///
    /// # Errors
    /// [`NacError::NoSuchActor`].
    pub fn actor_weights(&self, actor: usize) -> Result<&[f32]> {
        let range = self.actor_range(actor)?;
        Ok(&self.state.actor_weights[range])
    }

    /// Mutable actor weights (layout as [`actor_weights`](Self::actor_weights)).
    ///
    /// # Errors
    /// [`NacError::NoSuchActor`].
    pub fn actor_weights_mut(&mut self, actor: usize) -> Result<&mut [f32]> {
        let range = self.actor_range(actor)?;
        Ok(&mut self.state.actor_weights[range])
    }

    /// Actor `k`'s advantage parameters `w` (eq. 13), laid out like its weights.
    ///
    /// # Errors
    /// [`NacError::NoSuchActor`].
    pub fn advantage_params(&self, actor: usize) -> Result<&[f32]> {
        let range = self.actor_range(actor)?;
        Ok(&self.state.advantage[range])
    }

    /// The average reward `J` (eq. 9).
    pub fn avg_reward(&self) -> f64 {
        self.state.avg_reward
    }

    /// The TD error `delta` (eq. 8) of the last [`step`](Self::step), `None` if that step made no
    /// update (or [`begin_episode`](Self::begin_episode) came after it).
    pub fn td_error(&self) -> Option<f32> {
        self.state.td_error
    }

    /// Number of [`step`](Self::step) calls so far.
    pub fn steps(&self) -> u64 {
        self.state.steps
    }

    /// Number of [`step`](Self::step) calls that updated the weights.
    pub fn updates(&self) -> u64 {
        self.state.updates
    }

    /// Number of remembered decisions since the last reset that can still be credited (at most
    /// `max(d, 1)`); the next step learns iff it equals `max(d, 1)`.
    pub fn pending_decisions(&self) -> usize {
        self.state.history.len
    }
}

impl PartialEq for NaturalActorCritic {
    /// Equal learning states (scratch buffers carry nothing between calls and are ignored).
    fn eq(&self, other: &Self) -> bool {
        self.state == other.state
    }
}

impl Serialize for NaturalActorCritic {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        self.state.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for NaturalActorCritic {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let state = LearnerState::deserialize(deserializer)?;
        Self::from_state(state).map_err(serde::de::Error::custom)
    }
}

impl Policy for NaturalActorCritic {
    fn n_features(&self) -> usize {
        self.state.n_features
    }

    fn actions_per_actor(&self) -> &[usize] {
        &self.state.actions_per_actor
    }

    fn act(&mut self, features: &[f32], mode: ActionMode, rng: &mut dyn Rng) -> Result<&[usize]> {
        NaturalActorCritic::act(self, features, mode, rng)
    }
}

impl Learner for NaturalActorCritic {
    fn step(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]> {
        NaturalActorCritic::step(self, features, reward, mode, rng)
    }

    fn begin_episode(&mut self) {
        NaturalActorCritic::begin_episode(self);
    }
}
