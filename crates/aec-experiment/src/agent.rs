//! The AEC agent (Figure 1): preprocessing and one sparse coder per scale, whose reconstruction
//! error is the reward and whose pooled activations are the state of the natural actor-critic
//! that moves the eyes.

use aec_icub::{Bounds, EyeCommand};
use aec_nac::{ActionMode, Learner, NaturalActorCritic, Policy, UniformRandomPolicy};
use aec_sparse::{
    DictionaryInit, DictionaryLearner, DictionaryParams, EncodeInfo, Encoder, GaborInit,
    SparseCoder,
};
use aec_whiten::{BinocularLayout, MonocularPatches, Scale, WhiteningFilter};
use serde::{Deserialize, Serialize};

use crate::config::{
    DictionaryInitKind, GazeResetCredit, Joint, PolicyKind, RewardScale, ValidConfig,
};
use crate::environment::Environment;
use crate::error::{ExperimentError, Result};
use crate::seed::{RunRng, names, stream};

/// The policy of an agent: the learner of section 2.5 or the random control.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum AgentPolicy {
    /// Natural actor-critic with advantage parameters.
    Nac(Box<NaturalActorCritic>),
    /// Uniformly random actions (the control of Figure 3A).
    Random(UniformRandomPolicy),
}

impl AgentPolicy {
    /// A new policy for `config` over `n_features` features: the learner's weights from the
    /// stream `learner/init` of `seed`.
    ///
    /// # Errors
    /// Learner parameters or action sets the learner refuses.
    pub fn new(valid: &ValidConfig, n_features: usize, seed: u64) -> Result<Self> {
        let config = valid.config();
        let actions = config.actions_per_actor();
        Ok(match config.agent.policy {
            PolicyKind::Nac => {
                let params = valid.learner();
                let delays: Vec<usize> = config
                    .agent
                    .joints
                    .iter()
                    .map(|&j| config.agent.actor_delays.of(j, params.update_delay()))
                    .collect();
                AgentPolicy::Nac(Box::new(NaturalActorCritic::with_actor_delays(
                    params,
                    n_features,
                    &actions,
                    &delays,
                    &mut stream(seed, names::LEARNER_INIT),
                )?))
            }
            PolicyKind::Random => {
                AgentPolicy::Random(UniformRandomPolicy::new(n_features, &actions)?)
            }
        })
    }

    fn learner(&mut self) -> &mut dyn Learner {
        match self {
            AgentPolicy::Nac(nac) => nac.as_mut(),
            AgentPolicy::Random(random) => random,
        }
    }
}

/// What an agent has learned: one sparse coder per scale and the policy. This is what
/// checkpoints hold; everything else of an [`Agent`] is rebuilt from the configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Model {
    /// The sparse coders, in the order of the configuration's scales.
    #[serde(deserialize_with = "at_most_max_scales")]
    pub coders: Vec<SparseCoder>,
    /// The policy.
    pub policy: AgentPolicy,
    /// Running mean of the state vector (`agent.feature_centering`; empty when it is off).
    pub feature_mean: Vec<f32>,
}

/// Reads at most [`crate::config::MAX_SCALES`] coders: a crafted checkpoint of a million tiny
/// coders would otherwise build them all (each far larger in memory than its encoding) before
/// the decoder found the payload's end.
fn at_most_max_scales<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<Vec<SparseCoder>, D::Error> {
    use crate::config::MAX_SCALES;
    struct Bounded;
    impl<'de> serde::de::Visitor<'de> for Bounded {
        type Value = Vec<SparseCoder>;

        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "at most {MAX_SCALES} sparse coders")
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            if let Some(n) = seq.size_hint().filter(|&n| n > MAX_SCALES) {
                return Err(serde::de::Error::invalid_length(n, &self));
            }
            let mut coders = Vec::new();
            while let Some(coder) = seq.next_element()? {
                if coders.len() == MAX_SCALES {
                    return Err(serde::de::Error::invalid_length(MAX_SCALES + 1, &self));
                }
                coders.push(coder);
            }
            Ok(coders)
        }
    }
    deserializer.deserialize_seq(Bounded)
}

