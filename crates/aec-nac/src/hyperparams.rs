//! Parameters of the learner: an unchecked builder ([`NacParams`]) and the checked type
//! ([`NacValidParams`]) that [`crate::NaturalActorCritic`] is built from.

use serde::{Deserialize, Serialize};

use crate::error::NacParamsError;

/// The largest accepted update delay `d` (the learner keeps `max(d, 1)` feature vectors).
pub const MAX_UPDATE_DELAY: usize = 1000;

/// How a weight vector is initialised. The paper does not say; the default is
/// [`WeightInit::DEFAULT`], small uniform noise (as in the lab's published MATLAB code, which draws
/// uniformly from `[-range, range]`). The advantage parameters `w` always start at zero: they are
/// a regression estimate (eq. 13) and zero is the unbiased start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WeightInit {
    /// All weights zero (for the actors: the uniform policy).
    Zero,
    /// Independent draws from the uniform distribution on `[-half_width, half_width)`.
    Uniform {
        /// Half the width of the interval, `>= 0`.
        half_width: f32,
    },
}

impl WeightInit {
    /// The default initialisation: uniform on `[-0.01, 0.01)`. With features of order one (the AEC
    /// state vector sums to about 2) this keeps the initial logits within a few hundredths, so the
    /// first policy is close to uniform and the first values close to zero.
    pub const DEFAULT: WeightInit = WeightInit::Uniform { half_width: 0.01 };

    fn check(self, which: &'static str) -> Result<Self, NacParamsError> {
        match self {
            WeightInit::Zero => Ok(self),
            WeightInit::Uniform { half_width } if half_width.is_finite() && half_width >= 0.0 => {
                Ok(self)
            }
            WeightInit::Uniform { half_width } => {
                Err(NacParamsError::InvalidWeightInit { which, half_width })
            }
        }
    }
}

impl Default for WeightInit {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Unchecked parameters of [`crate::NaturalActorCritic`], defaults from section 2.5 of the paper
/// (plus a small actor weight decay of ours, see [`actor_decay`](Self::actor_decay)).
///
/// Build with [`NacParams::default`], adjust with the
/// builder methods, then [`NacParams::check`] it into a [`NacValidParams`]. The type is also
/// `Deserialize` (every field optional, unknown fields rejected), so a config file maps onto it and
/// a bad value there produces the same typed error as a bad value in code.
///
/// | builder method | paper | default |
/// |---|---|---|
/// | [`discount`](Self::discount) | `gamma` (eq. 8) | 0.3 |
/// | [`avg_reward_rate`](Self::avg_reward_rate) | `xi` (eq. 9) | 0.01 |
/// | [`critic_rate`](Self::critic_rate) | `alpha` (eq. 10) | 0.4 |
/// | [`temperature`](Self::temperature) | `T` (eq. 11) | 1 |
/// | [`natural_rate`](Self::natural_rate) | `beta` (eq. 13) | 0.16 |
/// | [`actor_rate`](Self::actor_rate) | `eta` (eq. 14) | 0.4 |
/// | [`update_delay`](Self::update_delay) | the `2` in `s_{t-2}` (eqs. 8, 10, 12) | 2 |
/// | [`critic_init`](Self::critic_init), [`actor_init`](Self::actor_init) | not given | uniform `[-0.01, 0.01)` |
/// | [`initial_avg_reward`](Self::initial_avg_reward) | `J_0` (not given) | 0 |
/// | [`actor_decay`](Self::actor_decay) | not in the paper (the lab's NAC code has it) | 0.001 (ours; 0 = eq. 14) |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NacParams {
    discount: f64,
    avg_reward_rate: f64,
    critic_rate: f64,
    natural_rate: f64,
    actor_rate: f64,
    temperature: f64,
    update_delay: usize,
    critic_init: WeightInit,
    actor_init: WeightInit,
    initial_avg_reward: f64,
    actor_decay: f64,
}

impl Default for NacParams {
    fn default() -> Self {
        Self {
            discount: 0.3,
            avg_reward_rate: 0.01,
            critic_rate: 0.4,
            natural_rate: 0.16,
            actor_rate: 0.4,
            temperature: 1.0,
            update_delay: 2,
            critic_init: WeightInit::DEFAULT,
            actor_init: WeightInit::DEFAULT,
            initial_avg_reward: 0.0,
            actor_decay: 0.001,
        }
    }
}

