//! The experiment configuration: every number of the paper, with the paper's default.
//!
//! A configuration is a TOML file whose sections map onto the checked parameter types of the
//! crates (`[world]` onto [`aec_icub::WorldParams`], `[learner]` onto [`aec_nac::NacParams`], ...),
//! so a bad value in a file gives the same typed error as in code, with the key named. Every key
//! is optional: a missing key takes the paper's value, so a preset only lists what it changes.
//! Unknown keys are errors. `configs/paper.toml` lists every key with its paper section.

use std::path::{Path, PathBuf};

use aec_icub::{TrainingDrawParams, TrainingDrawValidParams, WorldParams, WorldValidParams};
use aec_nac::{NacParams, NacValidParams};
use aec_sparse::{GaborInit, SparseCoderParams, SparseCoderValidParams};
use aec_whiten::{Scale, ScaleParams, WhiteningParams, WhiteningValidParams};
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, InvalidValue};

/// Largest `training.iterations` (10^12: about three years of training at 0.1 ms an iteration).
pub const MAX_ITERATIONS: u64 = 1_000_000_000_000;
/// Largest `training.test_points`.
pub const MAX_TEST_POINTS: u64 = 10_000;
/// Largest entry of `testing.velocity_fractions`: a test velocity at most 100 times the
/// fastest of training (the paper's largest fraction is 1).
pub const MAX_VELOCITY_FRACTION: f64 = 100.0;
/// Largest `testing.iterations` (the paper's trials have 10; a trial of 10^4 takes seconds,
/// a test point of 216 such trials about an hour).
pub const MAX_TEST_ITERATIONS: u64 = 10_000;
/// Largest configuration file (1 MiB; `configs/paper.toml`, every key with its comment, is
/// about 10 KiB). The TOML parser takes about 100 bytes a byte on nested input.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Most scales (`[[scales]]` entries, one sparse coder each) a configuration and a checkpoint
/// may have.
pub const MAX_SCALES: usize = 16;
/// Largest `textures.size` (px): a 16384 x 16384 texture takes 1 GiB; the memory check
/// ([`ExperimentConfig::check_memory`]) bounds the whole set.
pub const MAX_TEXTURE_SIZE: usize = 16_384;

/// The whole configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Length of training, intervals, test points, checkpoints and metrics (section 2.6).
    pub training: TrainingConfig,
    /// The testing protocol (section 3).
    pub testing: TestingConfig,
    /// Where the stimulus textures come from.
    pub textures: TextureConfig,
    /// The eye rig, the stimulus and the background (sections 2.2, 2.6).
    pub world: WorldParams,
    /// The draws at the start of every training interval (section 2.6).
    pub draw: TrainingDrawParams,
    /// The whitening/low-pass filter (section 2.3).
    pub whitening: WhiteningParams,
    /// The scales, coarse first (section 2.3); one entry = the "no fine scale" ablation.
    pub scales: Vec<ScaleConfig>,
    /// Initialisation of the dictionaries (section 2.4).
    pub dictionary: DictionaryConfig,
    /// Matching pursuit and dictionary learning (section 2.4).
    pub sparse: SparseCoderParams,
    /// The natural actor-critic (section 2.5).
    pub learner: NacParams,
    /// The action sets of the actors (section 2.5; "CAS" drops +-0.5).
    pub actions: ActionSets,
    /// Which joints are learned and by what policy (controls and ablations).
    pub agent: AgentConfig,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        Self {
            training: TrainingConfig::default(),
            testing: TestingConfig::default(),
            textures: TextureConfig::default(),
            world: WorldParams::default(),
            draw: TrainingDrawParams::default(),
            whitening: WhiteningParams::default(),
            scales: vec![ScaleConfig::coarse(), ScaleConfig::fine()],
            dictionary: DictionaryConfig::default(),
            sparse: SparseCoderParams::default(),
            learner: NacParams::default(),
            actions: ActionSets::default(),
            agent: AgentConfig::default(),
        }
    }
}

/// Training length and bookkeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainingConfig {
    /// Training iterations of 0.1 s. Paper: 5 x 10^5.
    pub iterations: u64,
    /// Iterations per interval (a new texture, distances and velocities). Paper: 40.
    pub interval: u64,
    /// Test points evenly spaced over training, plus one before training. Paper: 10.
    pub test_points: u64,
    /// A checkpoint every this many iterations (a multiple of `metrics_window`).
    pub checkpoint_every: u64,
    /// Training metrics are averaged over windows of this many iterations (a multiple of
    /// `interval`).
    pub metrics_window: u64,
    /// Lowers the learner's rates late in training (ours; `None`, the default, keeps the
    /// paper's constant rates).
    pub learner_annealing: Option<LearnerAnnealing>,
    /// Whether a continued run ([`crate::continuation`]) starts with a new learner (weights
    /// from `learner/init` of the run's seed, as a new run draws them) instead of the source's:
    /// the dictionaries and the feature mean still come from the source. Ours, for the recovery
    /// experiment of Klimmasch et al. (2021), which does not say whether its RL weights were
    /// reset. No effect on a run that is not continued. Default `false`, then not written.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub fresh_learner: bool,
}

/// A linear annealing schedule of the learner's critic, natural-gradient and actor rates
/// (`alpha`, `beta`, `eta` of eqs. 10, 13, 14; the average-reward rate `xi` stays): the
/// configured rates until iteration `start`, then a straight line to `final_scale` times them at
/// iteration `training.iterations`. Not in the paper; `training.learner_annealing = { start =
/// 250000, final_scale = 0.1 }` for instance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerAnnealing {
    /// Training iteration at which the rates start to fall (below `training.iterations`).
    pub start: u64,
    /// Factor on the rates at the end of training, in `(0, 1]`.
    pub final_scale: f64,
}

