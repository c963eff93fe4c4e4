//! The iCub eye rig: parameters, joint state, kinematics, joint limits and the gaze reset
//! (sections 2.2 and 2.6 of the paper; DESIGN.md "aec-icub").
//!
//! # Head frame
//! Right-handed, metres: `x` to the right, `y` down, `z` forward (straight ahead). The
//! cyclopean point (midway between the eyes) is the origin; the left eye's centre is at
//! `(-baseline/2, 0, 0)`, the right eye's at `(+baseline/2, 0, 0)`.
//!
//! # Joint angles (degrees)
//! - `tilt` rotates both eyes about the head's `x` axis (the line through both eye centres, so
//!   the centres do not move); positive tilt looks up.
//! - each eye then turns about its own (tilted) vertical axis by its azimuth, positive to the
//!   right: left azimuth = `pan + vergence / 2`, right azimuth = `pan - vergence / 2`, so a
//!   positive vergence turns both eyes nasally (converging).
//!
//! The eye-to-head rotation is therefore `R_x(tilt) R_y(azimuth)` with the standard
//! right-handed rotation matrices; its columns are the eye camera's right, down and forward
//! (optical axis) directions in the head frame. A head-frame direction with azimuth `a` and
//! elevation `e` is `R_x(e) R_y(a) (0, 0, 1)`, so a rig at pan = `a`, tilt = `e` looks along it
//! with its cyclopean line of sight.

use glam::{DMat3, DVec2, DVec3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::bounds::Bounds;
use crate::error::{IcubError, IcubParamsError};

/// Vergence (deg) that fixates a point straight ahead at `distance` m with eyes `baseline` m
/// apart: `xi* = 2 atan(d_E / (2 d_O))` (eq. 15).
pub fn fixation_vergence_deg(baseline: f64, distance: f64) -> f64 {
    2.0 * (baseline / (2.0 * distance)).atan().to_degrees()
}

/// Unit head-frame direction of azimuth `azimuth_deg` (positive right) and elevation
/// `elevation_deg` (positive up): `R_x(elevation) R_y(azimuth) (0, 0, 1)`.
pub fn direction(azimuth_deg: f64, elevation_deg: f64) -> DVec3 {
    rotation(azimuth_deg, elevation_deg) * DVec3::Z
}

/// Rotation `R_x(elevation) R_y(azimuth)` (angles in degrees).
pub fn rotation(azimuth_deg: f64, elevation_deg: f64) -> DMat3 {
    DMat3::from_rotation_x(elevation_deg.to_radians())
        * DMat3::from_rotation_y(azimuth_deg.to_radians())
}

/// Azimuth and elevation (deg) of a head-frame direction (any length > 0), the inverse of
/// [`direction`]: elevation about the `x` axis, then azimuth about the tilted vertical axis.
pub fn azimuth_elevation_deg(v: DVec3) -> (f64, f64) {
    let elevation = (-v.y).atan2(v.z);
    let forward = (v.y * v.y + v.z * v.z).sqrt();
    let azimuth = v.x.atan2(forward);
    (azimuth.to_degrees(), elevation.to_degrees())
}

/// Parameters of the eye rig, unchecked (defaults: the paper's iCub, section 2.2 and 2.6).
/// [`EyeRigParams::check`] turns them into [`EyeRigValidParams`].
///
/// Angles in degrees, lengths in metres, times in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EyeRigParams {
    /// Image width (px). Default 320.
    pub width: usize,
    /// Image height (px). Default 240.
    pub height: usize,
    /// Horizontal field of view (deg), in (0, 180). Default 90.
    pub horizontal_fov_deg: f64,
    /// Distance between the eye centres `d_E` (m). Default 0.068.
    pub baseline: f64,
    /// Pan range (deg); must contain 0. Default [-15, 15].
    pub pan_range_deg: Bounds,
    /// Tilt range (deg); must contain 0. Default [-15, 15].
    pub tilt_range_deg: Bounds,
    /// Vergence range (deg), within [0, 180). Default [0.2, 16.3].
    pub vergence_range_deg: Bounds,
    /// Velocity change (deg/s) per unit of pan/tilt action. Default 1.
    pub pan_tilt_gain: f64,
    /// Duration of one iteration (s). Default 0.1.
    pub iteration_s: f64,
    /// Fixation distances (m) a gaze reset draws uniformly from. Default [0.3, 3].
    pub reset_fixation_range: Bounds,
    /// What a vergence outside its range does. Default [`VergenceLimit::Reset`] (section 2.6:
    /// every joint limit resets the gaze).
    pub vergence_limit: VergenceLimit,
}

