//! The stimulus: a textured square plane (or a sphere) facing the head, moving in head-centred
//! spherical coordinates and reversing at the bounds of its ranges (section 2.2).

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::bounds::Bounds;
use crate::error::{IcubError, IcubParamsError};
use crate::rig::{direction, rotation};

/// Shape of the stimulus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StimulusShape {
    /// A square plane `width` x `width` m (1.5 m in the paper; variants 0.3, 0.5, 1.2 m),
    /// centred on the stimulus position, facing the head.
    Plane {
        /// Side length (m).
        width: f64,
    },
    /// A sphere of diameter `diameter` m whose nearest point to the cyclopean point is at the
    /// stimulus distance (its centre is `diameter / 2` farther along the same direction).
    Sphere {
        /// Diameter (m).
        diameter: f64,
    },
}

impl StimulusShape {
    /// Side length (plane) or diameter (sphere), m.
    pub fn size(&self) -> f64 {
        match *self {
            Self::Plane { width } => width,
            Self::Sphere { diameter } => diameter,
        }
    }
}

/// Parameters of the stimulus, unchecked (defaults: the paper, section 2.2).
/// [`StimulusParams::check`] turns them into [`StimulusValidParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StimulusParams {
    /// Shape and size. Default: the 1.5 m square plane.
    pub shape: StimulusShape,
    /// Head-centred azimuth range (deg, positive right), within (-90, 90). Default [-30, 30].
    pub azimuth_range_deg: Bounds,
    /// Head-centred elevation range (deg, positive up), within (-90, 90). Default [-30, 30].
    pub elevation_range_deg: Bounds,
    /// Distance range (m) of the stimulus (the object distance `d_O`, see
    /// [`Stimulus::object_distance`]). Default [1, 2.5].
    pub distance_range: Bounds,
}

impl Default for StimulusParams {
    fn default() -> Self {
        Self {
            shape: StimulusShape::Plane { width: 1.5 },
            azimuth_range_deg: Bounds::symmetric(30.0),
            elevation_range_deg: Bounds::symmetric(30.0),
            distance_range: Bounds::new(1.0, 2.5),
        }
    }
}

impl StimulusParams {
    /// Checks every value.
    ///
    /// # Errors
    /// [`IcubParamsError`] for a non-positive or non-finite size, an empty or non-finite range,
    /// an angle range reaching +-90 deg, or a distance range not strictly positive.
    pub fn check(&self) -> Result<StimulusValidParams, IcubParamsError> {
        let size = self.shape.size();
        let name = match self.shape {
            StimulusShape::Plane { .. } => "shape.width",
            StimulusShape::Sphere { .. } => "shape.diameter",
        };
        if !size.is_finite() {
            return Err(IcubParamsError::NotFinite { name, value: size });
        }
        if size <= 0.0 {
            return Err(IcubParamsError::NotPositive { name, value: size });
        }
        for (name, range) in [
            ("azimuth_range_deg", self.azimuth_range_deg),
            ("elevation_range_deg", self.elevation_range_deg),
        ] {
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
        self.distance_range.check("distance_range")?;
        if self.distance_range.min <= 0.0 {
            return Err(IcubParamsError::NotPositive {
                name: "distance_range.min",
                value: self.distance_range.min,
            });
        }
        Ok(StimulusValidParams(self.clone()))
    }
}

/// Checked stimulus parameters (from [`StimulusParams::check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StimulusValidParams(StimulusParams);

impl Default for StimulusValidParams {
    /// The paper's stimulus (the defaults of [`StimulusParams`]).
    fn default() -> Self {
        Self(StimulusParams::default())
    }
}

impl StimulusValidParams {
    /// The checked values.
    pub fn params(&self) -> &StimulusParams {
        &self.0
    }
    /// Shape and size.
    pub fn shape(&self) -> StimulusShape {
        self.0.shape
    }
    /// Azimuth range (deg).
    pub fn azimuth_range_deg(&self) -> Bounds {
        self.0.azimuth_range_deg
    }
    /// Elevation range (deg).
    pub fn elevation_range_deg(&self) -> Bounds {
        self.0.elevation_range_deg
    }
    /// Distance range (m).
    pub fn distance_range(&self) -> Bounds {
        self.0.distance_range
    }
    /// Largest distance (m) from the cyclopean point that any point of the stimulus can reach
    /// (an upper bound that holds for every slant and tilt).
    pub fn farthest_point(&self) -> f64 {
        let d = self.0.distance_range.max;
        match self.0.shape {
            StimulusShape::Plane { width } => (d * d + 0.5 * width * width).sqrt(),
            StimulusShape::Sphere { diameter } => d + diameter,
        }
    }
}

/// Position, orientation and velocity of the stimulus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StimulusState {
    /// Head-centred azimuth (deg, positive right).
    pub azimuth_deg: f64,
    /// Head-centred elevation (deg, positive up).
    pub elevation_deg: f64,
    /// Distance from the cyclopean point (m): to the plane centre, or to the sphere's nearest
    /// point.
    pub distance: f64,
    /// Azimuth velocity (deg/s).
    pub azimuth_velocity: f64,
    /// Elevation velocity (deg/s).
    pub elevation_velocity: f64,
    /// Depth velocity (m/s).
    pub depth_velocity: f64,
    /// Rotation of the plane about its own vertical axis (deg, `R_y`; positive turns the
    /// plane's right edge towards the head). 0 = facing the head.
    pub slant_deg: f64,
    /// Rotation of the plane about its own horizontal axis (deg, `R_x`; positive turns the
    /// plane's top edge towards the head). 0 = facing the head.
    pub tilt_deg: f64,
}