impl LearnerAnnealing {
    /// The factor on the rates for the decision taken at `iteration` of `iterations`.
    pub fn scale_at(&self, iteration: u64, iterations: u64) -> f64 {
        if iteration <= self.start || iterations <= self.start {
            return 1.0;
        }
        let progress =
            ((iteration - self.start) as f64 / (iterations - self.start) as f64).min(1.0);
        1.0 + (self.final_scale - 1.0) * progress
    }
}

impl Default for TrainingConfig {
    fn default() -> Self {
        Self {
            iterations: 500_000,
            interval: 40,
            test_points: 10,
            checkpoint_every: 10_000,
            metrics_window: 1_000,
            learner_annealing: None,
            fresh_learner: false,
        }
    }
}

/// The testing protocol of section 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TestingConfig {
    /// Test stimulus velocities as fractions of the maximum training velocity of each direction;
    /// each fraction is used with both signs. Paper: {0.1, 0.5, 1} (6 values per direction).
    pub velocity_fractions: Vec<f64>,
    /// Iterations per trial; errors are taken at the last one. Paper: 10.
    pub iterations: u64,
    /// Seed of the trials' initial distances, the same at every test point and for every run.
    pub seed: u64,
    /// Test only this many textures (`None`: all test textures). For quick checks.
    pub max_textures: Option<usize>,
}

impl Default for TestingConfig {
    fn default() -> Self {
        Self {
            velocity_fractions: vec![0.1, 0.5, 1.0],
            iterations: 10,
            seed: 20_190_049,
            max_textures: None,
        }
    }
}

/// Where stimulus textures come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TextureConfig {
    /// `None`: the embedded procedural "man-made" dead-leaves textures (nothing to download).
    /// A folder of PNG/JPEG images otherwise, split into disjoint training and test sets. An
    /// empty path (`folder = ""`) is read as `None`, so that a layer (an evaluation's overrides,
    /// a study condition) can switch a folder back to the procedural textures.
    pub folder: Option<PathBuf>,
    /// Training textures. Paper: 100.
    pub train: usize,
    /// Test textures, disjoint from the training ones. Paper: 50.
    pub test: usize,
    /// Side of the square textures (px). Paper: 600.
    pub size: usize,
    /// Seed of the procedural textures and of the folder split. It is not the run seed, so
    /// runs with different seeds train and test on the same images.
    pub seed: u64,
}

impl TextureConfig {
    /// `folder = ""` is no folder: the procedural textures.
    fn drop_empty_folder(&mut self) {
        if self
            .folder
            .as_ref()
            .is_some_and(|f| f.as_os_str().is_empty())
        {
            self.folder = None;
        }
    }
}

impl Default for TextureConfig {
    fn default() -> Self {
        Self {
            folder: None,
            train: 100,
            test: 50,
            size: 600,
            seed: 600,
        }
    }
}

/// One scale: its window and patches (aec-whiten) and its dictionary size (aec-sparse).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleConfig {
    /// Name used in metrics and figures ("coarse", "fine").
    pub name: String,
    /// Side of the window cut from the image centre (px).
    pub window: usize,
    /// Gaussian-pyramid reductions of the window (each halves it).
    pub reductions: u32,
    /// Side of the square patches (px).
    pub patch: usize,
    /// Distance between patch origins (px).
    pub stride: usize,
    /// Atoms in the dictionary. Paper: 600.
    pub atoms: usize,
}

impl ScaleConfig {
    /// The paper's coarse scale: 128 px window reduced twice, 8 px patches every 4 px, 600 atoms.
    pub fn coarse() -> Self {
        Self::from_params("coarse", ScaleParams::coarse(), 600)
    }

    /// The paper's fine scale: 64 px window, 8 px patches every 4 px, 600 atoms.
    pub fn fine() -> Self {
        Self::from_params("fine", ScaleParams::fine(), 600)
    }

    fn from_params(name: &str, p: ScaleParams, atoms: usize) -> Self {
        Self {
            name: name.to_owned(),
            window: p.window,
            reductions: p.reductions,
            patch: p.patch,
            stride: p.stride,
            atoms,
        }
    }

    /// The aec-whiten parameters of this scale.
    pub fn params(&self) -> ScaleParams {
        ScaleParams {
            window: self.window,
            reductions: self.reductions,
            patch: self.patch,
            stride: self.stride,
        }
    }
}

/// How dictionaries are initialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DictionaryConfig {
    /// `gabor` (the paper) or `white_noise` (the control of the Supplementary Material).
    pub init: DictionaryInitKind,
    /// Ranges of the random Gabor sub-fields (eqs. 3-6); `subfields` and `side` are set from the
    /// scale.
    pub gabor: GaborInit,
    /// Whether the dictionaries are frozen (ours, for the "critical period over" variant of
    /// Klimmasch et al. 2021's recovery experiment): no dictionary step (eq. 7) is taken, the
    /// sparse codes, features and reward are computed as always. Default `false`; a
    /// configuration that keeps it writes no `frozen` key, so a default run's files stay what
    /// they were before the key existed. (`sparse.learning_rate = 0` is refused: eq. 7 needs
    /// `eta > 0`.)
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub frozen: bool,
}

impl Default for DictionaryConfig {
    fn default() -> Self {
        Self {
            init: DictionaryInitKind::Gabor,
            gabor: GaborInit::default(),
            frozen: false,
        }
    }
}

/// Initialisation of the atoms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DictionaryInitKind {
    /// Independent random Gabor sub-fields (eqs. 3-6).
    Gabor,
    /// Gaussian white noise.
    WhiteNoise,
}

/// The action sets of the three actors (section 2.5). Pan and tilt actions change the joint
/// velocity (deg/s per iteration, times the rig's gain), vergence actions the angle (deg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActionSets {
    /// Pan actions.
    pub pan: Vec<f64>,
    /// Tilt actions.
    pub tilt: Vec<f64>,
    /// Vergence actions.
    pub vergence: Vec<f64>,
}