/// What happens when a vergence action leaves the vergence range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VergenceLimit {
    /// A gaze reset, as for pan and tilt (the paper, section 2.6).
    #[default]
    Reset,
    /// The vergence stops at the bound it passed; no reset (the lab's discrete MATLAB model,
    /// `OESDiscrete.m`: `max(0.01, angle + command)`). A non-finite vergence still resets.
    Clamp,
}

impl Default for EyeRigParams {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            horizontal_fov_deg: 90.0,
            baseline: 0.068,
            pan_range_deg: Bounds::symmetric(15.0),
            tilt_range_deg: Bounds::symmetric(15.0),
            vergence_range_deg: Bounds::new(0.2, 16.3),
            pan_tilt_gain: 1.0,
            iteration_s: 0.1,
            reset_fixation_range: Bounds::new(0.3, 3.0),
            vergence_limit: VergenceLimit::Reset,
        }
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), IcubParamsError> {
    if !value.is_finite() {
        return Err(IcubParamsError::NotFinite { name, value });
    }
    if value <= 0.0 {
        return Err(IcubParamsError::NotPositive { name, value });
    }
    Ok(())
}

impl EyeRigParams {
    /// Checks every value and their consistency.
    ///
    /// # Errors
    /// [`IcubParamsError`] naming the first bad value: a zero image side, a FOV outside
    /// (0, 180) deg, a non-positive baseline, gain or iteration time, an empty or non-finite
    /// range, a pan/tilt range without 0, a vergence range outside [0, 180) deg, or a reset
    /// fixation range whose vergences (eq. 15) leave the vergence range.
    pub fn check(&self) -> Result<EyeRigValidParams, IcubParamsError> {
        if self.width == 0 || self.height == 0 {
            return Err(IcubParamsError::ZeroImageSize {
                width: self.width,
                height: self.height,
            });
        }
        let fov = self.horizontal_fov_deg;
        if !fov.is_finite() {
            return Err(IcubParamsError::NotFinite {
                name: "horizontal_fov_deg",
                value: fov,
            });
        }
        if fov <= 0.0 || fov >= 180.0 {
            return Err(IcubParamsError::OutOfRange {
                name: "horizontal_fov_deg",
                value: fov,
                min: 0.0,
                max: 180.0,
            });
        }
        positive("baseline", self.baseline)?;
        positive("pan_tilt_gain", self.pan_tilt_gain)?;
        positive("iteration_s", self.iteration_s)?;
        for (name, range) in [
            ("pan_range_deg", self.pan_range_deg),
            ("tilt_range_deg", self.tilt_range_deg),
        ] {
            range.check(name)?;
            if !range.contains(0.0) {
                return Err(IcubParamsError::RangeExcludesStraightAhead {
                    name,
                    min: range.min,
                    max: range.max,
                });
            }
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
        let vergence = self.vergence_range_deg;
        vergence.check("vergence_range_deg")?;
        for value in [vergence.min, vergence.max] {
            if !(0.0..180.0).contains(&value) {
                return Err(IcubParamsError::OutOfRange {
                    name: "vergence_range_deg",
                    value,
                    min: 0.0,
                    max: 180.0,
                });
            }
        }
        let reset = self.reset_fixation_range;
        reset.check("reset_fixation_range")?;
        positive("reset_fixation_range.min", reset.min)?;
        let needed_min = fixation_vergence_deg(self.baseline, reset.max);
        let needed_max = fixation_vergence_deg(self.baseline, reset.min);
        if !vergence.contains(needed_min) || !vergence.contains(needed_max) {
            return Err(IcubParamsError::ResetOutsideVergenceRange {
                fixation_min: reset.min,
                fixation_max: reset.max,
                needed_min,
                needed_max,
                vergence_min: vergence.min,
                vergence_max: vergence.max,
            });
        }
        Ok(EyeRigValidParams(self.clone()))
    }
}

/// Checked eye-rig parameters (from [`EyeRigParams::check`]); read them with the getters.
#[derive(Debug, Clone, PartialEq)]
pub struct EyeRigValidParams(EyeRigParams);

impl Default for EyeRigValidParams {
    /// The paper's iCub (the defaults of [`EyeRigParams`]).
    fn default() -> Self {
        Self(EyeRigParams::default())
    }
}

impl EyeRigValidParams {
    /// The checked values as a plain parameter struct.
    pub fn params(&self) -> &EyeRigParams {
        &self.0
    }
    /// Image width (px).
    pub fn width(&self) -> usize {
        self.0.width
    }
    /// Image height (px).
    pub fn height(&self) -> usize {
        self.0.height
    }
    /// Horizontal field of view (deg).
    pub fn horizontal_fov_deg(&self) -> f64 {
        self.0.horizontal_fov_deg
    }
    /// Focal length in pixels: `(width / 2) / tan(fov / 2)` (160 px for the iCub).
    pub fn focal_px(&self) -> f64 {
        0.5 * self.0.width as f64 / (0.5 * self.0.horizontal_fov_deg.to_radians()).tan()
    }
    /// Eye separation `d_E` (m).
    pub fn baseline(&self) -> f64 {
        self.0.baseline
    }
    /// Pan range (deg).
    pub fn pan_range_deg(&self) -> Bounds {
        self.0.pan_range_deg
    }
    /// Tilt range (deg).
    pub fn tilt_range_deg(&self) -> Bounds {
        self.0.tilt_range_deg
    }
    /// Vergence range (deg).
    pub fn vergence_range_deg(&self) -> Bounds {
        self.0.vergence_range_deg
    }
    /// Velocity change (deg/s) per unit of pan/tilt action.
    pub fn pan_tilt_gain(&self) -> f64 {
        self.0.pan_tilt_gain
    }
    /// Duration of one iteration (s).
    pub fn iteration_s(&self) -> f64 {
        self.0.iteration_s
    }
    /// Range of the fixation distance drawn at a gaze reset (m).
    pub fn reset_fixation_range(&self) -> Bounds {
        self.0.reset_fixation_range
    }
    /// What a vergence outside its range does.
    pub fn vergence_limit(&self) -> VergenceLimit {
        self.0.vergence_limit
    }
}

/// One eye of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Eye {
    /// The left eye, at `x = -baseline / 2`.
    Left,
    /// The right eye, at `x = +baseline / 2`.
    Right,
}