impl Model {
    /// Checks that this model has the shapes `config` asks for: one coder per scale with the
    /// scale's atoms and patch size, a policy with the features and action sets of the
    /// configuration, and a feature mean if and only if features are centred.
    ///
    /// # Errors
    /// [`ExperimentError::Mismatch`] naming what differs.
    pub fn check_fits(&self, valid: &ValidConfig) -> Result<()> {
        let config = valid.config();
        if self.coders.len() != config.scales.len() {
            return Err(ExperimentError::Mismatch(format!(
                "{} sparse coders for {} scales",
                self.coders.len(),
                config.scales.len()
            )));
        }
        for (scale, coder) in config.scales.iter().zip(&self.coders) {
            let dim = BinocularLayout::new(scale.patch).dim();
            if coder.patch_dim() != dim || coder.n_features() != scale.atoms {
                return Err(ExperimentError::Mismatch(format!(
                    "scale {}: coder has {} atoms of {} values, config wants {} of {}",
                    scale.name,
                    coder.n_features(),
                    coder.patch_dim(),
                    scale.atoms,
                    dim
                )));
            }
        }
        let n_features: usize = self.coders.iter().map(|c| c.n_features()).sum();
        let policy: &dyn Policy = match &self.policy {
            AgentPolicy::Nac(nac) => nac.as_ref(),
            AgentPolicy::Random(random) => random,
        };
        let actions = config.actions_per_actor();
        if policy.n_features() != n_features || policy.actions_per_actor() != actions {
            return Err(ExperimentError::Mismatch(format!(
                "policy has {} features and actions {:?}, config wants {} and {:?}",
                policy.n_features(),
                policy.actions_per_actor(),
                n_features,
                actions
            )));
        }
        let centering = config.agent.feature_centering;
        let expected_mean = if centering > 0.0 { n_features } else { 0 };
        if self.feature_mean.len() != expected_mean {
            return Err(ExperimentError::Mismatch(format!(
                "model has a feature mean of {} values, agent.feature_centering = {centering} \
                 wants {expected_mean}",
                self.feature_mean.len()
            )));
        }
        Ok(())
    }

    /// A new model for `config`: dictionaries from the streams `dictionary/<scale>`, learner
    /// weights from `learner/init` of `seed`.
    ///
    /// # Errors
    /// A dictionary that cannot be built, `sparse.atoms_per_patch` above a scale's atoms.
    pub fn new(valid: &ValidConfig, seed: u64) -> Result<Self> {
        let config = valid.config();
        let mut coders = Vec::with_capacity(config.scales.len());
        for scale in &config.scales {
            let layout = BinocularLayout::new(scale.patch);
            let init = match config.dictionary.init {
                DictionaryInitKind::Gabor => DictionaryInit::Gabor(GaborInit {
                    subfields: 4,
                    side: scale.patch,
                    ..config.dictionary.gabor.clone()
                }),
                DictionaryInitKind::WhiteNoise => DictionaryInit::WhiteNoise { dim: layout.dim() },
            };
            let params = DictionaryParams {
                n_atoms: scale.atoms,
                init,
            };
            let dictionary = params.build(&mut stream(seed, &names::dictionary(&scale.name)))?;
            coders.push(SparseCoder::new(dictionary, valid.sparse())?);
        }
        let n_features = coders.iter().map(|c| c.n_features()).sum();
        let policy = AgentPolicy::new(valid, n_features, seed)?;
        let feature_mean = if config.agent.feature_centering > 0.0 {
            vec![0.0; n_features]
        } else {
            Vec::new()
        };
        Ok(Self {
            coders,
            policy,
            feature_mean,
        })
    }
}

/// Whether the agent learns in an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Training: sample actions, learn the policy and the dictionaries.
    Train,
    /// Testing: greedy actions (uniform for the random control), nothing learns.
    Test,
}

/// One scale's preprocessing and patches.
#[derive(Debug, Clone)]
struct Channel {
    scale: Scale,
    layout: BinocularLayout,
    /// This iteration's patches of the left and right eye.
    current: [MonocularPatches; 2],
    /// The previous iteration's patches (the `t-1` halves), kept instead of recomputed.
    previous: [MonocularPatches; 2],
    /// The `dim x P` batch the coder encodes.
    batch: Vec<f32>,
    /// What the last encode measured.
    info: EncodeInfo,
}