impl NacParams {
    /// The defaults (same as [`Default`]): the paper's parameters and our actor weight decay.
    pub fn new() -> Self {
        Self::default()
    }

    /// Discount factor `gamma` of the TD error (eq. 8), in `[0, 1]`.
    pub fn discount(mut self, value: f64) -> Self {
        self.discount = value;
        self
    }

    /// Smoothing factor `xi` of the average reward (eq. 9), in `(0, 1]`.
    pub fn avg_reward_rate(mut self, value: f64) -> Self {
        self.avg_reward_rate = value;
        self
    }

    /// Learning rate `alpha` of the critic (eq. 10), `> 0`.
    pub fn critic_rate(mut self, value: f64) -> Self {
        self.critic_rate = value;
        self
    }

    /// Learning rate `beta` of the advantage parameters (eq. 13), `> 0`.
    pub fn natural_rate(mut self, value: f64) -> Self {
        self.natural_rate = value;
        self
    }

    /// Learning rate `eta` of the actors (eq. 14), `> 0`.
    pub fn actor_rate(mut self, value: f64) -> Self {
        self.actor_rate = value;
        self
    }

    /// Softmax temperature `T` (eq. 11), `> 0`.
    pub fn temperature(mut self, value: f64) -> Self {
        self.temperature = value;
        self
    }

    /// Update delay `d`: the update made when `s_t` arrives credits the decision taken at
    /// `s_{t-d}` (the paper: 2). See the crate docs for the exact timing, including `d = 0`.
    pub fn update_delay(mut self, value: usize) -> Self {
        self.update_delay = value;
        self
    }

    /// Initialisation of the critic weights `theta_V`.
    pub fn critic_init(mut self, value: WeightInit) -> Self {
        self.critic_init = value;
        self
    }

    /// Initialisation of every actor's weights `theta_A`.
    pub fn actor_init(mut self, value: WeightInit) -> Self {
        self.actor_init = value;
        self
    }

    /// Starting value `J_0` of the average reward (eq. 9).
    pub fn initial_avg_reward(mut self, value: f64) -> Self {
        self.initial_avg_reward = value;
        self
    }

    /// Weight decay `lambda` of the actors: eq. 14 becomes `theta <- (1 - eta lambda) theta +
    /// eta w`. The paper does not mention one (0 is eq. 14); the discrete NAC of the authors'
    /// lab (`ReinforcementLearning.m` of the AEC MATLAB code, `lambda = 0.01`) shrinks the actor
    /// weights this way. Default 0.001 (ours). Without it, once a softmax actor is nearly
    /// deterministic its compatible features (eq. 12) vanish, `w` (eq. 13) stops changing and
    /// eq. 14 adds `eta w` at every step: the logits grow without bound and the actor never
    /// explores again (in AEC the pan actor's logits spread over ~270 after 10^5 iterations and
    /// ~2000 after 5 x 10^5; docs/learner.md). With it they settle near `w / lambda`.
    pub fn actor_decay(mut self, value: f64) -> Self {
        self.actor_decay = value;
        self
    }

    /// Checks every value and returns the valid parameters.
    ///
    /// # Errors
    /// A [`NacParamsError`] naming the first bad value: a non-finite number, a rate `<= 0`, an
    /// average-reward rate above 1, a temperature `<= 0`, an actor decay with `eta lambda` outside
    /// `[0, 1)`, a discount outside `[0, 1]`, a delay above
    /// [`MAX_UPDATE_DELAY`], or a negative or non-finite initialisation width.
    pub fn check(&self) -> Result<NacValidParams, NacParamsError> {
        let finite = |name: &'static str, value: f64| {
            if value.is_finite() {
                Ok(value)
            } else {
                Err(NacParamsError::NonFinite { name, value })
            }
        };
        let rate = |name: &'static str, value: f64| {
            finite(name, value)?;
            if value > 0.0 {
                Ok(value)
            } else {
                Err(NacParamsError::NonPositiveRate { name, value })
            }
        };
        let discount = finite("discount", self.discount)?;
        if !(0.0..=1.0).contains(&discount) {
            return Err(NacParamsError::DiscountOutOfRange { value: discount });
        }
        let avg_reward_rate = rate("avg_reward_rate", self.avg_reward_rate)?;
        if avg_reward_rate > 1.0 {
            return Err(NacParamsError::AvgRewardRateAboveOne {
                value: avg_reward_rate,
            });
        }
        let critic_rate = rate("critic_rate", self.critic_rate)?;
        let natural_rate = rate("natural_rate", self.natural_rate)?;
        let actor_rate = rate("actor_rate", self.actor_rate)?;
        let temperature = finite("temperature", self.temperature)?;
        if temperature <= 0.0 {
            return Err(NacParamsError::NonPositiveTemperature { value: temperature });
        }
        if self.update_delay > MAX_UPDATE_DELAY {
            return Err(NacParamsError::UpdateDelayTooLarge {
                value: self.update_delay,
                max: MAX_UPDATE_DELAY,
            });
        }
        let initial_avg_reward = finite("initial_avg_reward", self.initial_avg_reward)?;
        let actor_decay = finite("actor_decay", self.actor_decay)?;
        if !(0.0..1.0).contains(&(actor_rate * actor_decay)) {
            return Err(NacParamsError::ActorDecayOutOfRange {
                value: actor_decay,
                actor_rate,
            });
        }
        Ok(NacValidParams(NacParams {
            discount,
            avg_reward_rate,
            critic_rate,
            natural_rate,
            actor_rate,
            temperature,
            update_delay: self.update_delay,
            critic_init: self.critic_init.check("critic")?,
            actor_init: self.actor_init.check("actor")?,
            initial_avg_reward,
            actor_decay,
        }))
    }
}