/// The joint state of the rig: angles in degrees, velocities in deg/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigState {
    /// Common azimuth (version) of both eyes (deg, positive right).
    pub pan: f64,
    /// Common elevation of both eyes (deg, positive up).
    pub tilt: f64,
    /// Angle between the lines of sight (deg, positive converging).
    pub vergence: f64,
    /// Pan velocity (deg/s).
    pub pan_velocity: f64,
    /// Tilt velocity (deg/s).
    pub tilt_velocity: f64,
}

/// The actions of one iteration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EyeCommand {
    /// Pan action: changes the pan velocity by `pan_tilt_gain * pan` deg/s.
    pub pan: f64,
    /// Tilt action: changes the tilt velocity by `pan_tilt_gain * tilt` deg/s.
    pub tilt: f64,
    /// Vergence action: changes the vergence angle by `vergence` deg.
    pub vergence: f64,
}

/// Which joints were outside their range after integration (each `true` joint triggered the
/// gaze reset).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct JointsOutOfRange {
    /// Pan left its range.
    pub pan: bool,
    /// Tilt left its range.
    pub tilt: bool,
    /// Vergence left its range.
    pub vergence: bool,
}

impl JointsOutOfRange {
    /// Whether any joint left its range.
    pub fn any(&self) -> bool {
        self.pan || self.tilt || self.vergence
    }
}