impl Channel {
    /// Cuts this scale's patches from the whitened views, encodes them with `coder`, writes the
    /// pooled features into `features` and, with `learn`, takes the dictionary step (eq. 7).
    fn perceive(
        &mut self,
        coder: &mut SparseCoder,
        white: &[Vec<f32>; 2],
        has_previous_frame: bool,
        features: &mut [f32],
        learn: bool,
    ) -> Result<()> {
        for (eye, view) in white.iter().enumerate() {
            self.scale.extract(view, &mut self.current[eye])?;
            if !has_previous_frame {
                self.previous[eye].clone_from(&self.current[eye]);
            }
        }
        let [left_t, right_t] = &self.current;
        let [left_prev, right_prev] = &self.previous;
        self.layout
            .assemble(left_t, right_t, left_prev, right_prev, &mut self.batch)?;
        self.info = coder.encode(&self.batch, self.scale.patch_count())?;
        coder.features(features)?;
        if learn {
            coder.learn()?;
        }
        Ok(())
    }
}

/// `(a(), b())`, in parallel (`rayon::join`) when called on a worker of a rayon pool of more
/// than one thread. From any other thread both run here: handing them to a pool from outside
/// costs more than it saves (measured: a training iteration on one thread took 4.98 instead of
/// 3.73 ms), so the aec binary runs its commands on a pool worker (`ThreadPool::install`).
fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    if rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1 {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

/// [`Channel::perceive`] of every channel with its coder and its slice of `features`, the
/// channels in parallel ([`join`], no allocation). The channels share nothing but the
/// read-only views, so the results do not depend on the number of threads.
fn perceive_channels(
    channels: &mut [Channel],
    coders: &mut [SparseCoder],
    white: &[Vec<f32>; 2],
    has_previous_frame: bool,
    features: &mut [f32],
    learn: bool,
) -> Result<()> {
    let (Some((channel, channels)), Some((coder, coders))) =
        (channels.split_first_mut(), coders.split_first_mut())
    else {
        return Ok(());
    };
    let (own, rest) = features.split_at_mut(coder.n_features());
    let (first, others) = join(
        || channel.perceive(coder, white, has_previous_frame, own, learn),
        || perceive_channels(channels, coders, white, has_previous_frame, rest, learn),
    );
    first.and(others)
}

/// What one iteration of the agent measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Perception {
    /// Reconstruction error `E_S` (eq. 2) of each scale.
    pub errors: Vec<f32>,
    /// The reward: `r = -sum_S e_S` with `e_S` the scaled error (`agent.reward`).
    pub reward: f64,
}

/// The agent: a [`Model`] and the machinery around it (whitening, patch extraction, buffers).
#[derive(Debug)]
pub struct Agent {
    model: Model,
    joints: Vec<Joint>,
    action_values: Vec<Vec<f64>>,
    view: usize,
    reset_credit: GazeResetCredit,
    /// A gaze reset happened after the last decision and `agent.gaze_reset` is `EndEpisode`: the next
    /// training decision ends the episode. Cleared by every decision and episode start (so it
    /// never needs a checkpoint: checkpoints are taken at interval starts).
    end_episode_at_next_decision: bool,
    learn_reset_frames: bool,
    /// `dictionary.frozen`: no dictionary step (eq. 7).
    frozen_dictionaries: bool,
    vergence_mask: bool,
    /// Which actions the next decision may take (`agent.vergence_mask`), all actors' actions.
    allowed: Vec<bool>,
    /// The last decision: one action index per joint, into its action set.
    actions: Vec<usize>,
    /// The environment reset the gaze after the last command: the next frame's `t-1` half is
    /// the view before the reset. Set by every command, cleared at an episode start.
    frame_spans_reset: bool,
    feature_centering: f32,
    /// The state the learner sees: the features, centred if `agent.feature_centering > 0`.
    state: Vec<f32>,
    /// The rendered views of the current iteration.
    raw: [Vec<f32>; 2],
    pipeline: Pipeline,
}

