//! Probing a model in the world: policy probes (Figure 6), the reward over the vergence error,
//! movement trajectories (Figure 7) and reconstructions of a perfectly fixated stimulus
//! (Figure 4).
//!
//! Unlike the numerics of `aec-analysis`, these run the agent: they build an
//! [`IcubEnvironment`] from the run's configuration, set the world to a chosen state with the
//! public `aec-icub` API and ask the agent ([`Agent::perceive`], [`Agent::decide`] in
//! [`Mode::Test`], i.e. greedy) what it does. Nothing learns.
//!
//! Sign conventions (see docs/analysis.md):
//! - pan/tilt errors are `stimulus velocity - eye velocity` in deg/s; the ideal action adds the
//!   error to the eye velocity, i.e. equals the error divided by the pan/tilt gain;
//! - the vergence error of the probes is the paper's `Delta xi = xi* - xi` (deg): the vergence
//!   the eyes lack, which the ideal action adds. It is the negative of
//!   [`aec_icub::GroundTruth::vergence_error_deg`].

use std::sync::Arc;

use aec_icub::{EyeCommand, IntervalSetup, RigState, StimulusState, World, fixation_vergence_deg};
use aec_render::Texture;
use aec_sparse::Encoder;
use aec_whiten::{SubField, WhiteningFilter};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use aec_experiment::agent::{Agent, Mode, Model};
use aec_experiment::config::{Joint, ValidConfig};
use aec_experiment::environment::{Environment, IcubEnvironment, ProtocolEnvironment};
use aec_experiment::error::{ExperimentError, Result};
use aec_experiment::seed::stream;

fn linspace(low: f64, high: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| low + (high - low) * i as f64 / (n - 1).max(1) as f64)
        .collect()
}

/// Grids and stimuli of the policy probes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeParams {
    /// Pan velocity errors probed, deg/s. Default -12..=12 in steps of 1.
    pub pan_errors: Vec<f64>,
    /// Tilt velocity errors probed, deg/s. Default -12..=12 in steps of 1.
    pub tilt_errors: Vec<f64>,
    /// Vergence errors `xi* - xi` probed, deg. Default -8..=4 in steps of 0.5 (training
    /// produces `xi* - xi` between about -11 and +2.6 deg).
    pub vergence_errors: Vec<f64>,
    /// Test textures used (`None`: all). Each texture is probed at its own distance, evenly
    /// spread over the stimulus distance range of the training draws.
    pub textures: Option<usize>,
}

impl Default for ProbeParams {
    fn default() -> Self {
        Self {
            pan_errors: linspace(-12.0, 12.0, 25),
            tilt_errors: linspace(-12.0, 12.0, 25),
            vergence_errors: linspace(-8.0, 4.0, 25),
            textures: None,
        }
    }
}

/// The greedy-action distribution of one actor over a grid of errors in its own dimension, the
/// other errors held at zero (Figure 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyProbe {
    /// The actor's joint.
    pub joint: Joint,
    /// The errors probed (deg/s for pan and tilt, `xi* - xi` in deg for vergence).
    pub errors: Vec<f64>,
    /// The actor's action values.
    pub actions: Vec<f64>,
    /// `actions.len() x errors.len()`, row-major (row = action): the share of probes at each
    /// error whose greedy action was that action. A column with no valid probe is all zero.
    pub probabilities: Vec<f64>,
    /// Number of probes behind each column (a vergence that leaves the joint range is skipped).
    pub probes: Vec<usize>,
    /// The action that cancels each error exactly: the error (divided by the pan/tilt gain for
    /// pan and tilt).
    pub targets: Vec<f64>,
    /// The ideal action for each error: the action nearest its target (the first on a tie).
    pub ideal: Vec<f64>,
}

impl PolicyProbe {
    /// Probability of action `a` at error index `e`.
    pub fn probability(&self, a: usize, e: usize) -> f64 {
        self.probabilities[a * self.errors.len() + e]
    }