/// What one [`EyeRig::step`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RigStepOutcome {
    /// The joints that left their range (all `false` if no reset happened).
    pub out_of_range: JointsOutOfRange,
    /// The fixation distance (m) drawn by the gaze reset, if one happened.
    pub reset_fixation_distance: Option<f64>,
}

impl RigStepOutcome {
    /// Whether the gaze was reset.
    pub fn gaze_reset(&self) -> bool {
        self.reset_fixation_distance.is_some()
    }
}

/// Position and orientation of one eye camera in the head frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EyePose {
    /// Centre of the eye (m, head frame).
    pub position: DVec3,
    /// Eye-to-head rotation `R_x(tilt) R_y(azimuth)`: columns are the camera's right, down and
    /// forward (optical axis) directions in the head frame.
    pub rotation: DMat3,
}

impl EyePose {
    /// Projects a head-frame point into this eye's image (pixel coordinates, principal point at
    /// `(width / 2, height / 2)`, y down); `None` if the point is not in front of the eye.
    pub fn project(&self, point: DVec3, params: &EyeRigValidParams) -> Option<DVec2> {
        let p = self.rotation.transpose() * (point - self.position);
        if p.z <= 0.0 {
            return None;
        }
        let f = params.focal_px();
        Some(DVec2::new(
            0.5 * params.width() as f64 + f * p.x / p.z,
            0.5 * params.height() as f64 + f * p.y / p.z,
        ))
    }
}

/// The iCub eye rig: checked parameters plus the joint state.
///
/// Pan and tilt are velocity-controlled, vergence is position-controlled; see [`EyeRig::step`]
/// for one iteration.
///
/// ```
/// use aec_icub::{Eye, EyeRig, EyeRigParams, fixation_vergence_deg};
/// use glam::DVec3;
///
/// // The paper's rig (d_E = 0.068 m), fixating 1 m straight ahead.
/// let mut rig = EyeRig::new(EyeRigParams::default().check()?, 1.0)?;
/// assert!((rig.state().vergence - fixation_vergence_deg(0.068, 1.0)).abs() < 1e-12);
///
/// // Aim both eyes at a point 2 m ahead, 0.3 m to the right: pan turns right, and each eye's
/// // azimuth is pan +- vergence / 2.
/// rig.aim_at(DVec3::new(0.3, 0.0, 2.0))?;
/// let s = rig.state();
/// assert!(s.pan > 0.0);
/// assert!((rig.eye_azimuth_deg(Eye::Left) - (s.pan + s.vergence / 2.0)).abs() < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct EyeRig {
    params: EyeRigValidParams,
    state: RigState,
}

impl EyeRig {
    /// A rig looking straight ahead with zero velocities, fixating a point `fixation_distance`
    /// m straight ahead.
    ///
    /// # Errors
    /// [`IcubError::RigStateOutOfRange`] if the needed vergence (eq. 15) is outside the
    /// vergence range (or the distance is not positive and finite).
    pub fn new(params: EyeRigValidParams, fixation_distance: f64) -> Result<Self, IcubError> {
        let mut rig = Self {
            params,
            state: RigState {
                pan: 0.0,
                tilt: 0.0,
                vergence: 0.0,
                pan_velocity: 0.0,
                tilt_velocity: 0.0,
            },
        };
        rig.look_straight_ahead(fixation_distance)?;
        Ok(rig)
    }

    /// The checked parameters.
    pub fn params(&self) -> &EyeRigValidParams {
        &self.params
    }