/// Everything between the rendered views and the coders' output.
#[derive(Debug)]
struct Pipeline {
    /// One filter per eye (each has its own work buffers), so the eyes whiten in parallel.
    whitening: [WhiteningFilter; 2],
    white: [Vec<f32>; 2],
    channels: Vec<Channel>,
    features: Vec<f32>,
    perception: Perception,
    has_previous_frame: bool,
    reward: RewardScale,
}

impl Pipeline {
    /// Whitens both views, then encodes every scale (and with `learn` takes its dictionary
    /// step), eyes and scales in parallel on a rayon worker ([`join`]): every result is the
    /// same as sequentially, bit for bit.
    fn perceive(
        &mut self,
        coders: &mut [SparseCoder],
        left: &[f32],
        right: &[f32],
        learn: bool,
    ) -> Result<()> {
        let ([left_filter, right_filter], [left_white, right_white]) =
            (&mut self.whitening, &mut self.white);
        let (left_done, right_done) = join(
            || left_filter.apply(left, left_white),
            || right_filter.apply(right, right_white),
        );
        left_done?;
        right_done?;
        perceive_channels(
            &mut self.channels,
            coders,
            &self.white,
            self.has_previous_frame,
            &mut self.features,
            learn,
        )?;
        let mut reward = 0.0f64;
        for (error, channel) in self.perception.errors.iter_mut().zip(&self.channels) {
            let info = &channel.info;
            *error = info.reconstruction_error;
            let error = f64::from(info.reconstruction_error);
            reward -= match self.reward {
                RewardScale::Mean => error / info.n_patches as f64,
                RewardScale::Sum => error,
            };
        }
        self.perception.reward = reward;
        Ok(())
    }
}

impl Agent {
    /// An agent for `config` with a new model (see [`Model::new`]).
    ///
    /// # Errors
    /// As [`Model::new`].
    pub fn new(config: &ValidConfig, seed: u64) -> Result<Self> {
        Self::with_model(config, Model::new(config, seed)?)
    }

    /// An agent for `config` around an existing model (from a checkpoint, or a copy for a test
    /// thread): nothing of the configuration is checked again.
    ///
    /// # Errors
    /// [`ExperimentError::Mismatch`] if the model does not fit the configuration.
    pub fn with_model(valid: &ValidConfig, model: Model) -> Result<Self> {
        model.check_fits(valid)?;
        let config = valid.config();
        let view = config.agent.view;
        let mut channels = Vec::with_capacity(config.scales.len());
        for scale in valid.scales() {
            let scale = scale.clone();
            let layout = scale.layout();
            let patches = || [scale.new_patches(), scale.new_patches()];
            channels.push(Channel {
                batch: vec![0.0; layout.dim() * scale.patch_count()],
                current: patches(),
                previous: patches(),
                info: EncodeInfo::default(),
                layout,
                scale,
            });
        }
        let n_features: usize = model.coders.iter().map(|c| c.n_features()).sum();
        let centering = config.agent.feature_centering;
        let pixels = view * view;
        let pipeline = Pipeline {
            whitening: [
                WhiteningFilter::new(valid.whitening(), view, view)?,
                WhiteningFilter::new(valid.whitening(), view, view)?,
            ],
            white: [vec![0.0; pixels], vec![0.0; pixels]],
            perception: Perception {
                errors: vec![0.0; channels.len()],
                reward: 0.0,
            },
            features: vec![0.0; n_features],
            channels,
            has_previous_frame: false,
            reward: config.agent.reward,
        };
        Ok(Self {
            joints: config.agent.joints.clone(),
            action_values: config
                .agent
                .joints
                .iter()
                .map(|&j| config.actions.of(j).to_vec())
                .collect(),
            raw: [vec![0.0; pixels], vec![0.0; pixels]],
            pipeline,
            model,
            view,
            reset_credit: config.agent.gaze_reset,
            end_episode_at_next_decision: false,
            learn_reset_frames: config.agent.learn_reset_frames,
            frozen_dictionaries: config.dictionary.frozen,
            vergence_mask: config.agent.vergence_mask,
            allowed: vec![true; config.actions_per_actor().iter().sum()],
            actions: vec![0; config.agent.joints.len()],
            frame_spans_reset: false,
            feature_centering: centering as f32,
            state: vec![0.0; n_features],
        })
    }

