//! Ground truth for evaluation (section 3 of the paper): desired vergence (eq. 15), vergence
//! error, and pan/tilt velocity errors in deg/iteration.

use serde::{Deserialize, Serialize};

use crate::rig::{EyeRig, fixation_vergence_deg};
use crate::stimulus::Stimulus;

/// The evaluation errors of one rig/stimulus state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Object distance `d_O` (m): cyclopean point to the stimulus's fixation target (the plane
    /// centre, or the sphere's nearest point); see [`Stimulus::object_distance`]. For a
    /// fronto-parallel plane this is also the perpendicular distance to the plane.
    pub object_distance: f64,
    /// Desired vergence `xi* = 2 atan(d_E / (2 d_O))` (eq. 15), deg.
    pub desired_vergence_deg: f64,
    /// Vergence error `Delta xi = xi - xi*` (deg; positive = verged too near).
    pub vergence_error_deg: f64,
    /// Pan velocity error `Delta v` (deg/iteration): (stimulus azimuth velocity - pan velocity)
    /// times the iteration time. Positive = the stimulus runs ahead to the right.
    pub pan_velocity_error: f64,
    /// Tilt velocity error `Delta v` (deg/iteration): (stimulus elevation velocity - tilt
    /// velocity) times the iteration time. Positive = the stimulus runs ahead upwards.
    pub tilt_velocity_error: f64,
    /// Stimulus azimuth minus pan (deg): how far right of the gaze the stimulus is.
    pub azimuth_error_deg: f64,
    /// Stimulus elevation minus tilt (deg): how far above the gaze the stimulus is.
    pub elevation_error_deg: f64,
}

impl GroundTruth {
    /// The ground truth of a rig looking at a stimulus. The velocities compared are the
    /// current ones (after the last step: the eye velocities that moved the eyes in it and the
    /// stimulus velocities that will move it next, which differ from the last ones only where
    /// a component just reversed at a bound).
    pub fn of(rig: &EyeRig, stimulus: &Stimulus) -> Self {
        let r = rig.state();
        let s = stimulus.state();
        let dt = rig.params().iteration_s();
        let object_distance = stimulus.object_distance();
        let desired = fixation_vergence_deg(rig.params().baseline(), object_distance);
        Self {
            object_distance,
            desired_vergence_deg: desired,
            vergence_error_deg: r.vergence - desired,
            pan_velocity_error: (s.azimuth_velocity - r.pan_velocity) * dt,
            tilt_velocity_error: (s.elevation_velocity - r.tilt_velocity) * dt,
            azimuth_error_deg: s.azimuth_deg - r.pan,
            elevation_error_deg: s.elevation_deg - r.tilt,
        }
    }
}