    /// The joint state.
    pub fn state(&self) -> RigState {
        self.state
    }

    /// Sets the joint state.
    ///
    /// # Errors
    /// [`IcubError::RigStateOutOfRange`] if an angle is outside its range or a value is not
    /// finite; the state is unchanged then.
    pub fn set_state(&mut self, state: RigState) -> Result<(), IcubError> {
        let p = &self.params;
        let unbounded = Bounds::new(f64::MIN, f64::MAX);
        for (joint, value, range) in [
            ("pan", state.pan, p.pan_range_deg()),
            ("tilt", state.tilt, p.tilt_range_deg()),
            ("vergence", state.vergence, p.vergence_range_deg()),
            ("pan_velocity", state.pan_velocity, unbounded),
            ("tilt_velocity", state.tilt_velocity, unbounded),
        ] {
            if !range.contains(value) {
                return Err(IcubError::RigStateOutOfRange {
                    joint,
                    value,
                    min: range.min,
                    max: range.max,
                });
            }
        }
        self.state = state;
        Ok(())
    }

    /// Looks straight ahead (pan = tilt = 0), zero velocities, vergence fixating a point
    /// `distance` m straight ahead (eq. 15).
    ///
    /// # Errors
    /// [`IcubError::RigStateOutOfRange`] if that vergence is outside the vergence range.
    pub fn look_straight_ahead(&mut self, distance: f64) -> Result<(), IcubError> {
        self.set_state(RigState {
            pan: 0.0,
            tilt: 0.0,
            vergence: fixation_vergence_deg(self.params.baseline(), distance),
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        })
    }

    /// Joint angles (pan, tilt, vergence in deg) whose lines of sight both pass exactly through
    /// the head-frame point `point`.
    ///
    /// Tilt is the point's elevation about the eye axis; in the tilted frame each eye's azimuth
    /// points at the point, and pan / vergence are the mean / difference of the two azimuths.
    ///
    /// # Errors
    /// [`IcubError::CannotFixate`] if the point is not in front of both eyes.
    pub fn fixation_angles(&self, point: DVec3) -> Result<(f64, f64, f64), IcubError> {
        let cannot = |reason| IcubError::CannotFixate {
            x: point.x,
            y: point.y,
            z: point.z,
            reason,
        };
        if !point.is_finite() {
            return Err(cannot("not finite"));
        }
        // `+ 0.0` turns the -0 of a point exactly straight ahead into +0.
        let tilt = (-point.y).atan2(point.z) + 0.0;
        // Depth of the point in the tilted frame (its y' is 0 by construction).
        let depth = (point.y * point.y + point.z * point.z).sqrt();
        if depth <= 0.0 {
            return Err(cannot("on the eye axis"));
        }
        let half = 0.5 * self.params.baseline();
        let left = (point.x + half).atan2(depth);
        let right = (point.x - half).atan2(depth);
        let to_deg = f64::to_degrees;
        Ok((
            to_deg(0.5 * (left + right)),
            to_deg(tilt),
            to_deg(left - right),
        ))
    }

    /// Points both eyes exactly at the head-frame point `point` (see
    /// [`EyeRig::fixation_angles`]), zero velocities.
    ///
    /// # Errors
    /// [`IcubError::CannotFixate`] if the point is not in front of both eyes, or
    /// [`IcubError::RigStateOutOfRange`] if the angles are outside the joint ranges.
    pub fn aim_at(&mut self, point: DVec3) -> Result<(), IcubError> {
        let (pan, tilt, vergence) = self.fixation_angles(point)?;
        self.set_state(RigState {
            pan,
            tilt,
            vergence,
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        })
    }

    /// Azimuth (deg) of one eye: `pan + vergence / 2` (left) or `pan - vergence / 2` (right).
    pub fn eye_azimuth_deg(&self, eye: Eye) -> f64 {
        match eye {
            Eye::Left => self.state.pan + 0.5 * self.state.vergence,
            Eye::Right => self.state.pan - 0.5 * self.state.vergence,
        }
    }