    /// The learned state.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The learned state, to change it in place (e.g. the learner's rates under
    /// `training.learner_annealing`).
    pub fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// Takes the learned state out of the agent.
    pub fn into_model(self) -> Model {
        self.model
    }

    /// The joints the agent has actors for, in actor order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Side of the square view (px) the agent needs rendered around the image centre.
    pub fn view(&self) -> usize {
        self.view
    }

    /// The state vector of the last perception (concatenated features of all scales).
    pub fn features(&self) -> &[f32] {
        &self.pipeline.features
    }

    /// The actions of the last [`Agent::decide`]: per joint (in the order of
    /// [`Agent::joints`]) the index of the chosen change in its action set (all zero before
    /// the first decision).
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// The last perception.
    pub fn perception(&self) -> &Perception {
        &self.pipeline.perception
    }

    /// The whitened left and right views of the last perception (`view x view` row-major).
    pub fn whitened_views(&self) -> [&[f32]; 2] {
        let [left, right] = &self.pipeline.white;
        [left, right]
    }

    /// The patch batch scale `scale` encoded in the last perception: `dim x P` column-major
    /// (patch `j` is `[dim j .. dim (j + 1)]`, laid out `[left_t, right_t, left_t-1,
    /// right_t-1]`); `None` for a scale the configuration does not have.
    pub fn patches(&self, scale: usize) -> Option<&[f32]> {
        self.pipeline
            .channels
            .get(scale)
            .map(|c| c.batch.as_slice())
    }

    /// Forgets the previous frame and the learner's pending decisions (at an interval start and
    /// after a gaze reset): the next frame is its own `t-1`, and no policy update credits a
    /// decision taken before the reset.
    pub fn begin_episode(&mut self) {
        self.pipeline.has_previous_frame = false;
        self.end_episode_at_next_decision = false;
        self.frame_spans_reset = false;
        self.model.policy.learner().begin_episode();
    }

    /// Whitens the two views, cuts the patches of every scale, encodes them and computes the
    /// state and the reward. Allocation-free.
    ///
    /// # Errors
    /// Wrong view sizes, non-finite pixels.
    pub fn perceive(&mut self, left: &[f32], right: &[f32]) -> Result<&Perception> {
        self.pipeline
            .perceive(&mut self.model.coders, left, right, false)?;
        Ok(&self.pipeline.perception)
    }

    /// Chooses the command for the last perception in `env`; in [`Mode::Train`] the policy
    /// first learns from the reward (eqs. 8-14). With `agent.feature_centering > 0` the learner
    /// sees the features minus their running mean, which [`Mode::Train`] updates first. With
    /// `agent.vergence_mask` the vergence actor chooses among the changes that keep the vergence
    /// within `env`'s [`Environment::vergence_headroom`].
    ///
    /// # Errors
    /// Non-finite features or reward.
    pub fn decide<E: Environment + ?Sized>(
        &mut self,
        env: &E,
        mode: Mode,
        rng: &mut RunRng,
    ) -> Result<EyeCommand> {
        if self.vergence_mask {
            self.restrict_vergence(env.vergence_headroom())?;
        }
        let reward = self.pipeline.perception.reward;
        let features = if self.model.feature_mean.is_empty() {
            &self.pipeline.features
        } else {
            let rho = self.feature_centering;
            let mean = &mut self.model.feature_mean;
            for ((state, &s), m) in self.state.iter_mut().zip(&self.pipeline.features).zip(mean) {
                if mode == Mode::Train {
                    *m += rho * (s - *m);
                }
                *state = s - *m;
            }
            &self.state
        };
        let random = matches!(self.model.policy, AgentPolicy::Random(_));
        let learner = self.model.policy.learner();
        let actions = match (mode, random) {
            (_, true) => learner.act(features, ActionMode::Uniform, rng)?,
            (Mode::Train, false) if self.end_episode_at_next_decision => {
                learner.step_ending_episode(features, reward, ActionMode::Sample, rng)?
            }
            (Mode::Train, false) => learner.step(features, reward, ActionMode::Sample, rng)?,
            (Mode::Test, false) => learner.act(features, ActionMode::Greedy, rng)?,
        };
        self.end_episode_at_next_decision = false;
        self.actions.copy_from_slice(actions);
        let mut command = EyeCommand::default();
        for ((joint, values), &action) in self.joints.iter().zip(&self.action_values).zip(actions) {
            let value = values[action];
            match joint {
                Joint::Pan => command.pan = value,
                Joint::Tilt => command.tilt = value,
                Joint::Vergence => command.vergence = value,
            }
        }
        Ok(command)
    }

