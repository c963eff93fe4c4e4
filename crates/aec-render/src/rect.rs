//! A textured rectangle of any orientation (the stimulus plane, a background wall).

use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3};

use crate::camera::Pose;
use crate::error::SurfaceError;
use crate::ray::Ray;
use crate::surface::{PlanarMap, Surface, SurfaceHit, T_MIN};
use crate::texture::{Address, Texture};

/// A rectangle `width` x `height` (metres) centred at `centre`, spanned by the orthonormal
/// in-plane axes `axis_u` (texture right) and `axis_v` (texture down), textured with
/// `repeats` copies of its texture across each side.
///
/// The texture's top-left corner is at `centre - axis_u * width/2 - axis_v * height/2`. Its
/// normal `axis_u x axis_v` points away from a viewer that sees the texture upright and not
/// mirrored (like the camera's forward axis: a rectangle built by [`TexturedRect::from_pose`]
/// with the pose of a camera looking at it appears upright to that camera). Both sides are
/// visible; the back side shows the texture mirrored.
///
/// Slant and tilt: rotate the pose about the rectangle's own vertical (`axis_v`) or
/// horizontal (`axis_u`) axis, e.g. `pose.rotation * DQuat::from_rotation_y(slant)`.
#[derive(Debug, Clone)]
pub struct TexturedRect {
    centre: DVec3,
    axis_u: DVec3,
    axis_v: DVec3,
    width: f64,
    height: f64,
    repeats: DVec2,
    texture: Arc<Texture>,
    address: Address,
}

impl TexturedRect {
    /// A rectangle from its centre, in-plane axes and size, showing its texture once
    /// (clamp-to-edge addressing).
    ///
    /// # Errors
    /// [`SurfaceError::Size`] unless `width`, `height` are finite and > 0;
    /// [`SurfaceError::Axes`] unless the axes are unit length and orthogonal (within 1e-9);
    /// [`SurfaceError::Pose`] for a non-finite centre.
    pub fn new(
        centre: DVec3,
        axis_u: DVec3,
        axis_v: DVec3,
        width: f64,
        height: f64,
        texture: Arc<Texture>,
    ) -> Result<Self, SurfaceError> {
        check_size("width", width)?;
        check_size("height", height)?;
        check_frame(centre, axis_u, axis_v)?;
        Ok(Self {
            centre,
            axis_u,
            axis_v,
            width,
            height,
            repeats: DVec2::ONE,
            texture,
            address: Address::Clamp,
        })
    }

    /// A rectangle whose centre is `pose.position` and whose axes are the pose's x (`axis_u`)
    /// and y (`axis_v`) axes; the pose's z axis is the normal.
    ///
    /// # Errors
    /// As [`TexturedRect::new`]; [`SurfaceError::Pose`] for a rotation that is not unit.
    pub fn from_pose(
        pose: Pose,
        width: f64,
        height: f64,
        texture: Arc<Texture>,
    ) -> Result<Self, SurfaceError> {
        let m = rotation_matrix(&pose)?;
        Self::new(pose.position, m.col(0), m.col(1), width, height, texture)
    }

    /// Tiles the texture `repeats` times across each side with mirrored repeat (seamless), for
    /// large backgrounds.
    ///
    /// # Errors
    /// [`SurfaceError::Repeats`] unless both are finite and > 0.
    pub fn with_repeats(mut self, repeats_u: f64, repeats_v: f64) -> Result<Self, SurfaceError> {
        if !(repeats_u.is_finite() && repeats_u > 0.0 && repeats_v.is_finite() && repeats_v > 0.0) {
            return Err(SurfaceError::Repeats {
                repeats: [repeats_u, repeats_v],
            });
        }
        self.repeats = DVec2::new(repeats_u, repeats_v);
        self.address = Address::Mirror;
        Ok(self)
    }

    /// Tiles the texture so that each copy covers `tile` x `tile` metres (see
    /// [`TexturedRect::with_repeats`]).
    ///
    /// # Errors
    /// [`SurfaceError::Size`] unless `tile` is finite and > 0.
    pub fn with_tile_size(self, tile: f64) -> Result<Self, SurfaceError> {
        check_size("tile", tile)?;
        let (w, h) = (self.width, self.height);
        self.with_repeats(w / tile, h / tile)
    }

