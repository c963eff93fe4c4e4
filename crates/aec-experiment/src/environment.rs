//! The interface between the agent and a world, and its implementation for the simulated iCub.
//!
//! Three traits, from narrow to wide: [`Environment`] is what the agent talks to (views in,
//! commands out); [`ProtocolEnvironment`] adds what the training and testing protocols need
//! (set up an interval from the protocol's draw, the ground truth for the metrics, a snapshot
//! for checkpoints); [`EnvironmentFactory`] builds the worlds of a run, the training one and one
//! per test trial. [`IcubFactory`] builds the simulated iCub world of `aec-icub`; another world
//! (a real robot bridge, another renderer) implements the three and is trained and tested by
//! [`crate::training::Trainer::start_with`] with the same protocols.

use std::fmt::Debug;
use std::sync::Arc;

use aec_icub::{
    Bounds, EyeCommand, GroundTruth, IntervalSetup, World, WorldState, WorldValidParams,
};
use aec_render::{Roi, Texture};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::config::ValidConfig;
use crate::error::Result;
use crate::seed::{names, stream};

/// A world the agent can look at and move its eyes in.
///
/// The agent renders once per iteration ([`Environment::observe`]), then sends one command
/// ([`Environment::act`]). Implement it to plug another world (a real robot bridge, another
/// renderer) into the agent without touching it.
pub trait Environment {
    /// Renders the current left and right views: `view x view` row-major pixels each, centred
    /// on the optical axis, where `view` is [`crate::Agent::view`].
    ///
    /// # Errors
    /// Whatever stops the world from rendering.
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> Result<()>;

    /// Applies one command and advances the world by one iteration. Returns whether the gaze
    /// was reset (a joint left its range), after which the next view has no valid predecessor.
    ///
    /// # Errors
    /// Whatever stops the world from moving.
    fn act(&mut self, command: EyeCommand) -> Result<bool>;

    /// The vergence changes (deg) that keep the vergence within its joint range now,
    /// `[min - xi, max - xi]` for the vergence `xi` (what the eye muscles sense). `None` (the
    /// default) if the world does not say; `agent.vergence_mask` then restricts nothing.
    fn vergence_headroom(&self) -> Option<Bounds> {
        None
    }
}

/// A world the training and testing protocols can run: intervals set up from the protocol's
/// draws, ground truth for the metrics and the test errors, and a snapshot for checkpoints.
pub trait ProtocolEnvironment: Environment {
    /// What a checkpoint keeps of the world at an interval boundary (its random streams, its
    /// joint state), so that a resumed run continues exactly.
    type Snapshot: Serialize + DeserializeOwned + Clone + Debug + Send;

    /// Starts a training interval or a test trial: the stimulus and the eyes as `setup` says,
    /// showing `texture` (the protocol's draw of section 2.6, or a test trial of section 3).
    ///
    /// # Errors
    /// A set-up the world cannot take.
    fn begin_interval(&mut self, setup: &IntervalSetup, texture: Arc<Texture>) -> Result<()>;

    /// The ground-truth errors now (eq. 15 and the velocity errors).
    fn ground_truth(&self) -> GroundTruth;

    /// The state a checkpoint keeps.
    fn snapshot(&self) -> Self::Snapshot;

    /// Returns to a snapshot, showing `texture`.
    ///
    /// # Errors
    /// A snapshot the world cannot take.
    fn restore(&mut self, snapshot: &Self::Snapshot, texture: Arc<Texture>) -> Result<()>;
}

/// Builds the worlds of a run: one for training, a fresh one for every test trial (trials run
/// in parallel, each a pure function of the model and its set-up).
pub trait EnvironmentFactory: Sync {
    /// The world.
    type Env: ProtocolEnvironment;

    /// The training world of the run with seed `seed`, showing `texture` before its first
    /// interval.
    ///
    /// # Errors
    /// Whatever stops the world from being built.
    fn training(
        &self,
        seed: u64,
        texture: Arc<Texture>,
        background: &Arc<Texture>,
    ) -> Result<Self::Env>;

    /// The world of test trial `trial` (its index in the trial list), showing `texture`.
    ///
    /// # Errors
    /// Whatever stops the world from being built.
    fn test_trial(
        &self,
        trial: usize,
        texture: Arc<Texture>,
        background: &Arc<Texture>,
    ) -> Result<Self::Env>;
}

