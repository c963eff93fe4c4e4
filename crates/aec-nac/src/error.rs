//! Typed errors of the crate (linfa style: one params error for the checked params type, one crate
//! error with a `#[from]` conversion, and a crate [`Result`] alias).

use thiserror::Error;

/// A [`crate::NacParams`] value that [`crate::NacParams::check`] rejected.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum NacParamsError {
    /// A parameter is NaN or infinite.
    #[error("{name} must be finite, got {value}")]
    NonFinite {
        /// Name of the parameter (as in the builder).
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A learning rate (`avg_reward_rate`, `critic_rate`, `natural_rate`, `actor_rate`) is zero or
    /// negative.
    #[error("{name} must be > 0, got {value}")]
    NonPositiveRate {
        /// Name of the rate.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The smoothing factor of the average reward (eq. 9) is above 1, which would not be a low-pass
    /// filter any more.
    #[error("avg_reward_rate must be <= 1 (eq. 9 is a low-pass filter), got {value}")]
    AvgRewardRateAboveOne {
        /// The rejected value.
        value: f64,
    },
    /// The softmax temperature (eq. 11) is zero or negative.
    #[error("temperature must be > 0, got {value}")]
    NonPositiveTemperature {
        /// The rejected value.
        value: f64,
    },
    /// The actor weight decay is negative, or so large that `1 - eta lambda` is not in `(0, 1]`.
    #[error(
        "actor_decay must be >= 0 with actor_rate * actor_decay < 1, got {value} (actor_rate {actor_rate})"
    )]
    ActorDecayOutOfRange {
        /// The rejected decay.
        value: f64,
        /// The actor rate it was combined with.
        actor_rate: f64,
    },
    /// The discount factor is outside `[0, 1]`.
    #[error("discount must lie in [0, 1], got {value}")]
    DiscountOutOfRange {
        /// The rejected value.
        value: f64,
    },
    /// The update delay is larger than [`crate::MAX_UPDATE_DELAY`] (the history would hold that many
    /// feature vectors).
    #[error("update_delay must be <= {max}, got {value}")]
    UpdateDelayTooLarge {
        /// The rejected value.
        value: usize,
        /// The largest accepted delay.
        max: usize,
    },
    /// A uniform weight initialisation with a negative or non-finite half width.
    #[error("{which} weight initialisation needs a finite half width >= 0, got {half_width}")]
    InvalidWeightInit {
        /// `"critic"` or `"actor"`.
        which: &'static str,
        /// The rejected half width.
        half_width: f32,
    },
}

/// Anything that can go wrong when building or driving a learner or policy.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum NacError {
    /// The parameters were rejected.
    #[error(transparent)]
    Params(#[from] NacParamsError),
    /// A learner needs at least one feature.
    #[error("the feature vector must have at least one element, got 0")]
    NoFeatures,
    /// A learner needs at least one actor.
    #[error("at least one actor is needed, got an empty list of action counts")]
    NoActors,
    /// An actor with no action to choose from.
    #[error("actor {actor} has no actions (each actor needs at least one)")]
    NoActions {
        /// Index of the actor.
        actor: usize,
    },
    /// A feature vector of the wrong length.
    #[error("feature vector has {actual} elements, expected {expected}")]
    FeatureLength {
        /// The learner's number of features.
        expected: usize,
        /// Length of the given vector.
        actual: usize,
    },
    /// A feature is NaN or infinite.
    #[error("feature {index} is not finite ({value})")]
    NonFiniteFeature {
        /// Index of the first non-finite feature.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// The reward is NaN or infinite.
    #[error("reward is not finite ({value})")]
    NonFiniteReward {
        /// The rejected reward.
        value: f64,
    },
    /// An actor index past the last actor.
    #[error("actor {actor} does not exist (the learner has {n_actors} actors)")]
    NoSuchActor {
        /// The requested actor.
        actor: usize,
        /// Number of actors.
        n_actors: usize,
    },
    /// An output buffer of the wrong length.
    #[error("output buffer has {actual} elements, expected {expected}")]
    OutputLength {
        /// The length the call needs.
        expected: usize,
        /// Length of the given buffer.
        actual: usize,
    },
    /// An action restriction whose length is not the total number of actions.
    #[error("action restriction has {actual} entries, expected one per action ({expected})")]
    RestrictionLength {
        /// Total number of actions over all actors.
        expected: usize,
        /// Length of the given restriction.
        actual: usize,
    },
    /// An action restriction that leaves an actor no action.
    #[error("action restriction allows no action of actor {actor}")]
    NoAllowedAction {
        /// Index of the actor.
        actor: usize,
    },
    /// New parameters with another update delay than the learner was built with.
    #[error(
        "the update delay cannot change after construction (is {current}, requested {requested})"
    )]
    UpdateDelayChanged {
        /// The learner's update delay.
        current: usize,
        /// The delay of the rejected parameters.
        requested: usize,
    },
    /// A list of per-actor update delays whose length is not the number of actors.
    #[error("{actual} actor delays given for {n_actors} actors")]
    ActorDelayCount {
        /// Number of actors.
        n_actors: usize,
        /// Number of delays given.
        actual: usize,
    },
    /// A per-actor update delay above [`crate::MAX_UPDATE_DELAY`].
    #[error("the update delay of actor {actor} must be <= {max}, got {value}")]
    ActorDelayTooLarge {
        /// Index of the actor.
        actor: usize,
        /// The rejected delay.
        value: usize,
        /// The largest accepted delay.
        max: usize,
    },
    /// A deserialised learner whose parts do not fit together (a corrupt or hand-edited
    /// checkpoint).
    #[error("inconsistent learner state: {what}")]
    InconsistentState {
        /// What does not fit.
        what: &'static str,
    },
}

/// The crate's result type.
pub type Result<T, E = NacError> = std::result::Result<T, E>;