    /// Moves and turns the rectangle (same checks as [`TexturedRect::new`]).
    ///
    /// # Errors
    /// [`SurfaceError::Axes`], [`SurfaceError::Pose`].
    pub fn set_frame(
        &mut self,
        centre: DVec3,
        axis_u: DVec3,
        axis_v: DVec3,
    ) -> Result<(), SurfaceError> {
        check_frame(centre, axis_u, axis_v)?;
        self.centre = centre;
        self.axis_u = axis_u;
        self.axis_v = axis_v;
        Ok(())
    }

    /// Moves and turns the rectangle to `pose` (see [`TexturedRect::from_pose`]).
    ///
    /// # Errors
    /// [`SurfaceError::Axes`], [`SurfaceError::Pose`].
    pub fn set_pose(&mut self, pose: Pose) -> Result<(), SurfaceError> {
        let m = rotation_matrix(&pose)?;
        self.set_frame(pose.position, m.col(0), m.col(1))
    }

    /// Replaces the texture (cheap: textures are shared).
    pub fn set_texture(&mut self, texture: Arc<Texture>) {
        self.texture = texture;
    }

    /// Changes the size.
    ///
    /// # Errors
    /// [`SurfaceError::Size`].
    pub fn set_size(&mut self, width: f64, height: f64) -> Result<(), SurfaceError> {
        check_size("width", width)?;
        check_size("height", height)?;
        self.width = width;
        self.height = height;
        Ok(())
    }

    /// Centre (world).
    pub fn centre(&self) -> DVec3 {
        self.centre
    }

    /// Texture-right axis (unit, world).
    pub fn axis_u(&self) -> DVec3 {
        self.axis_u
    }

    /// Texture-down axis (unit, world).
    pub fn axis_v(&self) -> DVec3 {
        self.axis_v
    }

    /// Unit normal `axis_u x axis_v` (away from an upright viewer).
    pub fn normal(&self) -> DVec3 {
        self.axis_u.cross(self.axis_v)
    }

    /// Width along `axis_u` (metres).
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Height along `axis_v` (metres).
    pub fn height(&self) -> f64 {
        self.height
    }

    /// Texture copies across each side.
    pub fn repeats(&self) -> DVec2 {
        self.repeats
    }

    /// The texture.
    pub fn texture(&self) -> &Arc<Texture> {
        &self.texture
    }

    /// World point at texture coordinates `uv` (in `[0, repeats]`).
    pub fn point_at(&self, uv: DVec2) -> DVec3 {
        let m = self.map_vectors();
        m.0 + uv.x * m.1 + uv.y * m.2
    }

    /// `(origin, dpdu, dpdv)`.
    fn map_vectors(&self) -> (DVec3, DVec3, DVec3) {
        let origin =
            self.centre - self.axis_u * (0.5 * self.width) - self.axis_v * (0.5 * self.height);
        (
            origin,
            self.axis_u * (self.width / self.repeats.x),
            self.axis_v * (self.height / self.repeats.y),
        )
    }
}

impl Surface for TexturedRect {
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<SurfaceHit<'_>> {
        let n = self.normal();
        let denom = n.dot(ray.dir);
        if denom == 0.0 {
            return None;
        }
        let t = n.dot(self.centre - ray.origin) / denom;
        if !(t > T_MIN && t < t_max) {
            return None;
        }
        let (origin, dpdu, dpdv) = self.map_vectors();
        let q = ray.at(t) - origin;
        let s = q.dot(self.axis_u) / self.width;
        let r = q.dot(self.axis_v) / self.height;
        if !((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&r)) {
            return None;
        }
        Some(SurfaceHit {
            t,
            normal: n,
            uv: DVec2::new(s * self.repeats.x, r * self.repeats.y),
            dpdu,
            dpdv,
            texture: &self.texture,
            address: self.address,
        })
    }

    fn planar_map(&self) -> Option<PlanarMap<'_>> {
        let (origin, dpdu, dpdv) = self.map_vectors();
        Some(PlanarMap {
            origin,
            dpdu,
            dpdv,
            bounds: Some([0.0, self.repeats.x, 0.0, self.repeats.y]),
            texture: &self.texture,
            address: self.address,
        })
    }
}

