//! The interface between the agent and a world, and its implementation for the simulated iCub.

use std::sync::Arc;

use aec_icub::{Bounds, EyeCommand, GroundTruth, IntervalSetup, World};
use aec_render::{Roi, Texture};

use crate::error::Result;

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

    /// Starts an interval or test trial with the texture `texture`.
    ///
    /// # Errors
    /// A set-up outside the world's ranges.
    pub fn begin_interval(&mut self, setup: &IntervalSetup, texture: Arc<Texture>) -> Result<()> {
        Ok(self.world.begin_interval(setup, texture)?)
    }

    /// The ground-truth errors now (eq. 15 and the velocity errors).
    pub fn ground_truth(&self) -> GroundTruth {
        self.world.ground_truth()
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
