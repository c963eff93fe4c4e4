//! Errors of the crate: [`IcubParamsError`] for parameters that fail their check, [`IcubError`]
//! for everything else.

use thiserror::Error;

/// A parameter value that fails its check (out of range, not finite, or inconsistent with
/// another value). Every variant names the parameter and the offending value.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IcubParamsError {
    /// A value that must be finite is NaN or infinite.
    #[error("parameter `{name}` must be finite, got {value}")]
    NotFinite {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A value that must be strictly positive is not.
    #[error("parameter `{name}` must be > 0, got {value}")]
    NotPositive {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A value lies outside the range the parameter allows.
    #[error("parameter `{name}` = {value} lies outside the allowed range [{min}, {max}]")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A range whose lower bound exceeds its upper bound.
    #[error("range `{name}` is empty: min {min} > max {max}")]
    EmptyRange {
        /// The parameter.
        name: &'static str,
        /// The lower bound given.
        min: f64,
        /// The upper bound given.
        max: f64,
    },
    /// An image size with a zero side.
    #[error("image size must be at least 1 x 1 px, got {width} x {height}")]
    ZeroImageSize {
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
    },
    /// A joint range that does not contain the gaze the reset returns to (straight ahead, pan =
    /// tilt = 0), so that a reset would immediately leave the range again.
    #[error("range `{name}` = [{min}, {max}] deg must contain 0 (the straight-ahead reset gaze)")]
    RangeExcludesStraightAhead {
        /// The joint range.
        name: &'static str,
        /// Its lower bound.
        min: f64,
        /// Its upper bound.
        max: f64,
    },
    /// The vergence range does not contain the vergence of every reset fixation distance, so a
    /// gaze reset could land outside the vergence range.
    #[error(
        "reset fixation distances [{fixation_min}, {fixation_max}] m need vergence \
         [{needed_min}, {needed_max}] deg, outside the vergence range [{vergence_min}, {vergence_max}] deg"
    )]
    ResetOutsideVergenceRange {
        /// Nearest reset fixation distance (m).
        fixation_min: f64,
        /// Farthest reset fixation distance (m).
        fixation_max: f64,
        /// Vergence needed to fixate the farthest reset distance (deg).
        needed_min: f64,
        /// Vergence needed to fixate the nearest reset distance (deg).
        needed_max: f64,
        /// Vergence range lower bound (deg).
        vergence_min: f64,
        /// Vergence range upper bound (deg).
        vergence_max: f64,
    },
    /// The background plane does not cover the field of view of every reachable eye pose.
    #[error(
        "background plane of width {width} m at {distance} m does not cover the view: it needs width {needed} m"
    )]
    BackgroundTooSmall {
        /// Background distance given (m).
        distance: f64,
        /// Background width given (m).
        width: f64,
        /// Width needed to cover every image corner at every joint-range extreme (m; infinite if
        /// some view ray does not reach the plane at all).
        needed: f64,
    },
    /// A per-interval blur probability other than 1 under the strictly alternating schedule
    /// (which decides alone when each eye's blur is on).
    #[error(
        "parameter `{name}` = {value} must be 1 under `optics.schedule = \"alternating\"` \
         (the schedule alone decides when each blur is on)"
    )]
    ProbabilityUnderAlternating {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The background is not behind the whole stimulus range.
    #[error(
        "background at {background} m must lie behind the farthest stimulus point ({farthest} m)"
    )]
    BackgroundNotBehindStimulus {
        /// Background distance given (m).
        background: f64,
        /// Farthest point the stimulus can reach (m).
        farthest: f64,
    },
}

/// Errors of the world simulation other than parameter checks.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IcubError {
    /// A parameter failed its check.
    #[error(transparent)]
    Params(#[from] IcubParamsError),
    /// A rig state (joint angle or velocity) that is not finite or outside the joint ranges.
    #[error("rig state `{joint}` = {value} is not finite or outside its range [{min}, {max}]")]
    RigStateOutOfRange {
        /// The joint angle or velocity.
        joint: &'static str,
        /// The value given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A point the eyes cannot fixate (behind or between the eyes, or needing joint angles
    /// outside the ranges).
    #[error("cannot fixate point ({x}, {y}, {z}) m: {reason}")]
    CannotFixate {
        /// Head-frame x of the point (m).
        x: f64,
        /// Head-frame y of the point (m).
        y: f64,
        /// Head-frame z of the point (m).
        z: f64,
        /// Why not.
        reason: &'static str,
    },
    /// A stimulus state outside the stimulus ranges or not finite.
    #[error("stimulus `{field}` = {value} is not finite or outside its range [{min}, {max}]")]
    StimulusOutOfRange {
        /// The stimulus coordinate or velocity.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// `aec-render` rejected a surface.
    #[error(transparent)]
    Surface(#[from] aec_render::SurfaceError),
    /// `aec-render` rejected the camera.
    #[error(transparent)]
    Camera(#[from] aec_render::CameraError),
    /// `aec-render` could not render (ROI outside the frame, wrong buffer length).
    #[error(transparent)]
    Render(#[from] aec_render::RenderError),
    /// The training draw was asked to pick from an empty texture set.
    #[error("cannot draw an interval from an empty texture set")]
    NoTextures,
}

/// Result alias of the crate.
pub type Result<T, E = IcubError> = std::result::Result<T, E>;