fn check_size(what: &'static str, value: f64) -> Result<(), SurfaceError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SurfaceError::Size { what, value })
    }
}

fn check_frame(centre: DVec3, axis_u: DVec3, axis_v: DVec3) -> Result<(), SurfaceError> {
    if !centre.is_finite() {
        return Err(SurfaceError::Pose);
    }
    let ok = axis_u.is_finite()
        && axis_v.is_finite()
        && (axis_u.length() - 1.0).abs() < 1e-9
        && (axis_v.length() - 1.0).abs() < 1e-9
        && axis_u.dot(axis_v).abs() < 1e-9;
    if ok {
        Ok(())
    } else {
        Err(SurfaceError::Axes {
            axis_u: axis_u.to_array(),
            axis_v: axis_v.to_array(),
        })
    }
}

pub(crate) fn rotation_matrix(pose: &Pose) -> Result<DMat3, SurfaceError> {
    let q = pose.rotation;
    if !q.is_finite() || (q.length() - 1.0).abs() > 1e-6 || !pose.position.is_finite() {
        return Err(SurfaceError::Pose);
    }
    Ok(DMat3::from_quat(q.normalize()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn tex() -> Arc<Texture> {
        Arc::new(Texture::constant(4, 4, 0.5).unwrap())
    }

    #[test]
    fn hit_reports_texture_coordinates_upright() {
        // Fronto-parallel 2 m x 1 m plane at z = 3 facing a default camera.
        let r = TexturedRect::from_pose(
            Pose::new(DVec3::new(0.0, 0.0, 3.0), DQuat::IDENTITY),
            2.0,
            1.0,
            tex(),
        )
        .unwrap();
        // A ray to the top-left quarter point: x = -0.5 (left), y = -0.25 (up).
        let ray = Ray::new(DVec3::ZERO, DVec3::new(-0.5 / 3.0, -0.25 / 3.0, 1.0));
        let h = r.cast_ray(&ray, f64::INFINITY).unwrap();
        assert!((h.t - 3.0).abs() < 1e-12);
        assert!((h.uv - DVec2::new(0.25, 0.25)).length() < 1e-12);
        assert!(r.cast_ray(&ray, 2.9).is_none(), "t_max culls");
        let miss = Ray::new(DVec3::ZERO, DVec3::new(1.01 / 3.0, 0.0, 1.0));
        assert!(r.cast_ray(&miss, f64::INFINITY).is_none());
        let behind = Ray::new(DVec3::ZERO, DVec3::NEG_Z);
        assert!(r.cast_ray(&behind, f64::INFINITY).is_none());
        assert!((r.point_at(DVec2::new(0.25, 0.25)) - ray.at(3.0)).length() < 1e-12);
    }

    #[test]
    fn bad_geometry_is_a_typed_error() {
        let t = tex();
        assert!(matches!(
            TexturedRect::new(DVec3::ZERO, DVec3::X, DVec3::X, 1.0, 1.0, t.clone()),
            Err(SurfaceError::Axes { .. })
        ));
        assert!(matches!(
            TexturedRect::new(DVec3::ZERO, DVec3::X, DVec3::Y, 0.0, 1.0, t.clone()),
            Err(SurfaceError::Size { what: "width", .. })
        ));
        assert!(matches!(
            TexturedRect::new(DVec3::NAN, DVec3::X, DVec3::Y, 1.0, 1.0, t.clone()),
            Err(SurfaceError::Pose)
        ));
        let r = TexturedRect::new(DVec3::ZERO, DVec3::X, DVec3::Y, 1.0, 1.0, t).unwrap();
        assert!(matches!(
            r.with_repeats(0.0, 1.0),
            Err(SurfaceError::Repeats { .. })
        ));
    }
}