/// Builds [`IcubEnvironment`]s from a configuration's `[world]`, its view and its test seed.
#[derive(Debug, Clone)]
pub struct IcubFactory {
    params: WorldValidParams,
    /// The test trials' world: `params` without the optics unless `world.optics.in_testing`.
    test_params: WorldValidParams,
    view: usize,
    test_seed: u64,
}

impl IcubFactory {
    /// The factory of the iCub world `config` describes.
    pub fn new(config: &ValidConfig) -> Self {
        let params = config.world().clone();
        let test_params = if params.optics().in_testing {
            params.clone()
        } else {
            params.without_optics()
        };
        Self {
            params,
            test_params,
            view: config.config().agent.view,
            test_seed: config.config().testing.seed,
        }
    }
}

impl IcubFactory {
    /// A world of `params`; with active optics its blur draws take their key from the first
    /// number of `optics` (a stream of its own, so no other stream changes).
    fn world(
        &self,
        params: &WorldValidParams,
        texture: Arc<Texture>,
        background: &Arc<Texture>,
        resets: crate::seed::RunRng,
        optics: impl FnOnce() -> crate::seed::RunRng,
    ) -> Result<IcubEnvironment> {
        let mut world = World::new(params.clone(), texture, Arc::clone(background), resets)?;
        if params.optics().is_active() {
            world.set_optics_key(rand::Rng::next_u64(&mut optics()));
        }
        Ok(IcubEnvironment::new(world, self.view))
    }
}

impl EnvironmentFactory for IcubFactory {
    type Env = IcubEnvironment;

    fn training(
        &self,
        seed: u64,
        texture: Arc<Texture>,
        background: &Arc<Texture>,
    ) -> Result<IcubEnvironment> {
        self.world(
            &self.params,
            texture,
            background,
            stream(seed, names::WORLD_RESETS),
            || stream(seed, names::WORLD_OPTICS),
        )
    }

    fn test_trial(
        &self,
        trial: usize,
        texture: Arc<Texture>,
        background: &Arc<Texture>,
    ) -> Result<IcubEnvironment> {
        let resets = stream(self.test_seed, &names::test_resets(trial));
        self.world(&self.test_params, texture, background, resets, || {
            stream(self.test_seed, names::TEST_OPTICS)
        })
    }
}

/// The simulated iCub world of `aec-icub` seen through the agent's view.
#[derive(Debug)]
pub struct IcubEnvironment {
    world: World,
    roi: Roi,
    last_outcome: aec_icub::StepOutcome,
}

impl IcubEnvironment {
    /// Wraps `world`, rendering the `view x view` region centred in its frame.
    pub fn new(world: World, view: usize) -> Self {
        let roi = world.centred_roi(view, view);
        Self {
            world,
            roi,
            last_outcome: aec_icub::StepOutcome::default(),
        }
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, mutably (to set states for probes and figures).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// What the last [`Environment::act`] did.
    pub fn last_outcome(&self) -> &aec_icub::StepOutcome {
        &self.last_outcome
    }
}

impl Environment for IcubEnvironment {
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> Result<()> {
        Ok(self.world.render_roi(left, right, self.roi)?)
    }

    fn act(&mut self, command: EyeCommand) -> Result<bool> {
        self.last_outcome = self.world.step(command);
        Ok(self.last_outcome.gaze_reset)
    }

    fn vergence_headroom(&self) -> Option<Bounds> {
        let rig = self.world.rig();
        let range = rig.params().vergence_range_deg();
        let vergence = rig.state().vergence;
        Some(Bounds::new(range.min - vergence, range.max - vergence))
    }
}

impl ProtocolEnvironment for IcubEnvironment {
    type Snapshot = WorldState;

    fn begin_interval(&mut self, setup: &IntervalSetup, texture: Arc<Texture>) -> Result<()> {
        Ok(self.world.begin_interval(setup, texture)?)
    }

    fn ground_truth(&self) -> GroundTruth {
        self.world.ground_truth()
    }

    fn snapshot(&self) -> WorldState {
        self.world.snapshot()
    }

    fn restore(&mut self, snapshot: &WorldState, texture: Arc<Texture>) -> Result<()> {
        Ok(self.world.restore(snapshot, texture)?)
    }
}