/// The paper's standard action set `{-16, -8, -4, -2, -1, -0.5, 0, 0.5, 1, 2, 4, 8, 16}`.
pub const STANDARD_ACTIONS: [f64; 13] = [
    -16.0, -8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0,
];

impl Default for ActionSets {
    fn default() -> Self {
        Self {
            pan: STANDARD_ACTIONS.to_vec(),
            tilt: STANDARD_ACTIONS.to_vec(),
            vergence: STANDARD_ACTIONS.to_vec(),
        }
    }
}

impl ActionSets {
    /// The action set of one joint.
    pub fn of(&self, joint: Joint) -> &[f64] {
        match joint {
            Joint::Pan => &self.pan,
            Joint::Tilt => &self.tilt,
            Joint::Vergence => &self.vergence,
        }
    }
}

/// A controllable joint of the eye rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joint {
    /// Common horizontal eye velocity (version).
    Pan,
    /// Common vertical eye velocity.
    Tilt,
    /// The angle between the lines of sight.
    Vergence,
}

impl Joint {
    /// All joints, in the order of the actors.
    pub const ALL: [Joint; 3] = [Joint::Pan, Joint::Tilt, Joint::Vergence];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Joint::Pan => "pan",
            Joint::Tilt => "tilt",
            Joint::Vergence => "vergence",
        }
    }
}

/// Which joints are learned and how actions are chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentConfig {
    /// How actions are chosen: `nac` (the natural actor-critic) or `random` (the control of
    /// Figure 3A: uniform actions; the sparse coders still learn).
    pub policy: PolicyKind,
    /// The joints with an actor; the others stay still. Paper: all three. Vergence-only:
    /// `["vergence"]` (with the stimulus velocities drawn as zero).
    pub joints: Vec<Joint>,
    /// Side of the square region rendered and whitened around the image centre: the largest
    /// window plus the whitening filter's margin on both sides.
    pub view: usize,
    /// How the learner treats a gaze reset (a joint left its range; ours, the paper does not
    /// say): `end_episode` (default) credits the decisions still waiting for credit with the
    /// first frame after the reset, whose `t-1` half is the view before it, then starts a new
    /// episode; `continue` lets the delayed updates run across the reset; `new_episode` credits
    /// nothing across it. See `docs/agent.md` for what each does to the learned policy.
    /// Interval starts, which the agent does not cause, always begin a new episode.
    pub gaze_reset: GazeResetCredit,
    /// Update delay of each joint's actor (ours). Default: pan and tilt 1, vergence not given.
    /// A joint not given takes `learner.update_delay` (the paper's single delay, 2), which the
    /// critic always keeps. An eye acceleration shows fully in the very next frame pair, a
    /// vergence change only in the pair after it (see `docs/agent.md`).
    pub actor_delays: ActorDelays,
    /// How the reconstruction errors make the reward `r = -sum_S e_S`: `mean` (default) takes
    /// `e_S = E_S / |p_S|`, the mean normalised error per patch of scale `S`; `sum` takes eq. 2
    /// literally, `e_S = E_S`, which is 49 resp. 225 times larger (see `docs/agent.md`: with the
    /// paper's learning rates the summed reward drives the policy to determinism within a few
    /// hundred iterations).
    pub reward: RewardScale,
    /// Rate `rho` of the running mean `m <- m + rho (s - m)` of the state vector, which the
    /// learner then sees centred, `s - m` (updated in training only). Default `0.001` (ours);
    /// `0` gives the learner `s` itself as in the paper. The features are mean squared
    /// coefficients, all positive with a large common part; without centring the linear
    /// learner settles on "keep still" or "reset" (see `docs/agent.md`).
    pub feature_centering: f64,
    /// Whether the sparse coders learn (eq. 7) from the first frame after a gaze reset (ours,
    /// the paper does not say). That frame pairs the new view (`t`) with the view before the
    /// reset (`t-1`): no object moves like that. `true` (default) learns from every frame;
    /// `false` skips it, as vision is suppressed across a saccade. With `true` a seed that
    /// resets often teaches its coders to encode such pairs, which can make resets cheap
    /// (`docs/agent.md`).
    pub learn_reset_frames: bool,
    /// Whether the vergence actor chooses only vergence changes that keep the vergence within
    /// its joint range (ours; the eye muscles sense the vergence). `false` (the paper): every
    /// action can be chosen, and one that leaves the range resets the gaze to a random
    /// fixation, which some seeds learn to use as a lottery (`docs/agent.md`). With `true` the
    /// softmax is taken over the allowed actions (`NaturalActorCritic::restrict_next_decision`)
    /// in training and testing; pan and tilt are not restricted.
    pub vergence_mask: bool,
}

/// Per-joint actor update delays (`agent.actor_delays`); `None` takes `learner.update_delay`.
/// Default (ours): pan and tilt 1, vergence `None`; a table that gives only some joints keeps
/// these defaults for the others. The paper's single delay: `{ pan = 2, tilt = 2 }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorDelays {
    /// Delay of the pan actor.
    pub pan: Option<usize>,
    /// Delay of the tilt actor.
    pub tilt: Option<usize>,
    /// Delay of the vergence actor.
    pub vergence: Option<usize>,
}

impl Default for ActorDelays {
    fn default() -> Self {
        Self {
            pan: Some(1),
            tilt: Some(1),
            vergence: None,
        }
    }
}

impl ActorDelays {
    /// The delay of `joint`'s actor, `default` when not given.
    pub fn of(&self, joint: Joint, default: usize) -> usize {
        match joint {
            Joint::Pan => self.pan,
            Joint::Tilt => self.tilt,
            Joint::Vergence => self.vergence,
        }
        .unwrap_or(default)
    }
}

