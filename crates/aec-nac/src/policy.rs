//! Small traits so that other code (the agent, a control experiment) can swap policies, and the
//! uniform-random control policy.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{NacError, Result};

/// How a policy picks each actor's action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// Draw from the softmax policy of eq. 11 (training; one uniform number per actor).
    Sample,
    /// The action with the largest logit, lowest index on ties (testing; uses no random numbers).
    Greedy,
    /// Every action equally likely, whatever the features (the random-policy control; one random
    /// number per actor).
    Uniform,
}

/// Chooses one action per actor from a feature vector. Actions are indices into action sets that
/// the caller holds (actor `k` has `actions_per_actor()[k]` of them).
pub trait Policy {
    /// Length of the feature vectors the policy accepts.
    fn n_features(&self) -> usize;

    /// Number of actions of each actor; its length is the number of actors.
    fn actions_per_actor(&self) -> &[usize];

    /// Chooses one action per actor for `features`, without learning and without touching the
    /// learning history. The returned slice has one index per actor.
    ///
    /// # Errors
    /// [`NacError::FeatureLength`] or [`NacError::NonFiniteFeature`] for bad features.
    fn act(&mut self, features: &[f32], mode: ActionMode, rng: &mut dyn Rng) -> Result<&[usize]>;

    /// Restricts the next decision (the next successful call of [`Policy::act`],
    /// [`Learner::step`] or [`Learner::step_ending_episode`]) to the actions whose entry of
    /// `allowed` is `true`; `allowed` lists every actor's actions, actor after actor. In AEC:
    /// vergence changes that would leave the joint range. See
    /// [`crate::NaturalActorCritic::restrict_next_decision`] for what it does to learning.
    ///
    /// # Errors
    /// [`NacError::RestrictionLength`], or [`NacError::NoAllowedAction`] if an actor would have
    /// no action left; then nothing changes.
    fn restrict_next_decision(&mut self, allowed: &[bool]) -> Result<()>;
}

/// A one-call action restriction (see [`Policy::restrict_next_decision`]): `allowed` has one
/// entry per action of all actors; `active` says whether the next decision uses it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct Restriction {
    allowed: Vec<bool>,
    active: bool,
}

impl Restriction {
    /// Checks `allowed` against the action counts and arms it for the next decision (allocates
    /// only the first time).
    pub(crate) fn set(&mut self, allowed: &[bool], actions_per_actor: &[usize]) -> Result<()> {
        let total: usize = actions_per_actor.iter().sum();
        if allowed.len() != total {
            return Err(NacError::RestrictionLength {
                expected: total,
                actual: allowed.len(),
            });
        }
        let mut start = 0;
        for (actor, &n) in actions_per_actor.iter().enumerate() {
            if !allowed[start..start + n].contains(&true) {
                return Err(NacError::NoAllowedAction { actor });
            }
            start += n;
        }
        self.allowed.clear();
        self.allowed.extend_from_slice(allowed);
        self.active = true;
        Ok(())
    }

    /// The allowed flags of the actions `rows` if a restriction is armed, `None` otherwise.
    pub(crate) fn rows(&self, rows: std::ops::Range<usize>) -> Option<&[bool]> {
        self.active.then(|| &self.allowed[rows])
    }

    /// Disarms the restriction (after the decision that used it).
    pub(crate) fn clear(&mut self) {
        self.active = false;
    }
}

/// A uniform draw among the allowed actions (all of them without a restriction): one random
/// number, the same one as an unrestricted draw.
pub(crate) fn uniform_index<R: Rng + ?Sized>(
    n: usize,
    allowed: Option<&[bool]>,
    rng: &mut R,
) -> usize {
    match allowed {
        None => rng.random_range(0..n),
        Some(allowed) => {
            let count = allowed.iter().filter(|&&a| a).count();
            let pick = rng.random_range(0..count);
            allowed
                .iter()
                .enumerate()
                .filter(|&(_, &a)| a)
                .nth(pick)
                .map_or(0, |(i, _)| i)
        }
    }
}