    /// Restricts the next decision of the vergence actor to the changes within `headroom`;
    /// nothing if the world gives no headroom or no action fits in it.
    fn restrict_vergence(&mut self, headroom: Option<Bounds>) -> Result<()> {
        let Some(headroom) = headroom else {
            return Ok(());
        };
        let mut start = 0;
        let mut fits = true;
        for (joint, values) in self.joints.iter().zip(&self.action_values) {
            let allowed = &mut self.allowed[start..start + values.len()];
            for (ok, &value) in allowed.iter_mut().zip(values) {
                *ok = *joint != Joint::Vergence || headroom.contains(value);
            }
            fits &= allowed.contains(&true);
            start += values.len();
        }
        if fits {
            self.model
                .policy
                .learner()
                .restrict_next_decision(&self.allowed)?;
        }
        Ok(())
    }

    /// One dictionary-learning step of every scale from the last perception (eq. 7); none
    /// with `dictionary.frozen`.
    ///
    /// # Errors
    /// From the sparse coders (not expected after a successful perception).
    pub fn learn_dictionaries(&mut self) -> Result<()> {
        if self.frozen_dictionaries {
            return Ok(());
        }
        for coder in &mut self.model.coders {
            coder.learn()?;
        }
        Ok(())
    }

    /// Ends the iteration: this frame's patches become the next frame's `t-1` halves (a swap,
    /// no copy).
    pub fn end_iteration(&mut self) {
        for channel in &mut self.pipeline.channels {
            std::mem::swap(&mut channel.current, &mut channel.previous);
        }
        self.pipeline.has_previous_frame = true;
    }

    /// One full iteration in `env`: observe, perceive, decide (and learn in [`Mode::Train`]),
    /// act. The coders learn (unless `dictionary.frozen`) from the first frame after a gaze
    /// reset only if `agent.learn_reset_frames` (the default). After a gaze reset, `agent.gaze_reset` decides:
    /// `end_episode` makes the next training decision a [`Learner::step_ending_episode`] (the
    /// frame the reset produced is credited to the pending decisions, then a new episode
    /// starts), `new_episode` begins a new episode at once, `continue` does nothing.
    ///
    /// # Errors
    /// From the environment, the preprocessing, the coders or the learner.
    pub fn iterate<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        mode: Mode,
        rng: &mut RunRng,
    ) -> Result<IterationReport> {
        let [left, right] = &mut self.raw;
        env.observe(left, right)?;
        // The dictionary step needs only this frame's code, and the decision only the features
        // and the reward, so each scale learns right after its encode (in parallel with the
        // other scales) instead of after the decision: the same arithmetic in another order.
        let learn = mode == Mode::Train
            && !self.frozen_dictionaries
            && (self.learn_reset_frames || !self.frame_spans_reset);
        self.pipeline
            .perceive(&mut self.model.coders, &self.raw[0], &self.raw[1], learn)?;
        let command = self.decide(env, mode, rng)?;
        self.end_iteration();
        let gaze_reset = env.act(command)?;
        self.frame_spans_reset = gaze_reset;
        if gaze_reset {
            match self.reset_credit {
                GazeResetCredit::EndEpisode => self.end_episode_at_next_decision = true,
                GazeResetCredit::Continue => {}
                GazeResetCredit::NewEpisode => self.begin_episode(),
            }
        }
        Ok(IterationReport {
            command,
            gaze_reset,
        })
    }
}

/// What [`Agent::iterate`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationReport {
    /// The command sent to the environment.
    pub command: EyeCommand,
    /// Whether the environment reset the gaze.
    pub gaze_reset: bool,
}