/// How the learner treats a gaze reset (`agent.gaze_reset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GazeResetCredit {
    /// The decisions still waiting for credit at the reset are credited with the first frame
    /// after it (`t`: the new view, `t-1`: the view before the reset) and its value; then a new
    /// episode starts. With the update delay `d = 2` this is the rule under which the decision
    /// that left the range answers for the reset itself rather than for the randomly re-drawn
    /// gaze two frames later.
    EndEpisode,
    /// The reset is not an episode boundary: the delayed updates run across it (the decision
    /// that left the range is credited, `d` iterations later, with the re-drawn fixation).
    Continue,
    /// A new episode starts at the reset: nothing is credited across it (the decisions that
    /// left the range are never credited).
    NewEpisode,
}

/// How per-scale reconstruction errors are scaled into the reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardScale {
    /// `e_S = E_S / |p_S|`: the mean over the scale's patches of eq. 2's normalised error.
    Mean,
    /// `e_S = E_S`: eq. 2 as printed, a sum over patches.
    Sum,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            policy: PolicyKind::Nac,
            joints: Joint::ALL.to_vec(),
            view: 128 + 2 * aec_whiten::RECOMMENDED_MARGIN,
            gaze_reset: GazeResetCredit::EndEpisode,
            actor_delays: ActorDelays::default(),
            reward: RewardScale::Mean,
            feature_centering: 0.001,
            learn_reset_frames: true,
            vergence_mask: true,
        }
    }
}

/// The policy of the agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// Natural actor-critic (section 2.5).
    Nac,
    /// Uniformly random actions from the same action sets (control).
    Random,
}

impl ExperimentConfig {
    /// The paper's model shrunk to run in about a second: 3 training and 1 test texture of
    /// 128 x 128 px, 40 atoms per scale, 160 iterations in intervals of 20 (metrics every 20,
    /// a checkpoint every 40), test points before and at the end with 8 trials of 3 iterations
    /// (velocity fractions `{+-1}^3`). For tests and smoke runs of the machinery; it learns
    /// nothing worth measuring.
    pub fn tiny() -> Self {
        let mut config = Self::default();
        config.textures.train = 3;
        config.textures.test = 1;
        config.textures.size = 128;
        for scale in &mut config.scales {
            scale.atoms = 40;
        }
        config.training.iterations = 160;
        config.training.interval = 20;
        config.training.metrics_window = 20;
        config.training.checkpoint_every = 40;
        config.training.test_points = 1;
        config.testing.velocity_fractions = vec![1.0];
        config.testing.iterations = 3;
        config
    }