    /// Share of probes whose greedy action is an ideal one (over all columns with probes). An
    /// error midway between two actions (-3 deg between -2 and -4) has both as ideal: either
    /// leaves the same remaining error.
    pub fn ideal_share(&self) -> f64 {
        self.share_where(|target, action| {
            let best = (target - self.actions[nearest(&self.actions, target)]).abs();
            (target - action).abs() <= best + 1e-9
        })
    }

    /// Share of probes whose greedy action leaves a smaller error than keeping still (at zero
    /// error: keeping still), i.e. moves the right way without overshooting by more than the
    /// error: `|target - a| < |target|`. Where [`PolicyProbe::ideal_share`] asks for the best
    /// action, this asks for a useful one; a policy with the wrong sign shows here first.
    pub fn improving_share(&self) -> f64 {
        self.share_where(|target, action| {
            if target == 0.0 {
                action == 0.0
            } else {
                (target - action).abs() < target.abs()
            }
        })
    }

    /// Share of all probes whose greedy action `accept(target, action)` accepts.
    fn share_where(&self, accept: impl Fn(f64, f64) -> bool) -> f64 {
        let total: usize = self.probes.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let hits: f64 = self
            .targets
            .iter()
            .enumerate()
            .map(|(e, &target)| {
                let share: f64 = (0..self.actions.len())
                    .filter(|&a| accept(target, self.actions[a]))
                    .map(|a| self.probability(a, e))
                    .sum();
                share * self.probes[e] as f64
            })
            .sum();
        hits / total as f64
    }
}

/// Index of the value of `values` nearest `x` (the first on a tie).
fn nearest(values: &[f64], x: f64) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if (v - x).abs() < (values[best] - x).abs() {
            best = i;
        }
    }
    best
}

/// What the world needs to run probes: the configuration, textures and background.
#[derive(Debug, Clone, Copy)]
pub struct ProbeWorld<'a> {
    /// The run's configuration.
    pub config: &'a ValidConfig,
    /// Stimulus textures to probe with (the run's test textures).
    pub textures: &'a [Arc<Texture>],
    /// The background texture.
    pub background: &'a Arc<Texture>,
}

impl ProbeWorld<'_> {
    /// A world of the configuration with `texture` as the stimulus, seeded from the test seed
    /// and `name`, seen through a `view` x `view` region.
    ///
    /// # Errors
    /// Invalid world parameters.
    pub fn environment(
        &self,
        texture: &Arc<Texture>,
        view: usize,
        name: &str,
    ) -> Result<IcubEnvironment> {
        let world = World::new(
            self.config.world().clone(),
            Arc::clone(texture),
            Arc::clone(self.background),
            stream(self.config.config().testing.seed, name),
        )?;
        Ok(IcubEnvironment::new(world, view))
    }

    /// Test texture `index`.
    ///
    /// # Errors
    /// [`ExperimentError::Mismatch`] for an index past the textures.
    pub fn texture(&self, index: usize) -> Result<&Arc<Texture>> {
        self.textures.get(index).ok_or_else(|| {
            ExperimentError::Mismatch(format!(
                "texture {index} asked for, {} available",
                self.textures.len()
            ))
        })
    }
}

/// The distance at which texture `t` of `n` is probed: the textures evenly spread over the
/// stimulus distance range of the training draws.
fn probe_distance(config: &ValidConfig, t: usize, n: usize) -> f64 {
    let range = config.config().draw.distance_range;
    range.min + (range.max - range.min) * (t as f64 + 0.5) / n as f64
}

/// Sets the eyes' vergence to `xi* - error` for a stimulus fixated at `distance`; `false` (the
/// world unchanged) when that vergence leaves the joint range.
fn set_vergence_error(env: &mut IcubEnvironment, distance: f64, error: f64) -> bool {
    let mut rig: RigState = env.world().rig().state();
    rig.vergence = fixation_vergence_deg(env.world().rig().params().baseline(), distance) - error;
    env.world_mut().set_rig_state(rig).is_ok()
}

