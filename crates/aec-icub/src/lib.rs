//! The simulated binocular world of Active Efficient Coding (Lelais et al. 2019, sections 2.2
//! and 2.6): the iCub eye rig, the moving textured stimulus, the background, the interval
//! set-up of the training protocol and the ground-truth errors (eq. 15). It renders with
//! `aec-render`; the paper used Gazebo.
//!
//! # The big picture
//!
//! - [`EyeRig`]: two 320 x 240 px pinhole eyes with a 90 deg horizontal field of view,
//!   `d_E = 0.068` m apart, sharing a tilt and a pan (version) and split by the vergence angle.
//!   Pan and tilt are velocity-controlled, vergence is position-controlled; leaving a joint
//!   range zeroes the velocities and resets the gaze. Parameters: [`EyeRigParams`].
//! - [`Stimulus`]: a 1.5 m square textured plane (or other widths, or a sphere) facing the
//!   head, at a head-centred azimuth/elevation and distance, moving with constant velocities
//!   that reverse at the bounds of their ranges. Parameters: [`StimulusParams`].
//! - Background: a large tiled plane far behind the stimulus range ([`BackgroundParams`]).
//! - [`World`]: all of the above in one `aec-render` scene; [`World::step`] is one 0.1 s
//!   iteration, [`World::render_roi`] renders both eyes (allocation-free),
//!   [`World::ground_truth`] gives the evaluation errors ([`GroundTruth`]).
//! - [`TrainingDrawValidParams`]: the seeded draw of one training interval ([`IntervalSetup`]);
//!   [`World::begin_interval`] applies it. Test trials build an [`IntervalSetup`] directly.
//!
//! # Conventions
//!
//! **Head frame** = `aec-render`'s world frame: right-handed, metres, `+x` right, `+y` down,
//! `+z` straight ahead. The cyclopean point (midway between the eyes) is the origin; the left
//! eye is at `(-d_E/2, 0, 0)`, the right eye at `(+d_E/2, 0, 0)`.
//!
//! **Angles** are degrees. Azimuth is positive to the right, elevation positive up; the head
//! direction of (azimuth `a`, elevation `e`) is `R_x(e) R_y(a) (0, 0, 1)` ([`direction`]), with
//! glam's right-handed rotations. An eye's camera-to-head rotation is
//! `R_x(tilt) R_y(azimuth)`: tilt turns both eyes about the head's `x` axis through both eye
//! centres, then each eye turns about its own vertical axis, left azimuth = `pan + vergence/2`,
//! right azimuth = `pan - vergence/2` (positive vergence converges). So a rig with pan = `a`,
//! tilt = `e` looks along the stimulus direction (`a`, `e`), and the stimulus velocities in
//! deg/s are directly comparable with the pan/tilt velocities.
//!
//! **Joints**: a pan/tilt action `x` changes that joint's velocity by `gain * x` deg/s
//! (gain 1 by default; the paper's "deg/s^2"); a vergence action changes the vergence angle by
//! `x` deg. Ranges: pan/tilt +-15 deg, vergence [0.2, 16.3] deg; a joint exactly at a bound is
//! inside.
//!
//! **One iteration** ([`World::step`], 0.1 s):
//! 1. apply the actions (velocities, vergence);
//! 2. integrate: pan/tilt += velocity * 0.1 s;
//! 3. limit check: if any joint is outside its range (or not finite), zero the velocities and
//!    reset the gaze: straight ahead, vergence fixating a distance drawn from U[0.3, 3] m with
//!    the world's seeded reset stream; [`StepOutcome::gaze_reset`] reports it;
//! 4. the stimulus moves by its velocities * 0.1 s, each component reflected at its bound;
//! 5. the caller renders ([`World::render_roi`]): the images show the state after the step.
//!
//! **Ground truth**: `d_O` is the distance from the cyclopean point to the plane centre (for a
//! fronto-parallel plane also its perpendicular distance; for a sphere its nearest point);
//! desired vergence `xi* = 2 atan(d_E / (2 d_O))` (eq. 15); vergence error = actual - desired;
//! pan/tilt velocity errors = (stimulus angular velocity - eye velocity) * 0.1 s, in
//! deg/iteration.
//!
//! **Images**: row-major `f32` in [0, 1], row 0 at the top, pixel `(x, y)` centred at
//! `(x + 0.5, y + 0.5)`, principal point `(W/2, H/2)`. The agent renders the 160 x 160 ROI
//! centred in the frame (columns 80..240, rows 40..200): [`World::centred_roi`].
//!
//! The decisions behind these conventions are in `docs/world.md`.
//!
//! # Example
//!
//! One training interval: draw its set-up, place the world, step it and render what the
//! agent sees.
//!
//! ```
//! use std::sync::Arc;
//! use aec_icub::{EyeCommand, TrainingDrawValidParams, World, WorldParams};
//! use aec_render::Texture;
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//!
//! let params = WorldParams::default().check()?;
//! let textures = [
//!     Arc::new(Texture::checkerboard(600, 600, 25)?),
//!     Arc::new(Texture::checkerboard(600, 600, 40)?),
//! ];
//! let background = Arc::new(Texture::checkerboard(600, 600, 60)?);
//! let mut world = World::new(
//!     params,
//!     Arc::clone(&textures[0]),
//!     background,
//!     ChaCha8Rng::seed_from_u64(1),
//! )?;
//!
//! let mut draws = ChaCha8Rng::seed_from_u64(2);
//! let setup = TrainingDrawValidParams::default().draw(textures.len(), &mut draws)?;
//! world.begin_interval(&setup, Arc::clone(&textures[setup.texture]))?;
//!
//! let roi = world.centred_roi(160, 160);
//! let (mut left, mut right) = (vec![0.0f32; roi.len()], vec![0.0f32; roi.len()]);
//! for _ in 0..40 {
//!     let outcome = world.step(EyeCommand { pan: 0.5, tilt: 0.0, vergence: -0.5 });
//!     world.render_roi(&mut left, &mut right, roi)?;
//!     if outcome.gaze_reset {
//!         // A joint left its range: the eyes look straight ahead again, still.
//!         assert_eq!(world.rig().state().pan_velocity, 0.0);
//!     }
//! }
//! let errors = world.ground_truth();
//! assert!(errors.desired_vergence_deg > 1.5 && errors.desired_vergence_deg < 3.9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod bounds;
mod error;
mod ground_truth;
mod optics;
mod protocol;
mod rig;
mod stimulus;
mod world;

pub use bounds::Bounds;
pub use error::{IcubError, IcubParamsError, Result};
pub use ground_truth::GroundTruth;
pub use optics::{
    BlurSchedule, EyeOptics, GaussianBlur, MAGNIFICATION_RANGE, MAX_BLUR_SIGMA_PX, MAX_CONTRAST,
    MAX_DEVIATION_DEG, MIN_EFFECTIVE_SIGMA_PX, OpticsParams, RECURSIVE_FROM_SIGMA_PX, unit_draw,
};
pub use protocol::{IntervalSetup, TrainingDrawParams, TrainingDrawValidParams};
pub use rig::{
    Eye, EyeCommand, EyePose, EyeRig, EyeRigParams, EyeRigValidParams, JointsOutOfRange, RigState,
    RigStepOutcome, VergenceLimit, azimuth_elevation_deg, direction, fixation_vergence_deg,
    rotation,
};
pub use stimulus::{
    Reversals, Stimulus, StimulusParams, StimulusShape, StimulusState, StimulusValidParams,
};
pub use world::{BackgroundParams, StepOutcome, World, WorldParams, WorldState, WorldValidParams};