/// Checked parameters (see [`NacParams`] for the meaning and the defaults). Only
/// [`NacParams::check`] makes one; deserialising checks again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "NacParams", into = "NacParams")]
pub struct NacValidParams(NacParams);

impl TryFrom<NacParams> for NacValidParams {
    type Error = NacParamsError;
    fn try_from(params: NacParams) -> Result<Self, Self::Error> {
        params.check()
    }
}

impl From<NacValidParams> for NacParams {
    fn from(valid: NacValidParams) -> Self {
        valid.0
    }
}

impl Default for NacValidParams {
    /// The defaults of [`NacParams`], which are valid.
    fn default() -> Self {
        NacValidParams(NacParams::default())
    }
}

impl NacValidParams {
    /// These parameters with the three learning rates, critic `alpha` (eq. 10), natural `beta`
    /// (eq. 13) and actor `eta` (eq. 14), multiplied by `scale`: one step of an annealing
    /// schedule (see [`crate::NaturalActorCritic::set_params`]). The average-reward rate `xi`
    /// stays.
    ///
    /// # Errors
    /// As [`NacParams::check`]: a `scale` that is not finite or not positive gives
    /// [`NacParamsError::NonFinite`] or [`NacParamsError::NonPositiveRate`] for `critic_rate`.
    pub fn with_rates_scaled(self, scale: f64) -> Result<Self, NacParamsError> {
        NacParams {
            critic_rate: self.0.critic_rate * scale,
            natural_rate: self.0.natural_rate * scale,
            actor_rate: self.0.actor_rate * scale,
            ..self.0
        }
        .check()
    }

    /// Discount factor `gamma` (eq. 8).
    pub fn discount(&self) -> f64 {
        self.0.discount
    }
    /// Smoothing factor `xi` of the average reward (eq. 9).
    pub fn avg_reward_rate(&self) -> f64 {
        self.0.avg_reward_rate
    }
    /// Critic learning rate `alpha` (eq. 10).
    pub fn critic_rate(&self) -> f64 {
        self.0.critic_rate
    }
    /// Learning rate `beta` of the advantage parameters (eq. 13).
    pub fn natural_rate(&self) -> f64 {
        self.0.natural_rate
    }
    /// Actor learning rate `eta` (eq. 14).
    pub fn actor_rate(&self) -> f64 {
        self.0.actor_rate
    }
    /// Softmax temperature `T` (eq. 11).
    pub fn temperature(&self) -> f64 {
        self.0.temperature
    }
    /// Update delay `d`.
    pub fn update_delay(&self) -> usize {
        self.0.update_delay
    }
    /// Critic weight initialisation.
    pub fn critic_init(&self) -> WeightInit {
        self.0.critic_init
    }
    /// Actor weight initialisation.
    pub fn actor_init(&self) -> WeightInit {
        self.0.actor_init
    }
    /// Starting average reward `J_0`.
    pub fn initial_avg_reward(&self) -> f64 {
        self.0.initial_avg_reward
    }

    /// Weight decay `lambda` of the actors (see [`NacParams::actor_decay`]).
    pub fn actor_decay(&self) -> f64 {
        self.0.actor_decay
    }
}