/// Starts an interval in `env` with texture `index` as the stimulus, static and centred at
/// `distance`, and the eyes fixating it exactly; returns the stimulus state (to set a velocity).
///
/// # Errors
/// A distance outside the stimulus range, world errors.
pub fn fixate_centred_stimulus(
    env: &mut IcubEnvironment,
    index: usize,
    texture: &Arc<Texture>,
    distance: f64,
) -> Result<StimulusState> {
    let setup = IntervalSetup {
        texture: index,
        stimulus: StimulusState::at(0.0, 0.0, distance),
        fixation_distance: distance,
        interval: 0,
    };
    env.begin_interval(&setup, Arc::clone(texture))?;
    env.world_mut().fixate_stimulus()?;
    Ok(setup.stimulus)
}

/// Two frames in the current world state: after [`Agent::begin_episode`] the first frame is its
/// own `t-1`; then the world takes one step with the eyes' own velocities (no command), so the
/// second frame's `t-1` is a real previous frame. The agent's perception and features are then
/// those of the second frame.
///
/// # Errors
/// Rendering errors.
pub fn perceive_two_frames(
    agent: &mut Agent,
    env: &mut IcubEnvironment,
    view: usize,
) -> Result<()> {
    let (mut left, mut right) = (vec![0.0; view * view], vec![0.0; view * view]);
    agent.begin_episode();
    env.observe(&mut left, &mut right)?;
    agent.perceive(&left, &right)?;
    agent.end_iteration();
    env.act(EyeCommand::default())?;
    env.observe(&mut left, &mut right)?;
    agent.perceive(&left, &right)?;
    Ok(())
}

/// [`perceive_two_frames`], then one greedy decision.
fn greedy_after_one_step(
    agent: &mut Agent,
    env: &mut IcubEnvironment,
    view: usize,
) -> Result<EyeCommand> {
    perceive_two_frames(agent, env, view)?;
    agent.decide(env, Mode::Test, &mut stream(0, "probe/greedy"))
}

fn command_of(command: &EyeCommand, joint: Joint) -> f64 {
    match joint {
        Joint::Pan => command.pan,
        Joint::Tilt => command.tilt,
        Joint::Vergence => command.vergence,
    }
}

