//! Pinhole camera: intrinsics (width, height, horizontal field of view) and pose.
//!
//! See the crate docs ("Frames and pixels") for the frame convention; in short the camera frame
//! is x right, y down, z forward (optical axis), the world frame uses the same axes when the pose
//! rotation is the identity, and pixel `(x, y)` has its centre at image point
//! `(x + 0.5, y + 0.5)` with the principal point at `(W/2, H/2)`.

use glam::{DMat3, DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::CameraError;
use crate::ray::Ray;

/// Position and orientation of a camera (or of any local frame) in the world.
///
/// `rotation` maps camera-frame vectors to world-frame vectors: the columns of
/// `DMat3::from_quat(rotation)` are the camera's right (x), down (y) and forward (z) axes
/// expressed in world coordinates. A world point `p` has camera coordinates
/// `rotation.inverse() * (p - position)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Optical centre in world coordinates (metres).
    pub position: DVec3,
    /// Camera-to-world rotation (unit quaternion).
    pub rotation: DQuat,
}

impl Default for Pose {
    /// At the world origin, looking along world +z (forward), world +y down in the image.
    fn default() -> Self {
        Self {
            position: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
        }
    }
}

impl Pose {
    /// A pose from a position and a camera-to-world rotation.
    pub fn new(position: DVec3, rotation: DQuat) -> Self {
        Self { position, rotation }
    }

    /// A camera at `position` looking at `target`, with `up` (world) pointing up in the image
    /// as far as possible (the world "up" of this crate is `-y`, i.e. `DVec3::NEG_Y`).
    ///
    /// # Errors
    /// [`CameraError::DegenerateLookAt`] if `target == position`, or `up` is (anti)parallel to
    /// the viewing direction, or any input is not finite.
    pub fn look_at(position: DVec3, target: DVec3, up: DVec3) -> Result<Self, CameraError> {
        let forward = (target - position).normalize_or_zero();
        let right = ((-up).cross(forward)).normalize_or_zero();
        if forward == DVec3::ZERO || right == DVec3::ZERO || !position.is_finite() {
            return Err(CameraError::DegenerateLookAt {
                position: position.to_array(),
                target: target.to_array(),
                up: up.to_array(),
            });
        }
        let down = forward.cross(right);
        let m = DMat3::from_cols(right, down, forward);
        Ok(Self {
            position,
            rotation: DQuat::from_mat3(&m).normalize(),
        })
    }

    /// The rotation as a matrix whose columns are the local x (right), y (down) and z (forward)
    /// axes in world coordinates.
    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// World coordinates of a point given in this pose's local frame.
    pub fn to_world(&self, local: DVec3) -> DVec3 {
        self.position + self.rotation * local
    }

    /// Local (camera-frame) coordinates of a world point.
    pub fn to_local(&self, world: DVec3) -> DVec3 {
        self.rotation.inverse() * (world - self.position)
    }
}

/// A pinhole camera with square pixels.
///
/// The focal length in pixels is `f = (W / 2) / tan(hfov / 2)`; the vertical field of view
/// follows from the height: `vfov = 2 atan((H / 2) / f)`. The iCub cameras of the paper
/// (section 2.2) are `Camera::new(320, 240, 90f64.to_radians(), pose)`, so `f = 160` px.
///
/// Not deserialisable on purpose (that would bypass the checks): configs hold the intrinsics
/// and call [`Camera::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    width: usize,
    height: usize,
    horizontal_fov: f64,
    focal_px: f64,
    /// Where the camera is and where it looks. Assigning it directly is allowed for speed (the
    /// rig moves the eyes every iteration); the rotation must then be a unit quaternion, as
    /// glam's constructors and products of them give. [`Camera::set_pose`] checks it.
    pub pose: Pose,
}

