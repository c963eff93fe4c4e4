//! The learner: [`NaturalActorCritic`], one linear critic and any number of softmax actors.

use rand::{Rng, RngExt};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{NacError, Result};
use crate::hyperparams::{MAX_UPDATE_DELAY, NacValidParams, WeightInit};
use crate::kernels::{advantage_actor_row, argmax, axpy, dot, sample_index, softmax_in_place};
use crate::policy::{
    ActionMode, Learner, Policy, Restriction, check_actions, check_features, uniform_index,
};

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
    /// Update delay `d_k` of each actor (all equal to the critic's `update_delay` unless the
    /// learner was built by [`NaturalActorCritic::with_actor_delays`]). Empty in states saved
    /// before per-actor delays existed: read as the critic's delay for every actor.
    #[serde(default)]
    actor_delays: Vec<usize>,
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
    /// Decisions credited by the critic so far.
    updates: u64,
    /// The critic's TD error of the last `step`, `None` if it credited nothing.
    td_error: Option<f32>,
}

/// The last `max(d, 1)` decisions (`d` the largest delay of the critic and the actors): a ring
/// of slots.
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
    /// The restriction of the next decision ([`NaturalActorCritic::restrict_next_decision`]).
    restriction: Restriction,
}

/// History slots for the critic's delay and the actors' delays.
fn slots_for(update_delay: usize, actor_delays: &[usize]) -> usize {
    actor_delays
        .iter()
        .fold(update_delay, |a, &b| a.max(b))
        .max(1)
}

/// Ages (0 = the newest decision) of the decisions that a component with delay `delay` credits
/// at a call that finds `len` decisions in the history, oldest first: the one of age
/// `max(d, 1) - 1` once there are that many, or, when the call ends the episode, every decision
/// the component has not credited yet.
fn credited_ages(len: usize, delay: usize, ends_episode: bool) -> std::ops::Range<usize> {
    let d = delay.max(1);
    if ends_episode {
        0..len.min(d)
    } else if len >= d {
        d - 1..d
    } else {
        0..0
    }
}