    /// The names [`ExperimentConfig::preset`] knows.
    pub const PRESETS: [&'static str; 2] = ["paper", "tiny"];

    /// A configuration built into the library by name: `paper` (every value the paper's
    /// default) or `tiny` ([`ExperimentConfig::tiny`]). `aec config --preset NAME` prints one.
    ///
    /// # Errors
    /// [`ConfigError::UnknownPreset`].
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "paper" => Ok(Self::default()),
            "tiny" => Ok(Self::tiny()),
            _ => Err(ConfigError::UnknownPreset {
                name: name.to_owned(),
            }),
        }
    }

    /// This configuration with `key=value` changes laid over it in order (see
    /// [`assignment_layer`]), checked: what `aec config --set`, `aec study run --set` and the
    /// Python environment's overrides do. `origin` names the changes in errors.
    ///
    /// # Errors
    /// [`ConfigError::Assignment`] for a change that is not `key=value`, the errors of
    /// [`ExperimentConfig::from_table`] for a key that does not exist or a value out of range.
    pub fn with_assignments<S: AsRef<str>>(
        &self,
        assignments: &[S],
        origin: &str,
    ) -> Result<ValidConfig, ConfigError> {
        let mut table = self.to_table()?;
        for assignment in assignments {
            merge_layer(&mut table, &assignment_layer(assignment.as_ref())?);
        }
        Self::from_table(table, origin)
    }

    /// The number of actions of each actor, in the order of `agent.joints`.
    pub fn actions_per_actor(&self) -> Vec<usize> {
        self.agent
            .joints
            .iter()
            .map(|&j| self.actions.of(j).len())
            .collect()
    }

    /// Parses and checks a configuration from TOML text; `origin` names the source in errors.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] (syntax, unknown key, wrong type; the message names the key and
    /// line) or [`ConfigError::Invalid`] (a value out of range, naming the key).
    pub fn from_toml(text: &str, origin: &str) -> Result<ValidConfig, ConfigError> {
        Self::parse_toml(text, origin)?.check()
    }

    /// Parses a configuration from TOML text without checking its values (for a caller that
    /// changes some before [`ExperimentConfig::check`]); `origin` names the source in errors.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] (syntax, unknown key, wrong type).
    pub fn parse_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut config: Self = toml::from_str(text).map_err(|source| ConfigError::Parse {
            origin: origin.to_owned(),
            source: Box::new(source),
        })?;
        config.textures.drop_empty_folder();
        Ok(config)
    }

    /// Reads, parses and checks a configuration file.
    ///
    /// # Errors
    /// Those of [`ExperimentConfig::read`] and of [`ExperimentConfig::check`].
    pub fn load(path: &Path) -> Result<ValidConfig, ConfigError> {
        Self::read(path)?.check()
    }

    /// Reads and parses a configuration file without checking its values (for a caller that
    /// changes some before [`ExperimentConfig::check`]).
    ///
    /// A relative `textures.folder` is taken relative to the file's directory and made absolute,
    /// so the resolved configuration a run stores works from any working directory.
    ///
    /// # Errors
    /// [`ConfigError::Read`], [`ConfigError::TooLarge`] or [`ConfigError::Parse`].
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = read_config_text(path)?;
        let mut config = Self::parse_toml(&text, &path.display().to_string())?;
        if let Some(folder) = &config.textures.folder {
            config.textures.folder = Some(absolute_folder(path, folder)?);
        }
        Ok(config)
    }

    /// Builds a configuration from layers merged with [`merge_layer`] (a study's base, presets
    /// and overrides); missing keys take the paper's values. `origin` names the layers in errors.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] (a key of the wrong type) or [`ConfigError::Invalid`].
    pub fn from_table(table: toml::Table, origin: &str) -> Result<ValidConfig, ConfigError> {
        let mut config: Self =
            toml::Value::Table(table)
                .try_into()
                .map_err(|source: toml::de::Error| ConfigError::Parse {
                    origin: origin.to_owned(),
                    source: Box::new(source),
                })?;
        config.textures.drop_empty_folder();
        config.check()
    }

    /// The configuration as a TOML table, every value written out (the first layer of an
    /// evaluation: the trained run's configuration).
    ///
    /// # Errors
    /// [`ConfigError::Serialize`] (not expected for a valid configuration).
    pub fn to_table(&self) -> Result<toml::Table, ConfigError> {
        toml::Table::try_from(self).map_err(|source| ConfigError::Serialize { source })
    }

    /// The keys (dotted TOML paths, `scales[1].atoms`) whose values differ between `self` and
    /// `other`; empty when they are the same.
    ///
    /// # Errors
    /// [`ConfigError::Serialize`] (not expected for valid configurations).
    pub fn changed_keys(&self, other: &Self) -> Result<Vec<String>, ConfigError> {
        Ok(table_diff(&self.to_table()?, &other.to_table()?))
    }

    /// The configuration as TOML, every value written out (the run's `config.toml`).
    ///
    /// # Errors
    /// [`ConfigError::Serialize`] (not expected for a valid configuration).
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string_pretty(self).map_err(|source| ConfigError::Serialize { source })
    }

    /// Checks every value, and that the sections fit together, and returns the configuration
    /// with the checked parameters of every crate it configures: what the agent, the worlds and
    /// the protocols are built from, so that nothing is checked twice.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key, with the crate's own error as the reason where
    /// a section is a crate's parameters.
    pub fn check(&self) -> Result<ValidConfig, ConfigError> {
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.to_owned(),
            reason: InvalidValue::Rule(message),
        };
        fn section(key: &str, reason: impl Into<InvalidValue>) -> ConfigError {
            ConfigError::Invalid {
                key: key.to_owned(),
                reason: reason.into(),
            }
        }
        let t = &self.training;
        if t.interval == 0 {
            return Err(invalid("training.interval", "must be at least 1".into()));
        }
        if t.metrics_window == 0 || !t.metrics_window.is_multiple_of(t.interval) {
            return Err(invalid(
                "training.metrics_window",
                format!(
                    "must be a positive multiple of training.interval ({}), got {}",
                    t.interval, t.metrics_window
                ),
            ));
        }
        if t.checkpoint_every == 0 || !t.checkpoint_every.is_multiple_of(t.metrics_window) {
            return Err(invalid(
                "training.checkpoint_every",
                format!(
                    "must be a positive multiple of training.metrics_window ({}), got {}",
                    t.metrics_window, t.checkpoint_every
                ),
            ));
        }
        if t.iterations > MAX_ITERATIONS {
            return Err(invalid(
                "training.iterations",
                format!("must be at most {MAX_ITERATIONS}, got {}", t.iterations),
            ));
        }
        if !t.iterations.is_multiple_of(t.interval) {
            let below = t.iterations / t.interval * t.interval;
            return Err(invalid(
                "training.iterations",
                format!(
                    "must be a whole number of intervals (training.interval = {}), got {}: use \
                     {below} or {}",
                    t.interval,
                    t.iterations,
                    below + t.interval
                ),
            ));
        }
        if t.test_points > MAX_TEST_POINTS {
            return Err(invalid(
                "training.test_points",
                format!("must be at most {MAX_TEST_POINTS}, got {}", t.test_points),
            ));
        }
        if let Some(annealing) = t.learner_annealing {
            if annealing.start >= t.iterations {
                return Err(invalid(
                    "training.learner_annealing.start",
                    format!(
                        "must be below training.iterations ({}), got {}",
                        t.iterations, annealing.start
                    ),
                ));
            }
            let scale = annealing.final_scale;
            if !(scale > 0.0 && scale <= 1.0) {
                return Err(invalid(
                    "training.learner_annealing.final_scale",
                    format!("must be in (0, 1], got {scale}"),
                ));
            }
        }
        if !(1..=MAX_TEST_ITERATIONS).contains(&self.testing.iterations) {
            return Err(invalid(
                "testing.iterations",
                format!(
                    "must lie in [1, {MAX_TEST_ITERATIONS}], got {}",
                    self.testing.iterations
                ),
            ));
        }
        let rho = self.agent.feature_centering;
        if !(0.0..=1.0).contains(&rho) {
            return Err(invalid(
                "agent.feature_centering",
                format!("must lie in [0, 1], got {rho}"),
            ));
        }
        for joint in Joint::ALL {
            let d = self.agent.actor_delays.of(joint, 0);
            if d > aec_nac::MAX_UPDATE_DELAY {
                return Err(invalid(
                    &format!("agent.actor_delays.{}", joint.name()),
                    format!("must be <= {}, got {d}", aec_nac::MAX_UPDATE_DELAY),
                ));
            }
        }
        if let Some(f) = self
            .testing
            .velocity_fractions
            .iter()
            .find(|f| !(0.0..=MAX_VELOCITY_FRACTION).contains(*f))
        {
            return Err(invalid(
                "testing.velocity_fractions",
                format!("must lie in [0, {MAX_VELOCITY_FRACTION}], got {f}"),
            ));
        }
        // The trials' velocities are the fractions times the largest training velocity of
        // each direction (`testing::test_trials`): each must be a number the world can take.
        for (range, name) in [
            (
                self.draw.azimuth_velocity_range,
                "draw.azimuth_velocity_range",
            ),
            (
                self.draw.elevation_velocity_range,
                "draw.elevation_velocity_range",
            ),
            (self.draw.depth_velocity_range, "draw.depth_velocity_range"),
        ] {
            let largest = range.min.abs().max(range.max.abs());
            if let Some(f) = self
                .testing
                .velocity_fractions
                .iter()
                .find(|f| !(*f * largest).is_finite())
            {
                return Err(invalid(
                    "testing.velocity_fractions",
                    format!(
                        "{f} times the largest velocity of {name} ({largest}) is not a finite \
                         velocity"
                    ),
                ));
            }
        }
        if self.testing.velocity_fractions.is_empty() {
            return Err(invalid(
                "testing.velocity_fractions",
                "needs at least one fraction (the paper's: [0.1, 0.5, 1.0])".into(),
            ));
        }
        if self.testing.max_textures == Some(0) {
            return Err(invalid(
                "testing.max_textures",
                "must be at least 1 (or left out: every test texture)".into(),
            ));
        }
        if self.textures.train == 0 {
            return Err(invalid(
                "textures.train",
                "need at least one training texture".into(),
            ));
        }
        if self.textures.test == 0 {
            return Err(invalid(
                "textures.test",
                "need at least one test texture (every run tests before training)".into(),
            ));
        }
        if !(16..=MAX_TEXTURE_SIZE).contains(&self.textures.size) {
            return Err(invalid(
                "textures.size",
                format!(
                    "must lie in [16, {MAX_TEXTURE_SIZE}] px, got {}",
                    self.textures.size
                ),
            ));
        }
        let world = self.world.check().map_err(|e| section("world", e))?;
        let draw = self.draw.check().map_err(|e| section("draw", e))?;
        let whitening = self
            .whitening
            .check()
            .map_err(|e| section("whitening", e))?;
        self.check_derived(&world)?;
        let rig = world.rig();
        if self.agent.view == 0 || self.agent.view > rig.width() || self.agent.view > rig.height() {
            return Err(invalid(
                "agent.view",
                format!(
                    "must fit the {} x {} frame, got {}",
                    rig.width(),
                    rig.height(),
                    self.agent.view
                ),
            ));
        }
        // The whitening filter for the view needs nothing beyond its checked parameters and a
        // view that is not empty (checked above): it is built with the agent, not here, where
        // it would allocate 16 bytes a pixel of a view that only check_memory bounds.
        if self.scales.is_empty() {
            return Err(invalid("scales", "need at least one scale".into()));
        }
        if self.scales.len() > MAX_SCALES {
            return Err(invalid(
                "scales",
                format!("at most {MAX_SCALES} scales, got {}", self.scales.len()),
            ));
        }
        let mut scales = Vec::with_capacity(self.scales.len());
        for (i, scale) in self.scales.iter().enumerate() {
            let key = format!("scales[{i}] ({})", scale.name);
            scales.push(
                scale
                    .params()
                    .check(self.agent.view, self.agent.view)
                    .map_err(|e| section(&key, e))?,
            );
            if scale.atoms == 0 {
                return Err(invalid(
                    &format!("{key}.atoms"),
                    "must be at least 1".into(),
                ));
            }
            if self.sparse.atoms_per_patch > scale.atoms {
                return Err(invalid(
                    "sparse.atoms_per_patch",
                    format!(
                        "{} exceeds the {} atoms of scale {}",
                        self.sparse.atoms_per_patch, scale.atoms, scale.name
                    ),
                ));
            }
        }
        let sparse = self.sparse.check().map_err(|e| section("sparse", e))?;
        let learner = self.learner.check().map_err(|e| section("learner", e))?;
        if self.agent.joints.is_empty() {
            return Err(invalid("agent.joints", "need at least one joint".into()));
        }
        for (i, joint) in self.agent.joints.iter().enumerate() {
            if self.agent.joints[..i].contains(joint) {
                return Err(invalid(
                    "agent.joints",
                    format!("{} is listed twice", joint.name()),
                ));
            }
        }
        for joint in Joint::ALL {
            let set = self.actions.of(joint);
            let key = format!("actions.{}", joint.name());
            if set.is_empty() {
                return Err(invalid(&key, "needs at least one action".into()));
            }
            if let Some(a) = set.iter().find(|a| !a.is_finite()) {
                return Err(invalid(&key, format!("actions must be finite, got {a}")));
            }
        }
        Ok(ValidConfig {
            config: self.clone(),
            world,
            draw,
            whitening,
            scales,
            sparse,
            learner,
        })
    }
}