/// A policy that learns from a reward signal, called once per iteration.
pub trait Learner: Policy {
    /// One iteration: learn from `reward` (the reward that came with `features`), then choose the
    /// actions for `features` and remember the decision for later credit. See
    /// [`crate::NaturalActorCritic::step`] for the exact order.
    ///
    /// # Errors
    /// As [`Policy::act`], plus [`NacError::NonFiniteReward`]. On error nothing changes.
    fn step(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]>;

    /// Forgets the decisions taken so far (a new episode, interval or gaze reset), so that no update
    /// credits a decision across the reset. Learned weights are kept.
    fn begin_episode(&mut self);

    /// Like [`Learner::step`], but this call ends the episode: the decisions still waiting for
    /// credit are credited with this reward and state now, then `features` starts a new
    /// episode (see [`crate::NaturalActorCritic::step_ending_episode`]).
    ///
    /// # Errors
    /// As [`Learner::step`].
    fn step_ending_episode(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]>;
}

/// Checks the length and finiteness of a feature vector.
pub(crate) fn check_features(features: &[f32], expected: usize) -> Result<()> {
    if features.len() != expected {
        return Err(NacError::FeatureLength {
            expected,
            actual: features.len(),
        });
    }
    match features.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(NacError::NonFiniteFeature {
            index,
            value: features[index],
        }),
        None => Ok(()),
    }
}

/// Checks a list of action counts: at least one actor, each with at least one action.
pub(crate) fn check_actions(actions_per_actor: &[usize]) -> Result<()> {
    if actions_per_actor.is_empty() {
        return Err(NacError::NoActors);
    }
    match actions_per_actor.iter().position(|&n| n == 0) {
        Some(actor) => Err(NacError::NoActions { actor }),
        None => Ok(()),
    }
}

/// The random-policy control: every action of every actor equally likely, whatever the features
/// and the [`ActionMode`]; as a [`Learner`] it learns nothing (it only checks its inputs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct UniformRandomPolicy {
    n_features: usize,
    actions_per_actor: Vec<usize>,
    actions: Vec<usize>,
    #[serde(skip)]
    restriction: Restriction,
}

impl UniformRandomPolicy {
    /// A uniform policy over `actions_per_actor[k]` actions for each actor `k`, accepting feature
    /// vectors of length `n_features`.
    ///
    /// # Errors
    /// [`NacError::NoFeatures`], [`NacError::NoActors`] or [`NacError::NoActions`].
    pub fn new(n_features: usize, actions_per_actor: &[usize]) -> Result<Self> {
        if n_features == 0 {
            return Err(NacError::NoFeatures);
        }
        check_actions(actions_per_actor)?;
        Ok(Self {
            n_features,
            actions_per_actor: actions_per_actor.to_vec(),
            actions: vec![0; actions_per_actor.len()],
            restriction: Restriction::default(),
        })
    }

    fn draw(&mut self, rng: &mut dyn Rng) -> &[usize] {
        let mut start = 0;
        for (a, &n) in self.actions.iter_mut().zip(&self.actions_per_actor) {
            *a = uniform_index(n, self.restriction.rows(start..start + n), rng);
            start += n;
        }
        self.restriction.clear();
        &self.actions
    }
}

impl Policy for UniformRandomPolicy {
    fn n_features(&self) -> usize {
        self.n_features
    }

    fn actions_per_actor(&self) -> &[usize] {
        &self.actions_per_actor
    }

    fn act(&mut self, features: &[f32], _mode: ActionMode, rng: &mut dyn Rng) -> Result<&[usize]> {
        check_features(features, self.n_features)?;
        Ok(self.draw(rng))
    }

    fn restrict_next_decision(&mut self, allowed: &[bool]) -> Result<()> {
        self.restriction.set(allowed, &self.actions_per_actor)
    }
}

impl Learner for UniformRandomPolicy {
    fn step(
        &mut self,
        features: &[f32],
        reward: f64,
        _mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]> {
        check_features(features, self.n_features)?;
        if !reward.is_finite() {
            return Err(NacError::NonFiniteReward { value: reward });
        }
        Ok(self.draw(rng))
    }

    fn begin_episode(&mut self) {}

    fn step_ending_episode(
        &mut self,
        features: &[f32],
        reward: f64,
        mode: ActionMode,
        rng: &mut dyn Rng,
    ) -> Result<&[usize]> {
        Learner::step(self, features, reward, mode, rng)
    }
}
