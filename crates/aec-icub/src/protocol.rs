//! The interval set-up of the training protocol (section 2.6; DESIGN.md "Training protocol"):
//! at the start of every interval a texture, the stimulus distance, the eyes' initial fixation
//! distance and the stimulus velocities are drawn; the stimulus starts centred.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::bounds::Bounds;
use crate::error::{IcubError, IcubParamsError};
use crate::stimulus::StimulusState;

/// Everything that defines the start of one interval (or one test trial).
///
/// [`TrainingDrawValidParams::draw`] produces it for training; the testing protocol builds it directly
/// (with explicit velocities). [`crate::World::begin_interval`] applies it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntervalSetup {
    /// Index of the stimulus texture in the caller's texture set.
    pub texture: usize,
    /// Initial stimulus position, velocity and slant/tilt (azimuth = elevation = 0 in the
    /// training protocol: the stimulus starts centred).
    pub stimulus: StimulusState,
    /// The eyes start straight ahead, fixating this distance (m), with zero velocities.
    pub fixation_distance: f64,
    /// The interval's number (training: intervals since the run's start; a test trial: its
    /// index). It picks which eyes' blurs are on (`[world.optics]`, a pure function of it and
    /// the run's optics key); nothing else reads it.
    #[serde(default)]
    pub interval: u64,
}

/// Ranges of the training draw, unchecked (defaults: the paper, section 2.6).
/// [`TrainingDrawParams::check`] turns them into a [`TrainingDrawValidParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainingDrawParams {
    /// Stimulus distance (m). Default U[1, 2.5] (the slanted/tilted variant uses [0.3, 1.5]).
    pub distance_range: Bounds,
    /// Initial fixation distance straight ahead (m). Default U[0.3, 3].
    pub fixation_range: Bounds,
    /// Horizontal (azimuth) velocity (deg/s). Default U[-7.5, 7.5].
    pub azimuth_velocity_range: Bounds,
    /// Vertical (elevation) velocity (deg/s). Default U[-7.5, 7.5].
    pub elevation_velocity_range: Bounds,
    /// Depth velocity (m/s). Default U[-0.375, 0.375].
    pub depth_velocity_range: Bounds,
    /// Slant of the plane (deg, see [`StimulusState::slant_deg`]), drawn once per interval;
    /// `None` (default): no slant.
    pub slant_range_deg: Option<Bounds>,
    /// Tilt of the plane (deg, see [`StimulusState::tilt_deg`]), drawn once per interval;
    /// `None` (default): no tilt.
    pub tilt_range_deg: Option<Bounds>,
}

impl Default for TrainingDrawParams {
    fn default() -> Self {
        Self {
            distance_range: Bounds::new(1.0, 2.5),
            fixation_range: Bounds::new(0.3, 3.0),
            azimuth_velocity_range: Bounds::symmetric(7.5),
            elevation_velocity_range: Bounds::symmetric(7.5),
            depth_velocity_range: Bounds::symmetric(0.375),
            slant_range_deg: None,
            tilt_range_deg: None,
        }
    }
}

impl TrainingDrawParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`IcubParamsError`] for an empty or non-finite range, a distance range not strictly
    /// positive, or a slant/tilt range reaching +-90 deg. Whether the ranges fit the rig and
    /// the stimulus is checked when an interval begins ([`crate::World::begin_interval`]).
    pub fn check(&self) -> Result<TrainingDrawValidParams, IcubParamsError> {
        for (name, range) in [
            ("distance_range", self.distance_range),
            ("fixation_range", self.fixation_range),
        ] {
            range.check(name)?;
            if range.min <= 0.0 {
                return Err(IcubParamsError::NotPositive {
                    name,
                    value: range.min,
                });
            }
        }
        self.azimuth_velocity_range
            .check("azimuth_velocity_range")?;
        self.elevation_velocity_range
            .check("elevation_velocity_range")?;
        self.depth_velocity_range.check("depth_velocity_range")?;
        for (name, range) in [
            ("slant_range_deg", self.slant_range_deg),
            ("tilt_range_deg", self.tilt_range_deg),
        ] {
            if let Some(range) = range {
                range.check(name)?;
                for value in [range.min, range.max] {
                    if value.abs() >= 90.0 {
                        return Err(IcubParamsError::OutOfRange {
                            name,
                            value,
                            min: -90.0,
                            max: 90.0,
                        });
                    }
                }
            }
        }
        Ok(TrainingDrawValidParams(self.clone()))
    }
}

/// The checked training draw (from [`TrainingDrawParams::check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingDrawValidParams(TrainingDrawParams);

impl Default for TrainingDrawValidParams {
    /// The paper's protocol (the defaults of [`TrainingDrawParams`]).
    fn default() -> Self {
        Self(TrainingDrawParams::default())
    }
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, range: Bounds) -> f64 {
    // Checked ranges are finite with min <= max, so the inclusive range is never empty.
    rng.random_range(range.min..=range.max)
}

impl TrainingDrawValidParams {
    /// The checked ranges.
    pub fn params(&self) -> &TrainingDrawParams {
        &self.0
    }

    /// Draws the set-up of one training interval: a texture index uniform in `0..n_textures`,
    /// the stimulus centred (azimuth = elevation = 0) at a uniform distance, uniform
    /// velocities, a uniform initial fixation distance, and slant/tilt if configured.
    ///
    /// The values are drawn in this fixed order (so a seed gives the same intervals in every
    /// version that keeps it): texture, distance, fixation distance, azimuth velocity,
    /// elevation velocity, depth velocity, slant (if configured), tilt (if configured).
    ///
    /// # Errors
    /// [`IcubError::NoTextures`] if `n_textures == 0`. The set-up's `interval` is 0: the
    /// caller numbers its intervals.
    pub fn draw<R: Rng + ?Sized>(
        &self,
        n_textures: usize,
        rng: &mut R,
    ) -> Result<IntervalSetup, IcubError> {
        if n_textures == 0 {
            return Err(IcubError::NoTextures);
        }
        let p = &self.0;
        let texture = rng.random_range(0..n_textures);
        let distance = uniform(rng, p.distance_range);
        let fixation_distance = uniform(rng, p.fixation_range);
        let azimuth_velocity = uniform(rng, p.azimuth_velocity_range);
        let elevation_velocity = uniform(rng, p.elevation_velocity_range);
        let depth_velocity = uniform(rng, p.depth_velocity_range);
        let slant_deg = p.slant_range_deg.map_or(0.0, |r| uniform(rng, r));
        let tilt_deg = p.tilt_range_deg.map_or(0.0, |r| uniform(rng, r));
        Ok(IntervalSetup {
            texture,
            stimulus: StimulusState {
                azimuth_deg: 0.0,
                elevation_deg: 0.0,
                distance,
                azimuth_velocity,
                elevation_velocity,
                depth_velocity,
                slant_deg,
                tilt_deg,
            },
            fixation_distance,
            interval: 0,
        })
    }
}