impl ExperimentConfig {
    /// Checks what the protocols derive from several sections, which no section's own check
    /// sees and which would otherwise fail at the first interval or test trial, when the run
    /// directory exists already (issue 28 item 12). Every interval and test trial starts the
    /// stimulus centred (azimuth and elevation 0) at a distance from `draw.distance_range`,
    /// with the eyes fixating straight ahead a distance from `draw.fixation_range`; each
    /// iteration moves the stimulus by its velocity times `world.rig.iteration_s` and reflects
    /// it at the stimulus ranges, so an interval or a trial of any length stays inside them and
    /// one iteration's move is what must stay finite. The eyes' velocities need no bound here:
    /// a joint whose velocity is not finite is out of range, and the gaze resets.
    fn check_derived(&self, world: &WorldValidParams) -> Result<(), ConfigError> {
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            key: key.to_owned(),
            reason: InvalidValue::Rule(message),
        };
        let stimulus = world.stimulus();
        let rig = world.rig();
        for (range, key) in [
            (
                stimulus.azimuth_range_deg(),
                "world.stimulus.azimuth_range_deg",
            ),
            (
                stimulus.elevation_range_deg(),
                "world.stimulus.elevation_range_deg",
            ),
        ] {
            if !range.contains(0.0) {
                return Err(invalid(
                    key,
                    format!(
                        "must contain 0 (every interval and test trial starts the stimulus \
                         centred), got [{}, {}]",
                        range.min, range.max
                    ),
                ));
            }
        }
        let distances = stimulus.distance_range();
        let drawn = self.draw.distance_range;
        if !(distances.contains(drawn.min) && distances.contains(drawn.max)) {
            return Err(invalid(
                "draw.distance_range",
                format!(
                    "[{}, {}] m must lie within world.stimulus.distance_range [{}, {}] m",
                    drawn.min, drawn.max, distances.min, distances.max
                ),
            ));
        }
        let fixation = self.draw.fixation_range;
        let vergence = rig.vergence_range_deg();
        let needed = [fixation.max, fixation.min]
            .map(|d| aec_icub::fixation_vergence_deg(rig.baseline(), d));
        if !needed.iter().all(|v| vergence.contains(*v)) {
            return Err(invalid(
                "draw.fixation_range",
                format!(
                    "fixating [{}, {}] m needs a vergence of [{:.3}, {:.3}] deg, outside \
                     world.rig.vergence_range_deg [{}, {}]",
                    fixation.min, fixation.max, needed[0], needed[1], vergence.min, vergence.max
                ),
            ));
        }
        // The fastest velocity of a direction is that of training or of the largest test
        // fraction; a step adds it times the iteration to a position, and the reflection
        // subtracts the range's bound and folds by twice its width: 4 x the largest bound plus
        // the step bounds every value it computes.
        let fraction = self
            .testing
            .velocity_fractions
            .iter()
            .fold(1.0_f64, |a, &f| a.max(f));
        let dt = rig.iteration_s();
        for (velocities, key, positions) in [
            (
                self.draw.azimuth_velocity_range,
                "draw.azimuth_velocity_range",
                stimulus.azimuth_range_deg(),
            ),
            (
                self.draw.elevation_velocity_range,
                "draw.elevation_velocity_range",
                stimulus.elevation_range_deg(),
            ),
            (
                self.draw.depth_velocity_range,
                "draw.depth_velocity_range",
                stimulus.distance_range(),
            ),
        ] {
            if !velocities.width().is_finite() {
                return Err(invalid(
                    key,
                    format!(
                        "[{}, {}] is too wide to draw from (max - min is not a finite number)",
                        velocities.min, velocities.max
                    ),
                ));
            }
            let fastest = velocities.min.abs().max(velocities.max.abs()) * fraction;
            let bound = positions.min.abs().max(positions.max.abs());
            if !(4.0 * bound + fastest * dt).is_finite() {
                return Err(invalid(
                    key,
                    format!(
                        "a velocity of {fastest:e} for world.rig.iteration_s = {dt:e} s moves \
                         the stimulus to no finite position"
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A configuration whose every value has been checked ([`ExperimentConfig::check`]), with the
/// checked parameters of the crates it configures. The agent, the worlds and the protocols are
/// built from it, and every function that needs a checked configuration takes it: the type, not
/// discipline, makes a command check its configuration once. [`ValidConfig::config`] reads the
/// values it was checked from.
///
/// It serialises as its configuration and deserialises through [`ExperimentConfig::check`], so a
/// stored one (a study's members) is checked as it is read.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "ExperimentConfig", into = "ExperimentConfig")]
pub struct ValidConfig {
    config: ExperimentConfig,
    world: WorldValidParams,
    draw: TrainingDrawValidParams,
    whitening: WhiteningValidParams,
    scales: Vec<Scale>,
    sparse: SparseCoderValidParams,
    learner: NacValidParams,
}

impl TryFrom<ExperimentConfig> for ValidConfig {
    type Error = ConfigError;

    fn try_from(config: ExperimentConfig) -> Result<Self, ConfigError> {
        config.check()
    }
}

impl From<ValidConfig> for ExperimentConfig {
    fn from(valid: ValidConfig) -> Self {
        valid.config
    }
}

/// Two checked configurations are equal when the configurations they were checked from are
/// (everything else is derived from those).
impl PartialEq for ValidConfig {
    fn eq(&self, other: &Self) -> bool {
        self.config == other.config
    }
}

impl ValidConfig {
    /// The configuration it was checked from.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }
    /// The configuration, without the checked parameters.
    pub fn into_config(self) -> ExperimentConfig {
        self.config
    }
    /// `[world]`, checked.
    pub fn world(&self) -> &WorldValidParams {
        &self.world
    }
    /// `[draw]`, checked: the draws of the training protocol.
    pub fn draw(&self) -> &TrainingDrawValidParams {
        &self.draw
    }
    /// `[whitening]`, checked.
    pub fn whitening(&self) -> WhiteningValidParams {
        self.whitening
    }
    /// The `[[scales]]`, checked against the agent's view.
    pub fn scales(&self) -> &[Scale] {
        &self.scales
    }
    /// `[sparse]`, checked.
    pub fn sparse(&self) -> &SparseCoderValidParams {
        &self.sparse
    }
    /// `[learner]`, checked.
    pub fn learner(&self) -> NacValidParams {
        self.learner
    }
}

fn read_config_text(path: &Path) -> Result<String, ConfigError> {
    crate::input::read_text(path, MAX_CONFIG_BYTES).map_err(|e| match e {
        crate::input::TextError::Io(source) => ConfigError::Read {
            path: path.to_path_buf(),
            source,
        },
        crate::input::TextError::TooLarge { bytes, .. } => ConfigError::TooLarge {
            path: path.to_path_buf(),
            bytes,
            limit: MAX_CONFIG_BYTES,
        },
    })
}

/// `folder` made absolute against the directory of the file `config` that names it.
fn absolute_folder(config: &Path, folder: &Path) -> Result<PathBuf, ConfigError> {
    if folder.is_absolute() {
        return Ok(folder.to_path_buf());
    }
    let joined = config.parent().unwrap_or(Path::new("")).join(folder);
    std::path::absolute(&joined).map_err(|source| ConfigError::Read {
        path: joined,
        source,
    })
}

/// Reads a configuration file as a layer: the keys it sets, no defaults filled in. The file is
/// checked as a configuration of its own (unknown keys and wrong types are errors naming the
/// file and line), but not validated: a layer may need others to be valid. A relative
/// `textures.folder` is made absolute against the file's directory.
///
/// # Errors
/// [`ConfigError::Read`], [`ConfigError::TooLarge`] or [`ConfigError::Parse`].
pub fn read_layer(path: &Path) -> Result<toml::Table, ConfigError> {
    let text = read_config_text(path)?;
    let parse_err = |source: toml::de::Error| ConfigError::Parse {
        origin: path.display().to_string(),
        source: Box::new(source),
    };
    toml::from_str::<ExperimentConfig>(&text).map_err(parse_err)?;
    let mut table: toml::Table = toml::from_str(&text).map_err(parse_err)?;
    let folder = table
        .get("textures")
        .and_then(|t| t.get("folder"))
        .and_then(toml::Value::as_str)
        .map(PathBuf::from);
    if let Some(folder) = folder.filter(|f| !f.as_os_str().is_empty())
        && let Some(toml::Value::Table(textures)) = table.get_mut("textures")
    {
        let absolute = absolute_folder(path, &folder)?;
        textures.insert(
            "folder".into(),
            toml::Value::String(absolute.to_string_lossy().into_owned()),
        );
    }
    Ok(table)
}

/// `base` with the layer `overrides` laid on it (`origin` names them in errors), and the keys
/// it changes: what an evaluation or a continued run makes of its source's configuration.
///
/// # Errors
/// An invalid result.
pub(crate) fn overlay(
    base: &ValidConfig,
    overrides: &toml::Table,
    origin: &str,
) -> crate::error::Result<(ValidConfig, Vec<String>)> {
    let mut table = base.config().to_table()?;
    merge_layer(&mut table, overrides);
    let config = ExperimentConfig::from_table(table, origin)?;
    let changed = base.config().changed_keys(config.config())?;
    Ok((config, changed))
}

/// The first of the `changed` keys outside `allowed` (dotted prefixes: `"world"` allows
/// `world.optics.in_testing`).
pub(crate) fn first_outside<'a>(changed: &'a [String], allowed: &[&str]) -> Option<&'a String> {
    changed.iter().find(|key| {
        !allowed
            .iter()
            .any(|a| key.as_str() == *a || key.starts_with(&format!("{a}.")))
    })
}

/// `key=value` as a layer for [`merge_layer`]: a dotted key and a TOML value (a bare word is a
/// string), e.g. `training.iterations=1200` gives `{ training = { iterations = 1200 } }`.
///
/// # Errors
/// [`ConfigError::Assignment`] for a missing `=` or an empty part of the key.
pub fn assignment_layer(assignment: &str) -> Result<toml::Table, ConfigError> {
    let problem = |problem| ConfigError::Assignment {
        assignment: assignment.to_owned(),
        problem,
    };
    let Some((key, value)) = assignment.split_once('=') else {
        return Err(problem("expected key=value, e.g. training.iterations=1200"));
    };
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(problem("expected a dotted key, e.g. training.iterations"));
    }
    let value = value.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_owned()));
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or(key);
    let mut layer = toml::Table::new();
    layer.insert(last.to_owned(), value);
    for part in parts.into_iter().rev() {
        let mut outer = toml::Table::new();
        outer.insert(part.to_owned(), toml::Value::Table(layer));
        layer = outer;
    }
    Ok(layer)
}

/// Lays `over` onto `base`: tables merge key by key, any other value replaces (an array too:
/// a preset's `[[scales]]` replaces all scales), and so does a table with a `kind` key, which
/// is one variant of a choice (`shape = { kind = "sphere", diameter = 1.5 }` replaces the plane
/// with its width).
pub fn merge_layer(base: &mut toml::Table, over: &toml::Table) {
    for (key, value) in over {
        match (base.get_mut(key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(over))
                if !over.contains_key("kind") =>
            {
                merge_layer(inner, over);
            }
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

/// The keys (dotted paths) whose values differ between two tables.
pub(crate) fn table_diff(a: &toml::Table, b: &toml::Table) -> Vec<String> {
    let mut keys = Vec::new();
    diff_tables("", a, b, &mut keys);
    keys
}

fn diff_tables(prefix: &str, a: &toml::Table, b: &toml::Table, keys: &mut Vec<String>) {
    let mut names: Vec<&String> = a.keys().chain(b.keys()).collect();
    names.sort();
    names.dedup();
    for name in names {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        diff_values(&key, a.get(name), b.get(name), keys);
    }
}

fn diff_values(
    key: &str,
    a: Option<&toml::Value>,
    b: Option<&toml::Value>,
    keys: &mut Vec<String>,
) {
    match (a, b) {
        (Some(toml::Value::Table(a)), Some(toml::Value::Table(b))) => diff_tables(key, a, b, keys),
        (Some(toml::Value::Array(a)), Some(toml::Value::Array(b)))
            if a.len() == b.len() && a.iter().all(toml::Value::is_table) =>
        {
            for (i, (a, b)) in a.iter().zip(b).enumerate() {
                diff_values(&format!("{key}[{i}]"), Some(a), Some(b), keys);
            }
        }
        (a, b) if a != b => keys.push(key.to_owned()),
        _ => {}
    }
}