    /// Pose of one eye in the head frame.
    pub fn eye_pose(&self, eye: Eye) -> EyePose {
        let half = 0.5 * self.params.baseline();
        let x = match eye {
            Eye::Left => -half,
            Eye::Right => half,
        };
        EyePose {
            position: DVec3::new(x, 0.0, 0.0),
            rotation: rotation(self.eye_azimuth_deg(eye), self.state.tilt),
        }
    }

    /// Unit direction of the cyclopean line of sight, `R_x(tilt) R_y(pan) (0, 0, 1)`.
    pub fn gaze_direction(&self) -> DVec3 {
        direction(self.state.pan, self.state.tilt)
    }

    /// The point where both lines of sight meet (they always lie in one plane, the tilted
    /// horizontal plane); `None` if they do not converge in front of the eyes (vergence <= 0).
    pub fn fixation_point(&self) -> Option<DVec3> {
        let half = 0.5 * self.params.baseline();
        let left = self.eye_azimuth_deg(Eye::Left).to_radians();
        let right = self.eye_azimuth_deg(Eye::Right).to_radians();
        // In the tilted frame: x = -half + t tan(left) = half + t tan(right) at depth t.
        let denominator = left.tan() - right.tan();
        if denominator.is_nan() || denominator <= 0.0 {
            return None;
        }
        let depth = 2.0 * half / denominator;
        let local = DVec3::new(-half + depth * left.tan(), 0.0, depth);
        Some(DMat3::from_rotation_x(self.state.tilt.to_radians()) * local)
    }

    /// One iteration of the joints, in this order:
    /// 1. apply the actions: pan/tilt velocity `+= gain * action` (deg/s), vergence `+=` action
    ///    (deg), clamped to its range under [`VergenceLimit::Clamp`];
    /// 2. integrate: pan/tilt `+=` velocity * iteration time;
    /// 3. limit check: if any joint is outside its range (or not finite, e.g. after a NaN
    ///    action), zero the velocities and reset the gaze: straight ahead, vergence fixating a
    ///    distance drawn uniformly from the reset fixation range with `rng` (eq. 15).
    ///
    /// `rng` is used only when a reset happens.
    pub fn step<R: Rng + ?Sized>(&mut self, command: EyeCommand, rng: &mut R) -> RigStepOutcome {
        let p = &self.params;
        let s = &mut self.state;
        s.pan_velocity += p.pan_tilt_gain() * command.pan;
        s.tilt_velocity += p.pan_tilt_gain() * command.tilt;
        s.vergence += command.vergence;
        let vergence_range = p.vergence_range_deg();
        if p.vergence_limit() == VergenceLimit::Clamp && s.vergence.is_finite() {
            s.vergence = s.vergence.clamp(vergence_range.min, vergence_range.max);
        }
        s.pan += s.pan_velocity * p.iteration_s();
        s.tilt += s.tilt_velocity * p.iteration_s();
        let out_of_range = JointsOutOfRange {
            pan: !p.pan_range_deg().contains(s.pan) || !s.pan_velocity.is_finite(),
            tilt: !p.tilt_range_deg().contains(s.tilt) || !s.tilt_velocity.is_finite(),
            vergence: !vergence_range.contains(s.vergence),
        };
        if !out_of_range.any() {
            return RigStepOutcome::default();
        }
        let distance = self.reset_gaze(rng);
        RigStepOutcome {
            out_of_range,
            reset_fixation_distance: Some(distance),
        }
    }

    /// The gaze reset: zero velocities, straight ahead, vergence fixating a distance drawn
    /// uniformly from the reset fixation range. Returns the distance.
    pub fn reset_gaze<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f64 {
        let range = self.params.reset_fixation_range();
        let distance = rng.random_range(range.min..=range.max);
        self.state = RigState {
            pan: 0.0,
            tilt: 0.0,
            vergence: fixation_vergence_deg(self.params.baseline(), distance),
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        };
        distance
    }
}
