//! The simulated binocular world of Active Efficient Coding (Lelais et al. 2019, sections 2.2
//! and 2.6).
#![warn(missing_docs)]

mod bounds;
mod error;
mod ground_truth;
mod protocol;
mod rig;
mod stimulus;
mod world;

pub use bounds::Bounds;
pub use error::{IcubError, IcubParamsError, Result};
pub use ground_truth::GroundTruth;
pub use protocol::{IntervalSetup, TrainingDraw, TrainingDrawParams};
pub use rig::{
    Eye, EyeCommand, EyePose, EyeRig, EyeRigParams, EyeRigValidParams, JointsOutOfRange, RigState,
    RigStepOutcome, azimuth_elevation_deg, direction, fixation_vergence_deg, rotation,
};
pub use stimulus::{
    Reversals, Stimulus, StimulusParams, StimulusShape, StimulusState, StimulusValidParams,
};
pub use world::{BackgroundParams, StepOutcome, World, WorldParams, WorldState, WorldValidParams};