/// Probes every actor of `model` (Figure 6): for each test texture (at its own distance, the
/// stimulus centred, the eyes fixating it exactly) and each error of the actor's grid, sets that
/// error alone — a stimulus moving at the error's speed in the actor's direction with the eyes
/// still for pan and tilt, a static stimulus and a vergence off by the error for vergence —
/// renders two frames and records the actor's greedy action. Parallel over textures.
///
/// # Errors
/// A model that does not fit the configuration, rendering errors.
pub fn probe_policy(
    world: ProbeWorld<'_>,
    model: &Model,
    params: &ProbeParams,
) -> Result<Vec<PolicyProbe>> {
    let config = world.config;
    let n = params
        .textures
        .map_or(world.textures.len(), |t| t.min(world.textures.len()));
    let joints = config.config().agent.joints.clone();
    let grid = |joint: Joint| match joint {
        Joint::Pan => &params.pan_errors,
        Joint::Tilt => &params.tilt_errors,
        Joint::Vergence => &params.vergence_errors,
    };
    // Per texture: for each joint, the action index at each error (None: not probed).
    let per_texture: Vec<Vec<Vec<Option<usize>>>> = (0..n)
        .into_par_iter()
        .map(|t| -> Result<Vec<Vec<Option<usize>>>> {
            let mut agent = Agent::with_model(config, model.clone())?;
            let view = agent.view();
            let texture = world.texture(t)?;
            let mut env = world.environment(texture, view, &format!("probe/{t}"))?;
            let distance = probe_distance(config, t, n);
            let mut out = Vec::with_capacity(joints.len());
            for &joint in &joints {
                let actions = config.config().actions.of(joint);
                let mut column = Vec::new();
                for &error in grid(joint) {
                    let mut stimulus = fixate_centred_stimulus(&mut env, t, texture, distance)?;
                    match joint {
                        Joint::Pan => stimulus.azimuth_velocity = error,
                        Joint::Tilt => stimulus.elevation_velocity = error,
                        Joint::Vergence => {}
                    }
                    env.world_mut().set_stimulus_state(stimulus)?;
                    if joint == Joint::Vergence && !set_vergence_error(&mut env, distance, error) {
                        column.push(None);
                        continue;
                    }
                    let command = greedy_after_one_step(&mut agent, &mut env, view)?;
                    let value = command_of(&command, joint);
                    column.push(actions.iter().position(|&a| a == value));
                }
                out.push(column);
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let gain = config.config().world.rig.pan_tilt_gain;
    Ok(joints
        .iter()
        .enumerate()
        .map(|(j, &joint)| {
            let errors = grid(joint).clone();
            let actions = config.config().actions.of(joint).to_vec();
            let mut counts = vec![0usize; actions.len() * errors.len()];
            let mut probes = vec![0usize; errors.len()];
            for texture in &per_texture {
                for (e, a) in texture[j].iter().enumerate() {
                    if let Some(a) = a {
                        counts[a * errors.len() + e] += 1;
                        probes[e] += 1;
                    }
                }
            }
            let probabilities = counts
                .iter()
                .enumerate()
                .map(|(i, &c)| {
                    let p = probes[i % errors.len()];
                    if p == 0 { 0.0 } else { c as f64 / p as f64 }
                })
                .collect();
            let targets: Vec<f64> = errors
                .iter()
                .map(|&e| {
                    if joint == Joint::Vergence {
                        e
                    } else {
                        e / gain
                    }
                })
                .collect();
            let ideal = targets
                .iter()
                .map(|&target| actions[nearest(&actions, target)])
                .collect();
            PolicyProbe {
                joint,
                errors,
                actions,
                probabilities,
                probes,
                targets,
                ideal,
            }
        })
        .collect())
}

/// The reward over vergence errors: what the vergence actor climbs. For static, centred
/// stimuli seen with the eyes still and a vergence error `xi* - xi`, the mean over the probes of
/// each scale's reconstruction error `E_S / P` (eq. 2 per patch) and of the reward `r`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardLandscape {
    /// The vergence errors `xi* - xi` probed (deg).
    pub errors: Vec<f64>,
    /// Scale names, in the configuration's order.
    pub scales: Vec<String>,
    /// `scales.len() x errors.len()`, row-major: the mean `E_S / P` of each scale at each
    /// error (NaN where nothing was probed).
    pub scale_errors: Vec<f64>,
    /// Mean reward `r` (`agent.reward`) at each error (NaN where nothing was probed).
    pub reward: Vec<f64>,
    /// Number of probes behind each error (a vergence that leaves the joint range is skipped).
    pub probes: Vec<usize>,
}

impl RewardLandscape {
    /// Mean `E_S / P` of scale `scale` at error index `e`.
    pub fn scale_error(&self, scale: usize, e: usize) -> f64 {
        self.scale_errors[scale * self.errors.len() + e]
    }
}

/// The [`RewardLandscape`] of `model` over `errors` (deg): for each test texture (at its own
/// distance, as in [`probe_policy`]) and each error, a static centred stimulus, the eyes fixating
/// it with the vergence off by the error, two frames perceived with the eyes still
/// ([`perceive_two_frames`]). Nothing learns. With a trained dictionary the reward peaks at zero
/// error; how far its slope reaches is how far the reward can guide the vergence actor.
/// Parallel over textures.
///
/// # Errors
/// A model that does not fit the configuration, rendering errors.
pub fn reward_landscape(
    world: ProbeWorld<'_>,
    model: &Model,
    errors: &[f64],
    textures: Option<usize>,
) -> Result<RewardLandscape> {
    let config = world.config;
    let n = textures.map_or(world.textures.len(), |t| t.min(world.textures.len()));
    let scales = config.config().scales.len();
    // Per texture and error: the scales' E_S and the reward (None: not probed).
    type Probe = Option<(Vec<f64>, f64)>;
    let per_texture: Vec<Vec<Probe>> = (0..n)
        .into_par_iter()
        .map(|t| -> Result<Vec<Probe>> {
            let mut agent = Agent::with_model(config, model.clone())?;
            let view = agent.view();
            let texture = world.texture(t)?;
            let mut env = world.environment(texture, view, &format!("landscape/{t}"))?;
            let distance = probe_distance(config, t, n);
            let mut out = Vec::with_capacity(errors.len());
            for &error in errors {
                fixate_centred_stimulus(&mut env, t, texture, distance)?;
                if !set_vergence_error(&mut env, distance, error) {
                    out.push(None);
                    continue;
                }
                perceive_two_frames(&mut agent, &mut env, view)?;
                let p = agent.perception();
                out.push(Some((
                    p.errors.iter().map(|&e| f64::from(e)).collect(),
                    p.reward,
                )));
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let patches: Vec<f64> = config
        .scales()
        .iter()
        .map(|scale| scale.patch_count() as f64)
        .collect();
    let m = errors.len();
    let (mut sums, mut reward, mut probes) = (vec![0.0; scales * m], vec![0.0; m], vec![0usize; m]);
    for texture in &per_texture {
        for (e, probe) in texture.iter().enumerate() {
            if let Some((scale_errors, r)) = probe {
                for (k, &v) in scale_errors.iter().enumerate() {
                    sums[k * m + e] += v / patches[k];
                }
                reward[e] += r;
                probes[e] += 1;
            }
        }
    }
    let mean = |sum: f64, e: usize| {
        if probes[e] == 0 {
            f64::NAN
        } else {
            sum / probes[e] as f64
        }
    };
    Ok(RewardLandscape {
        errors: errors.to_vec(),
        scales: config
            .config()
            .scales
            .iter()
            .map(|s| s.name.clone())
            .collect(),
        scale_errors: sums
            .iter()
            .enumerate()
            .map(|(i, &s)| mean(s, i % m))
            .collect(),
        reward: reward
            .iter()
            .enumerate()
            .map(|(e, &s)| mean(s, e))
            .collect(),
        probes,
    })
}

/// Stimulus speeds and vergence errors of the trajectories (Figure 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryParams {
    /// Stimulus speeds (deg/s) of the pan and tilt trajectories, one per segment. Default
    /// `[6, -3, 7.5, -7.5, 1.5, -5]` (within the training range of +-7.5 deg/s).
    pub speeds: Vec<f64>,
    /// Vergence errors `xi* - xi` (deg) the eyes start each segment of the vergence trajectory
    /// with (each must leave the vergence inside its range at the stimulus distance). Default
    /// `[-2, 1.5, -4, 0.5, -1, 1]`.
    pub vergence_errors: Vec<f64>,
    /// Iterations per segment (the paper: 10).
    pub segment: usize,
    /// Stimulus distance (m). Default: the middle of the training distance range.
    pub distance: Option<f64>,
    /// Test texture used. Default 0.
    pub texture: usize,
}

impl Default for TrajectoryParams {
    fn default() -> Self {
        Self {
            speeds: vec![6.0, -3.0, 7.5, -7.5, 1.5, -5.0],
            vergence_errors: vec![-2.0, 1.5, -4.0, 0.5, -1.0, 1.0],
            segment: 10,
            distance: None,
            texture: 0,
        }
    }
}

/// One joint's trajectory: per iteration the target and the eyes' value after the step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// The joint.
    pub joint: Joint,
    /// What the joint should follow: the stimulus speed (deg/s) for pan and tilt, the desired
    /// vergence `xi*` (deg) for vergence.
    pub target: Vec<f64>,
    /// The eyes: pan/tilt velocity (deg/s) or vergence (deg).
    pub eyes: Vec<f64>,
    /// Whether the iteration ended in a gaze reset (a joint left its range: velocities zeroed,
    /// eyes straight ahead).
    pub gaze_resets: Vec<bool>,
}

/// Movement trajectories of the greedy agent (Figure 7), for each of its joints. Pan and tilt:
/// the stimulus starts centred and fixated, its speed in the joint's direction changes every
/// `segment` iterations and the joint's velocity is reset to 0 at each change. Vergence: a static
/// stimulus; every `segment` iterations the eyes restart (straight ahead, a new episode) with the
/// next vergence error.
///
/// # Errors
/// A model that does not fit the configuration, a distance outside the stimulus range,
/// rendering errors.
pub fn trajectories(
    world: ProbeWorld<'_>,
    model: &Model,
    params: &TrajectoryParams,
) -> Result<Vec<Trajectory>> {
    let config = world.config;
    let range = config.config().draw.distance_range;
    let distance = params.distance.unwrap_or(0.5 * (range.min + range.max));
    let texture = world.texture(params.texture)?;
    let baseline = config.config().world.rig.baseline;
    config
        .config()
        .agent
        .joints
        .par_iter()
        .map(|&joint| -> Result<Trajectory> {
            let mut agent = Agent::with_model(config, model.clone())?;
            let mut env = world.environment(texture, agent.view(), "trajectory")?;
            fixate_centred_stimulus(&mut env, params.texture, texture, distance)?;
            agent.begin_episode();
            let mut rng = stream(0, "trajectory/greedy");
            let (mut target, mut eyes, mut gaze_resets) = (Vec::new(), Vec::new(), Vec::new());
            let segments = if joint == Joint::Vergence {
                params.vergence_errors.clone()
            } else {
                params.speeds.clone()
            };
            for value in segments {
                let mut rig = env.world().rig().state();
                let mut stimulus = env.world().stimulus().state();
                match joint {
                    Joint::Pan => {
                        stimulus.azimuth_velocity = value;
                        rig.pan_velocity = 0.0;
                    }
                    Joint::Tilt => {
                        stimulus.elevation_velocity = value;
                        rig.tilt_velocity = 0.0;
                    }
                    Joint::Vergence => {
                        rig = RigState {
                            pan: 0.0,
                            tilt: 0.0,
                            vergence: fixation_vergence_deg(baseline, distance) - value,
                            pan_velocity: 0.0,
                            tilt_velocity: 0.0,
                        };
                        agent.begin_episode();
                    }
                }
                env.world_mut().set_stimulus_state(stimulus)?;
                env.world_mut().set_rig_state(rig)?;
                for _ in 0..params.segment {
                    let report = agent.iterate(&mut env, Mode::Test, &mut rng)?;
                    gaze_resets.push(report.gaze_reset);
                    let rig = env.world().rig().state();
                    let stimulus = env.world().stimulus().state();
                    let truth = env.ground_truth();
                    let (t, e) = match joint {
                        Joint::Pan => (stimulus.azimuth_velocity, rig.pan_velocity),
                        Joint::Tilt => (stimulus.elevation_velocity, rig.tilt_velocity),
                        Joint::Vergence => (truth.desired_vergence_deg, rig.vergence),
                    };
                    target.push(t);
                    eyes.push(e);
                }
            }
            Ok(Trajectory {
                joint,
                target,
                eyes,
                gaze_resets,
            })
        })
        .collect()
}

/// Reconstruction of one scale's window (Figure 4), images `side x side` row-major, each
/// pixel the mean of the left-eye `t` sub-fields of the patches covering it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaleReconstruction {
    /// Scale name.
    pub scale: String,
    /// Side of the (reduced) window.
    pub side: usize,
    /// The preprocessed input: the normalised patches put back together.
    pub input: Vec<f32>,
    /// Reconstructed with the initial dictionary.
    pub initial: Vec<f32>,
    /// Reconstructed with the trained dictionary.
    pub trained: Vec<f32>,
    /// `E_S / P` (eq. 2, mean over patches) with the initial dictionary.
    pub initial_error: f64,
    /// `E_S / P` with the trained dictionary.
    pub trained_error: f64,
}

/// The images of Figure 4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reconstructions {
    /// Side of the agent's view.
    pub view: usize,
    /// The whitened views of the left and right eye.
    pub whitened: [Vec<f32>; 2],
    /// One entry per scale.
    pub scales: Vec<ScaleReconstruction>,
}

/// Puts the left-eye `t` sub-fields of a `dim x P` batch back into the scale's window,
/// averaging where patches overlap.
pub(crate) fn tile(scale: &aec_whiten::Scale, batch: &[f32]) -> Vec<f32> {
    let side = scale.reduced_window();
    let p = scale.params().patch;
    let layout = scale.layout();
    let range = layout.range(SubField::LeftCurrent);
    let (mut sum, mut count) = (vec![0.0f32; side * side], vec![0u32; side * side]);
    for (j, column) in batch.chunks_exact(layout.dim()).enumerate() {
        let Some((x0, y0)) = scale.patch_origin(j) else {
            break;
        };
        for (k, &v) in column[range.clone()].iter().enumerate() {
            let i = (y0 + k / p) * side + x0 + k % p;
            sum[i] += v;
            count[i] += 1;
        }
    }
    sum.iter()
        .zip(&count)
        .map(|(&s, &c)| if c == 0 { 0.0 } else { s / c as f32 })
        .collect()
}

/// Renders a static stimulus (test texture `texture`, at `distance` m or the middle of the
/// training range) perfectly fixated, whitens both views, cuts every scale's patches (`t-1` =
/// `t`, the eyes being still) and reconstructs them with the dictionaries of `initial` and of
/// `trained` (Figure 4).
///
/// # Errors
/// Models that do not fit the configuration, rendering or coding errors.
pub fn reconstructions(
    world: ProbeWorld<'_>,
    initial: &Model,
    trained: &Model,
    texture: usize,
    distance: Option<f64>,
) -> Result<Reconstructions> {
    let config = world.config;
    let view = config.config().agent.view;
    let range = config.config().draw.distance_range;
    let distance = distance.unwrap_or(0.5 * (range.min + range.max));
    let tex = world.texture(texture)?;
    let mut env = world.environment(tex, view, "reconstruction")?;
    fixate_centred_stimulus(&mut env, texture, tex, distance)?;
    let (mut left, mut right) = (vec![0.0; view * view], vec![0.0; view * view]);
    env.observe(&mut left, &mut right)?;
    let mut whitening = WhiteningFilter::new(config.whitening(), view, view)?;
    let mut white = [vec![0.0; view * view], vec![0.0; view * view]];
    whitening.apply(&left, &mut white[0])?;
    whitening.apply(&right, &mut white[1])?;
    let mut scales = Vec::with_capacity(config.scales().len());
    for (k, scale) in config.scales().iter().enumerate() {
        let mut scale = scale.clone();
        let (mut l, mut r) = (scale.new_patches(), scale.new_patches());
        scale.extract(&white[0], &mut l)?;
        scale.extract(&white[1], &mut r)?;
        let layout = scale.layout();
        let n = scale.patch_count();
        let mut batch = vec![0.0; layout.dim() * n];
        layout.assemble(&l, &r, &l, &r, &mut batch)?;
        let reconstruct = |model: &Model| -> Result<(Vec<f32>, f64)> {
            let mut coder = model
                .coders
                .get(k)
                .ok_or_else(|| ExperimentError::Mismatch(format!("no coder for scale {k}")))?
                .clone();
            let info = coder.encode(&batch, n)?;
            let mut out = vec![0.0; batch.len()];
            coder.dictionary().reconstruct(coder.code(), &mut out)?;
            Ok((
                tile(&scale, &out),
                f64::from(info.reconstruction_error) / n as f64,
            ))
        };
        let (initial_image, initial_error) = reconstruct(initial)?;
        let (trained_image, trained_error) = reconstruct(trained)?;
        scales.push(ScaleReconstruction {
            scale: config.config().scales[k].name.clone(),
            side: scale.reduced_window(),
            input: tile(&scale, &batch),
            initial: initial_image,
            trained: trained_image,
            initial_error,
            trained_error,
        });
    }
    Ok(Reconstructions {
        view,
        whitened: white,
        scales,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_action_and_ideal_share() {
        let actions = [-2.0, -1.0, 0.0, 1.0, 2.0];
        assert_eq!(nearest(&actions, 0.4), 2);
        assert_eq!(nearest(&actions, -7.0), 0);
        // Tie: the first.
        assert_eq!(nearest(&actions, 0.5), 2);
        // Three error columns, 4 probes each: column 0 chooses the ideal -1 in 3 of 4 probes,
        // column 1 (ideal 2) never, column 2 (target 1.5, midway between 1 and 2) picks 1 in 2
        // probes and 2 in the other 2: all ideal.
        let mut probabilities = vec![0.0; 5 * 3];
        probabilities[3] = 0.75; // action -1, error 0
        probabilities[6] = 0.25; // action 0, error 0
        probabilities[7] = 1.0; // action 0, error 1
        probabilities[11] = 0.5; // action 1, error 2
        probabilities[14] = 0.5; // action 2, error 2
        let probe = PolicyProbe {
            joint: Joint::Pan,
            errors: vec![-1.0, 3.0, 1.5],
            actions: actions.to_vec(),
            probabilities,
            probes: vec![4, 4, 4],
            targets: vec![-1.0, 3.0, 1.5],
            ideal: vec![-1.0, 2.0, 1.0],
        };
        assert_eq!(probe.probability(1, 0), 0.75);
        assert_eq!(probe.ideal_share(), 7.0 / 12.0);
        // Improving: column 0 (target -1) takes -1 or 0: 3 of 4 improve (0 leaves the error as
        // it is); column 1 (target 3) keeps still: none; column 2 (target 1.5) takes 1 or 2:
        // all.
        assert_eq!(probe.improving_share(), 7.0 / 12.0);
        let mut wrong_way = probe.clone();
        wrong_way.probabilities = vec![0.0; 5 * 3];
        wrong_way.probabilities[4 * 3] = 1.0; // +2 at target -1: the wrong sign
        wrong_way.probabilities[4 * 3 + 1] = 1.0; // +2 at target 3: improves
        wrong_way.probabilities[2] = 1.0; // -2 at target 1.5: the wrong sign
        assert_eq!(wrong_way.improving_share(), 4.0 / 12.0);
    }

    #[test]
    fn tile_puts_patches_back_where_they_were_cut() {
        let scale = aec_whiten::ScaleParams::fine()
            .check(64, 64)
            .expect("scale");
        let image: Vec<f32> = (0..64 * 64).map(|i| ((i * 37) % 101) as f32).collect();
        let layout = scale.layout();
        let mut batch = vec![0.0; layout.dim() * scale.patch_count()];
        for (j, column) in batch.chunks_exact_mut(layout.dim()).enumerate() {
            let (x0, y0) = scale.patch_origin(j).expect("origin");
            for k in 0..64 {
                column[k] = image[(y0 + k / 8) * 64 + x0 + k % 8];
                // The other sub-fields must not leak into the image.
                column[64 + k] = -1.0;
            }
        }
        assert_eq!(tile(&scale, &batch), image);
    }
}