impl StimulusState {
    /// A static stimulus facing the head at `(azimuth_deg, elevation_deg)` and `distance` m.
    pub fn at(azimuth_deg: f64, elevation_deg: f64, distance: f64) -> Self {
        Self {
            azimuth_deg,
            elevation_deg,
            distance,
            azimuth_velocity: 0.0,
            elevation_velocity: 0.0,
            depth_velocity: 0.0,
            slant_deg: 0.0,
            tilt_deg: 0.0,
        }
    }
}

/// Which velocity components reversed at a bound during one [`Stimulus::step`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reversals {
    /// The azimuth velocity reversed.
    pub azimuth: bool,
    /// The elevation velocity reversed.
    pub elevation: bool,
    /// The depth velocity reversed.
    pub depth: bool,
}

/// The moving stimulus: checked parameters plus its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Stimulus {
    params: StimulusValidParams,
    state: StimulusState,
}

impl Stimulus {
    /// A stimulus in `state`.
    ///
    /// # Errors
    /// [`IcubError::StimulusOutOfRange`] if the position is outside the ranges, a slant/tilt is
    /// not within (-90, 90) deg, or a value is not finite.
    pub fn new(params: StimulusValidParams, state: StimulusState) -> Result<Self, IcubError> {
        let mut stimulus = Self {
            params,
            state: StimulusState::at(0.0, 0.0, 0.0),
        };
        stimulus.set_state(state)?;
        Ok(stimulus)
    }

    /// The checked parameters.
    pub fn params(&self) -> &StimulusValidParams {
        &self.params
    }

    /// The state.
    pub fn state(&self) -> StimulusState {
        self.state
    }

    /// Sets the state (see [`Stimulus::new`] for the errors; the state is unchanged on error).
    ///
    /// # Errors
    /// [`IcubError::StimulusOutOfRange`].
    pub fn set_state(&mut self, state: StimulusState) -> Result<(), IcubError> {
        let p = &self.params;
        let any = Bounds::new(f64::MIN, f64::MAX);
        let oblique = Bounds::new(-89.999_999, 89.999_999);
        for (field, value, range) in [
            ("azimuth_deg", state.azimuth_deg, p.azimuth_range_deg()),
            (
                "elevation_deg",
                state.elevation_deg,
                p.elevation_range_deg(),
            ),
            ("distance", state.distance, p.distance_range()),
            ("azimuth_velocity", state.azimuth_velocity, any),
            ("elevation_velocity", state.elevation_velocity, any),
            ("depth_velocity", state.depth_velocity, any),
            ("slant_deg", state.slant_deg, oblique),
            ("tilt_deg", state.tilt_deg, oblique),
        ] {
            if !range.contains(value) {
                return Err(IcubError::StimulusOutOfRange {
                    field,
                    value,
                    min: range.min,
                    max: range.max,
                });
            }
        }
        self.state = state;
        Ok(())
    }

    /// Moves the stimulus for `dt` s: each coordinate advances by its velocity and is reflected
    /// at the bounds of its range, reversing that velocity component.
    pub fn step(&mut self, dt: f64) -> Reversals {
        let p = &self.params;
        let s = &mut self.state;
        let mut reversals = Reversals::default();
        for (range, position, velocity, reversed) in [
            (
                p.azimuth_range_deg(),
                &mut s.azimuth_deg,
                &mut s.azimuth_velocity,
                &mut reversals.azimuth,
            ),
            (
                p.elevation_range_deg(),
                &mut s.elevation_deg,
                &mut s.elevation_velocity,
                &mut reversals.elevation,
            ),
            (
                p.distance_range(),
                &mut s.distance,
                &mut s.depth_velocity,
                &mut reversals.depth,
            ),
        ] {
            let (new_position, new_velocity) = range.reflect_move(*position, *velocity, dt);
            *reversed = new_velocity != *velocity;
            *position = new_position;
            *velocity = new_velocity;
        }
        reversals
    }

    /// The object distance `d_O` of eq. 15 (m): from the cyclopean point to the stimulus's
    /// point on its central direction (the plane centre; the sphere's nearest point).
    pub fn object_distance(&self) -> f64 {
        self.state.distance
    }

    /// Unit head-frame direction from the cyclopean point towards the stimulus,
    /// `R_x(elevation) R_y(azimuth) (0, 0, 1)`.
    pub fn direction(&self) -> DVec3 {
        direction(self.state.azimuth_deg, self.state.elevation_deg)
    }

    /// The fixation target (head frame, m): the point at the object distance along
    /// [`Stimulus::direction`] (the plane centre; the sphere's nearest point).
    pub fn target_point(&self) -> DVec3 {
        self.state.distance * self.direction()
    }

    /// Centre of the shape (head frame, m): the plane centre, or the sphere's centre.
    pub fn centre(&self) -> DVec3 {
        match self.params.shape() {
            StimulusShape::Plane { .. } => self.target_point(),
            StimulusShape::Sphere { diameter } => {
                (self.state.distance + 0.5 * diameter) * self.direction()
            }
        }
    }

    /// Orientation of the stimulus (object-to-head rotation): columns are its right, down and
    /// away-from-head directions. Unslanted, it equals the rotation of a rig looking at it
    /// (`R_x(elevation) R_y(azimuth)`), so the plane is fronto-parallel to that gaze and its
    /// visible face (normal `-column 2`) points at the cyclopean point. Slant and tilt then
    /// rotate it about its own axes: `R_x(el) R_y(az) R_y(slant) R_x(tilt)`.
    pub fn orientation(&self) -> DMat3 {
        let s = &self.state;
        rotation(s.azimuth_deg, s.elevation_deg)
            * DMat3::from_rotation_y(s.slant_deg.to_radians())
            * DMat3::from_rotation_x(s.tilt_deg.to_radians())
    }
}