fn check_actor_delays(actor_delays: &[usize], n_actors: usize) -> Result<()> {
    if actor_delays.len() != n_actors {
        return Err(NacError::ActorDelayCount {
            n_actors,
            actual: actor_delays.len(),
        });
    }
    match actor_delays.iter().position(|&d| d > MAX_UPDATE_DELAY) {
        Some(actor) => Err(NacError::ActorDelayTooLarge {
            actor,
            value: actor_delays[actor],
            max: MAX_UPDATE_DELAY,
        }),
        None => Ok(()),
    }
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

/// Sets the logits of the actions that `allowed` excludes to `-inf`: probability 0 in the
/// softmax.
fn exclude(logits: &mut [f32], allowed: Option<&[bool]>) {
    if let Some(allowed) = allowed {
        for (z, &ok) in logits.iter_mut().zip(allowed) {
            if !ok {
                *z = f32::NEG_INFINITY;
            }
        }
    }
}

/// The allowed action with the largest logit, lowest index on ties.
fn argmax_allowed(logits: &[f32], allowed: Option<&[bool]>) -> usize {
    match allowed {
        None => argmax(logits),
        Some(allowed) => {
            let mut best = allowed.iter().position(|&ok| ok).unwrap_or(0);
            for (i, (&z, &ok)) in logits.iter().zip(allowed).enumerate() {
                if ok && z > logits[best] {
                    best = i;
                }
            }
            best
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
        let delays = vec![params.update_delay(); actions_per_actor.len()];
        Self::with_actor_delays(params, n_features, actions_per_actor, &delays, rng)
    }

    /// Like [`new`](Self::new), but actor `k` credits the decision `actor_delays[k]` calls back
    /// (eqs. 12-14 with `s_{t-d_k}`, `a_{t-d_k}` and `delta = r_t - J + gamma V(s_t) -
    /// V(s_{t-d_k})`) while the critic keeps the params' `update_delay` (eqs. 8-10). For actions
    /// whose effect shows in the state after different numbers of iterations (in AEC: an eye
    /// acceleration shows in the next frame pair, a vergence change needs two frames).
    ///
    /// # Errors
    /// As [`new`](Self::new), plus [`NacError::ActorDelayCount`] and
    /// [`NacError::ActorDelayTooLarge`].
    pub fn with_actor_delays<R: Rng + ?Sized>(
        params: NacValidParams,
        n_features: usize,
        actions_per_actor: &[usize],
        actor_delays: &[usize],
        rng: &mut R,
    ) -> Result<Self> {
        if n_features == 0 {
            return Err(NacError::NoFeatures);
        }
        check_actions(actions_per_actor)?;
        check_actor_delays(actor_delays, actions_per_actor.len())?;
        let total: usize = actions_per_actor.iter().sum();
        let slots = slots_for(params.update_delay(), actor_delays);
        let mut critic = vec![0.0; n_features];
        draw_weights(&mut critic, params.critic_init(), rng);
        let mut actor_weights = vec![0.0; total * n_features];
        draw_weights(&mut actor_weights, params.actor_init(), rng);
        let state = LearnerState {
            params,
            n_features,
            actions_per_actor: actions_per_actor.to_vec(),
            actor_delays: actor_delays.to_vec(),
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
    fn from_state(mut state: LearnerState) -> Result<Self> {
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
        if state.actor_delays.is_empty() {
            state.actor_delays = vec![state.params.update_delay(); n_actors];
        }
        if check_actor_delays(&state.actor_delays, n_actors).is_err() {
            return bad("actor delays do not match the actors or exceed the largest delay");
        }
        let slots = slots_for(state.params.update_delay(), &state.actor_delays);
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
                restriction: Restriction::default(),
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
    /// ```
    /// use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
    /// use rand::SeedableRng;
    ///
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// // 4 features, one actor with 3 actions; the paper's rates and update delay (2).
    /// let mut nac = NaturalActorCritic::new(NacParams::default().check()?, 4, &[3], &mut rng)?;
    /// let mut state = [1.0f32, 0.0, 0.0, 0.0];
    /// for t in 0..50 {
    ///     // The reward of the action chosen two steps ago arrives with this state.
    ///     let reward = if t % 2 == 0 { -1.0 } else { -0.2 };
    ///     let actions = nac.step(&state, reward, ActionMode::Sample, &mut rng)?;
    ///     assert!(actions[0] < 3);
    ///     state.rotate_left(1);
    /// }
    /// assert!(nac.td_error().is_some(), "the critic learned from the delayed decisions");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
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
        self.step_with(features, reward, mode, rng, false)
    }

    /// Like [`step`](Self::step), but `(r_t, s_t)` ends the episode: every decision still waiting
    /// for its credit (the critic's and each actor's, oldest first) is credited now with this
    /// call's TD error, `delta = r_t - J + gamma V(s_t) - V(s_{t-k})` (eqs. 8-14 with the age
    /// `k < d` of the decision in place of `d`); then the history is emptied and `(s_t, a_t)`
    /// becomes the first decision of the new episode. In AEC: the first frame after a gaze reset,
    /// whose `t-1` half is the view before the reset, so that the decision that left the joint
    /// range answers for the reset itself, not for the randomly re-drawn gaze `d` frames later.
    /// Allocation-free.
    ///
    /// # Errors
    /// As [`step`](Self::step); on error nothing changes.
    pub fn step_ending_episode<R: Rng + ?Sized>(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut R,
    ) -> Result<&[usize]> {
        self.step_with(features, reward, mode, rng, true)
    }

    fn step_with<R: Rng + ?Sized>(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut R,
        ends_episode: bool,
    ) -> Result<&[usize]> {
        check_features(features, self.state.n_features)?;
        if !reward.is_finite() {
            return Err(NacError::NonFiniteReward { value: reward });
        }
        let p = self.state.params;
        let n = self.state.n_features;
        let slots = self.state.history.values.len();
        let value_now = dot(&self.state.critic, features);
        let xi = p.avg_reward_rate();
        self.state.avg_reward = (1.0 - xi) * self.state.avg_reward + xi * reward;

        let (newest, len) = (self.state.history.newest, self.state.history.len);
        let slot_of = |age: usize| (newest + slots - age) % slots;
        self.state.td_error = None;
        for age in credited_ages(len, p.update_delay(), ends_episode).rev() {
            let slot = slot_of(age);
            let delta = self.delta(slot, reward, value_now, p.update_delay());
            let st = &mut self.state;
            axpy(
                &mut st.critic,
                p.critic_rate() as f32 * delta,
                &st.history.features[slot * n..(slot + 1) * n],
            );
            st.td_error = Some(delta);
            st.updates += 1;
        }
        for k in 0..self.state.actions_per_actor.len() {
            let delay = self.state.actor_delays[k];
            let mut logits_fresh = false;
            for age in credited_ages(len, delay, ends_episode).rev() {
                let slot = slot_of(age);
                let delta = self.delta(slot, reward, value_now, delay);
                self.credit_actor(k, slot, features, delta);
                logits_fresh = true;
            }
            if !logits_fresh {
                for row in self.offsets[k]..self.offsets[k + 1] {
                    self.scratch.logits[row] =
                        dot(&self.state.actor_weights[row * n..(row + 1) * n], features);
                }
            }
        }
        if ends_episode {
            self.state.history.len = 0;
        }

        // The new decision overwrites the oldest slot.
        let st = &mut self.state;
        let slot = (st.history.newest + 1) % slots;
        let n_actors = st.actions_per_actor.len();
        let total = self.scratch.logits.len();
        let inv_temperature = (1.0 / p.temperature()) as f32;
        let h = &mut st.history;
        h.features[slot * n..(slot + 1) * n].copy_from_slice(features);
        h.values[slot] = value_now;
        for k in 0..n_actors {
            let rows = self.offsets[k]..self.offsets[k + 1];
            let logits = &self.scratch.logits[rows.clone()];
            let probabilities =
                &mut h.probabilities[slot * total + rows.start..slot * total + rows.end];
            probabilities.copy_from_slice(logits);
            let allowed = self.scratch.restriction.rows(rows.clone());
            exclude(probabilities, allowed);
            softmax_in_place(probabilities, inv_temperature);
            h.actions[slot * n_actors + k] = match mode {
                ActionMode::Greedy => argmax_allowed(logits, allowed),
                ActionMode::Sample => sample_index(probabilities, rng.random::<f32>()),
                ActionMode::Uniform => uniform_index(rows.len(), allowed, rng),
            };
        }
        self.scratch.restriction.clear();
        h.newest = slot;
        h.len = (h.len + 1).min(slots);
        st.steps += 1;
        Ok(&h.actions[slot * n_actors..(slot + 1) * n_actors])
    }

    /// The TD error of eq. 8 for the decision in history slot `slot`, credited by a component
    /// with update delay `delay`: `r - J + gamma V(s_t) - V(s_{t-d})` with the already updated `J`
    /// and the value stored at decision time (for `d = 0` both value terms are that stored value).
    fn delta(&self, slot: usize, reward: f64, value_now: f32, delay: usize) -> f32 {
        let st = &self.state;
        let value_then = st.history.values[slot];
        let bootstrap = if delay == 0 { value_then } else { value_now };
        (reward - st.avg_reward + st.params.discount() * f64::from(bootstrap)
            - f64::from(value_then)) as f32
    }

    /// Eqs. 12-14 for actor `k` and the decision in history slot `slot` with TD error `delta`;
    /// leaves the logits of `features` under the updated actor in the scratch (fused into the
    /// same pass).
    fn credit_actor(&mut self, k: usize, slot: usize, features: &[f32], delta: f32) {
        let st = &mut self.state;
        let p = st.params;
        let n = st.n_features;
        let n_actors = st.actions_per_actor.len();
        let total = self.scratch.logits.len();
        let inv_temperature = (1.0 / p.temperature()) as f32;
        let h = &st.history;
        let s_old = &h.features[slot * n..(slot + 1) * n];
        let beta = p.natural_rate() as f32;
        let eta = p.actor_rate() as f32;
        let keep = (1.0 - p.actor_rate() * p.actor_decay()) as f32;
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
            let rows = self.offsets[k]..self.offsets[k + 1];
            let allowed = self.scratch.restriction.rows(rows.clone());
            let logits = &mut self.scratch.logits[rows];
            *action = match mode {
                ActionMode::Greedy => argmax_allowed(logits, allowed),
                ActionMode::Sample => {
                    exclude(logits, allowed);
                    softmax_in_place(logits, inv_temperature);
                    sample_index(logits, rng.random::<f32>())
                }
                ActionMode::Uniform => uniform_index(logits.len(), allowed, rng),
            };
        }
        self.scratch.restriction.clear();
        Ok(&self.scratch.actions)
    }

    /// Restricts the next decision ([`act`](Self::act), [`step`](Self::step) or
    /// [`step_ending_episode`](Self::step_ending_episode); a call that fails makes none) to the
    /// actions whose entry of `allowed` (every actor's actions, actor after actor, as in
    /// [`probabilities`](Self::probabilities)) is `true`. The softmax of eq. 11 is taken over
    /// the allowed actions only (the others get probability 0), `Greedy` takes the allowed
    /// action with the largest logit and `Uniform` draws among the allowed ones (one random
    /// number, as without a restriction). A training step stores these probabilities, so
    /// eq. 12 later credits the decision with the gradient of the restricted policy's
    /// log-probability: its compatible features are zero for the excluded actions, and eq. 13
    /// leaves their advantage parameters as they are. In AEC:
    /// the vergence changes that would leave the joint range (`agent.vergence_mask`).
    ///
    /// # Errors
    /// [`NacError::RestrictionLength`], [`NacError::NoAllowedAction`]; then nothing changes.
    pub fn restrict_next_decision(&mut self, allowed: &[bool]) -> Result<()> {
        self.scratch
            .restriction
            .set(allowed, &self.state.actions_per_actor)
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

    /// The softmax probabilities (eq. 11) of the most recent decision of [`step`](Self::step) or
    /// [`step_ending_episode`](Self::step_ending_episode), restricted as that decision was,
    /// actor after actor as in [`probabilities`](Self::probabilities); `None` after
    /// [`begin_episode`](Self::begin_episode) until the next step. Their entropy shows how much
    /// a policy still explores (with `actor_decay = 0` it falls towards 0 and eq. 12 vanishes,
    /// see docs/learner.md).
    pub fn last_decision_probabilities(&self) -> Option<&[f32]> {
        let h = &self.state.history;
        let total = self.scratch.logits.len();
        (h.len > 0).then(|| &h.probabilities[h.newest * total..(h.newest + 1) * total])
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

    /// Replaces the parameters from the next step on, e.g. learning rates that an annealing
    /// schedule lowers ([`NacValidParams::with_rates_scaled`]). Weights, advantage parameters,
    /// the average reward and the pending decisions are kept. The update delay sizes the decision
    /// history and cannot change; the initialisation widths no longer matter.
    ///
    /// # Errors
    /// [`NacError::UpdateDelayChanged`]; on error nothing changes.
    pub fn set_params(&mut self, params: NacValidParams) -> Result<()> {
        let current = self.state.params.update_delay();
        if params.update_delay() != current {
            return Err(NacError::UpdateDelayChanged {
                current,
                requested: params.update_delay(),
            });
        }
        self.state.params = params;
        Ok(())
    }

    /// Length of the feature vectors.
    pub fn n_features(&self) -> usize {
        self.state.n_features
    }

    /// Update delay of each actor (see [`with_actor_delays`](Self::with_actor_delays)).
    pub fn actor_delays(&self) -> &[usize] {
        &self.state.actor_delays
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

    /// The critic's TD error `delta` (eq. 8) of the last [`step`](Self::step) (of its last credit
    /// at a [`step_ending_episode`](Self::step_ending_episode)), `None` if that step credited
    /// nothing to the critic (or [`begin_episode`](Self::begin_episode) came after it).
    pub fn td_error(&self) -> Option<f32> {
        self.state.td_error
    }

    /// Number of [`step`](Self::step) calls so far.
    pub fn steps(&self) -> u64 {
        self.state.steps
    }

    /// Number of decisions the critic has credited (eq. 10): one per [`step`](Self::step) once
    /// the history is full, every pending one at a
    /// [`step_ending_episode`](Self::step_ending_episode). Actors with their own delays credit on
    /// their own schedule.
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

    fn restrict_next_decision(&mut self, allowed: &[bool]) -> Result<()> {
        NaturalActorCritic::restrict_next_decision(self, allowed)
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

    fn step_ending_episode(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]> {
        NaturalActorCritic::step_ending_episode(self, features, reward, mode, rng)
    }
}