impl Camera {
    /// A camera of `width` x `height` pixels with the given horizontal field of view (radians).
    ///
    /// # Errors
    /// [`CameraError::ZeroSize`] for a zero width or height, [`CameraError::FieldOfView`] unless
    /// `0 < horizontal_fov < pi`, [`CameraError::NonFinitePose`] for a pose with NaN/inf or a
    /// rotation that is not a unit quaternion (|q| off by more than 1e-6).
    pub fn new(
        width: usize,
        height: usize,
        horizontal_fov: f64,
        pose: Pose,
    ) -> Result<Self, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::ZeroSize { width, height });
        }
        if !(horizontal_fov > 0.0 && horizontal_fov < std::f64::consts::PI) {
            return Err(CameraError::FieldOfView { horizontal_fov });
        }
        check_pose(&pose)?;
        let focal_px = (width as f64 / 2.0) / (horizontal_fov / 2.0).tan();
        Ok(Self {
            width,
            height,
            horizontal_fov,
            focal_px,
            pose,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Horizontal field of view (radians).
    pub fn horizontal_fov(&self) -> f64 {
        self.horizontal_fov
    }

    /// Vertical field of view (radians), `2 atan((H/2) / f)`.
    pub fn vertical_fov(&self) -> f64 {
        2.0 * ((self.height as f64 / 2.0) / self.focal_px).atan()
    }

    /// Focal length in pixels, `(W/2) / tan(hfov/2)`.
    pub fn focal_length_px(&self) -> f64 {
        self.focal_px
    }

    /// Principal point `(W/2, H/2)` in continuous image coordinates (between the four central
    /// pixels for even sizes).
    pub fn principal_point(&self) -> DVec2 {
        DVec2::new(self.width as f64 / 2.0, self.height as f64 / 2.0)
    }

    /// Sets the pose after checking it (see [`Camera::new`]).
    ///
    /// # Errors
    /// [`CameraError::NonFinitePose`].
    pub fn set_pose(&mut self, pose: Pose) -> Result<(), CameraError> {
        check_pose(&pose)?;
        self.pose = pose;
        Ok(())
    }

    /// Camera-frame direction (not normalised, z component exactly 1) through the continuous
    /// image point `p` (pixel `(x, y)` is centred at `(x + 0.5, y + 0.5)`).
    pub fn direction_camera(&self, p: DVec2) -> DVec3 {
        let c = self.principal_point();
        DVec3::new(
            (p.x - c.x) / self.focal_px,
            (p.y - c.y) / self.focal_px,
            1.0,
        )
    }

    /// World ray through the continuous image point `p`. The direction is the camera-frame
    /// direction of [`Camera::direction_camera`] rotated into the world, so its ray parameter
    /// `t` is the depth along the optical axis.
    pub fn ray_through(&self, p: DVec2) -> Ray {
        Ray {
            origin: self.pose.position,
            dir: self.pose.rotation * self.direction_camera(p),
        }
    }

    /// World ray through the centre of pixel `(x, y)` (row 0 at the top).
    pub fn pixel_ray(&self, x: usize, y: usize) -> Ray {
        self.ray_through(DVec2::new(x as f64 + 0.5, y as f64 + 0.5))
    }

    /// Projects a world point to continuous image coordinates, or `None` if it is not in front
    /// of the camera (camera-frame z <= 0). Points outside the frame still project (the result
    /// may lie outside `[0, W] x [0, H]`).
    pub fn project(&self, world: DVec3) -> Option<DVec2> {
        let q = self.pose.to_local(world);
        if q.z <= 0.0 {
            return None;
        }
        let c = self.principal_point();
        Some(DVec2::new(
            c.x + self.focal_px * q.x / q.z,
            c.y + self.focal_px * q.y / q.z,
        ))
    }
}

fn check_pose(pose: &Pose) -> Result<(), CameraError> {
    let q = pose.rotation;
    if !pose.position.is_finite() || !q.is_finite() || (q.length() - 1.0).abs() > 1e-6 {
        return Err(CameraError::NonFinitePose {
            position: pose.position.to_array(),
            rotation: q.to_array(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn icub() -> Camera {
        Camera::new(320, 240, 90f64.to_radians(), Pose::default()).unwrap()
    }

    #[test]
    fn focal_length_of_the_icub_camera_is_160_px() {
        let c = icub();
        assert!((c.focal_length_px() - 160.0).abs() < 1e-12);
        assert!((c.vertical_fov() - 2.0 * (0.75f64).atan()).abs() < 1e-12);
    }

    #[test]
    fn pixel_rays_follow_the_frame_convention() {
        let c = icub();
        // The four central pixels straddle the optical axis symmetrically.
        let d = c.pixel_ray(160, 120).dir;
        assert!((d - DVec3::new(0.5 / 160.0, 0.5 / 160.0, 1.0)).length() < 1e-15);
        let d = c.pixel_ray(159, 119).dir;
        assert!((d - DVec3::new(-0.5 / 160.0, -0.5 / 160.0, 1.0)).length() < 1e-15);
        // Right edge of the frame is at 45 degrees to the right (+x); row 0 is at the top (-y).
        let d = c.ray_through(DVec2::new(320.0, 0.0)).dir;
        assert!((d.x - 1.0).abs() < 1e-12 && (d.y + 0.75).abs() < 1e-12);
    }

    #[test]
    fn project_inverts_ray_through() {
        let pose = Pose::look_at(
            DVec3::new(0.1, -0.2, 0.3),
            DVec3::new(0.5, 0.1, 2.0),
            DVec3::NEG_Y,
        )
        .unwrap();
        let c = Camera::new(320, 240, 1.2, pose).unwrap();
        for &(x, y) in &[(0.0, 0.0), (13.25, 200.5), (160.0, 120.0), (319.9, 239.9)] {
            let p = DVec2::new(x, y);
            let r = c.ray_through(p);
            let q = c.project(r.at(2.7)).unwrap();
            assert!((q - p).length() < 1e-9, "{p} -> {q}");
        }
        assert!(
            c.project(pose.position - pose.rotation * DVec3::Z)
                .is_none()
        );
    }

    #[test]
    fn look_at_puts_the_target_at_the_principal_point_upright() {
        let target = DVec3::new(-0.4, 0.3, 1.7);
        let pose = Pose::look_at(DVec3::ZERO, target, DVec3::NEG_Y).unwrap();
        let c = Camera::new(320, 240, 90f64.to_radians(), pose).unwrap();
        let p = c.project(target).unwrap();
        assert!((p - c.principal_point()).length() < 1e-9);
        // A point above the target (world -y) appears above it in the image (smaller row).
        let above = c.project(target + DVec3::new(0.0, -0.1, 0.0)).unwrap();
        assert!(above.y < p.y);
        assert!(Pose::look_at(DVec3::ZERO, DVec3::ZERO, DVec3::NEG_Y).is_err());
        assert!(Pose::look_at(DVec3::ZERO, DVec3::NEG_Y, DVec3::NEG_Y).is_err());
    }

    #[test]
    fn glam_rotation_signs_are_as_documented() {
        // rotation_y(+a) turns the gaze to the right (+x), rotation_x(+a) turns it up (-y).
        let a = 0.3f64;
        let right = DQuat::from_rotation_y(a) * DVec3::Z;
        assert!(right.x > 0.0 && (right.x - a.sin()).abs() < 1e-15);
        let up = DQuat::from_rotation_x(a) * DVec3::Z;
        assert!(up.y < 0.0 && (up.y + a.sin()).abs() < 1e-15);
    }

    #[test]
    fn bad_intrinsics_are_typed_errors() {
        let p = Pose::default();
        assert!(matches!(
            Camera::new(0, 240, 1.0, p),
            Err(CameraError::ZeroSize { .. })
        ));
        assert!(matches!(
            Camera::new(320, 240, 3.2, p),
            Err(CameraError::FieldOfView { .. })
        ));
        assert!(matches!(
            Camera::new(320, 240, f64::NAN, p),
            Err(CameraError::FieldOfView { .. })
        ));
        let bad = Pose::new(DVec3::ZERO, DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0));
        assert!(matches!(
            Camera::new(320, 240, 1.0, bad),
            Err(CameraError::NonFinitePose { .. })
        ));
    }
}
