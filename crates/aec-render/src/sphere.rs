//! A textured sphere (the paper's sphere-shaped stimulus, section 4).

use std::f64::consts::PI;
use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3};

use crate::camera::Pose;
use crate::error::SurfaceError;
use crate::ray::Ray;
use crate::rect::rotation_matrix;
use crate::surface::{Surface, SurfaceHit, T_MIN};
use crate::texture::{Address, Texture};

/// A sphere of radius `radius` at `pose.position`, textured by longitude and latitude in the
/// local frame of `pose` (x right, y down, z forward, like a camera frame).
///
/// A local unit point `q = (sin(lon) cos(lat), sin(lat), -cos(lon) cos(lat))` has texture
/// coordinates `u = 0.5 + lon / pi`, `v = 0.5 + lat / pi`: the front hemisphere (the one facing
/// local `-z`, i.e. facing a camera that has the same rotation and looks at the sphere) carries
/// the whole texture once, upright, with the texture centre at the point nearest that camera;
/// the back hemisphere shows it mirrored (mirrored-repeat addressing, no seam). Latitude `+-90`
/// degrees (the poles, top and bottom) are the texture's top and bottom rows; the texture is
/// compressed towards the poles as in any longitude/latitude map.
#[derive(Debug, Clone)]
pub struct TexturedSphere {
    centre: DVec3,
    rotation: DMat3,
    radius: f64,
    texture: Arc<Texture>,
}

impl TexturedSphere {
    /// A sphere centred at `pose.position`, texture frame `pose.rotation`.
    ///
    /// # Errors
    /// [`SurfaceError::Size`] unless `radius` is finite and > 0; [`SurfaceError::Pose`] for a
    /// non-finite position or a rotation that is not unit.
    pub fn new(pose: Pose, radius: f64, texture: Arc<Texture>) -> Result<Self, SurfaceError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(SurfaceError::Size {
                what: "radius",
                value: radius,
            });
        }
        let rotation = rotation_matrix(&pose)?;
        Ok(Self {
            centre: pose.position,
            rotation,
            radius,
            texture,
        })
    }

    /// Moves and turns the sphere.
    ///
    /// # Errors
    /// [`SurfaceError::Pose`].
    pub fn set_pose(&mut self, pose: Pose) -> Result<(), SurfaceError> {
        self.rotation = rotation_matrix(&pose)?;
        self.centre = pose.position;
        Ok(())
    }

    /// Replaces the texture.
    pub fn set_texture(&mut self, texture: Arc<Texture>) {
        self.texture = texture;
    }

    /// Centre (world).
    pub fn centre(&self) -> DVec3 {
        self.centre
    }

    /// Radius (metres).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The texture.
    pub fn texture(&self) -> &Arc<Texture> {
        &self.texture
    }

    /// World point at texture coordinates `uv`.
    pub fn point_at(&self, uv: DVec2) -> DVec3 {
        let lon = (uv.x - 0.5) * PI;
        let lat = (uv.y - 0.5) * PI;
        let q = DVec3::new(lon.sin() * lat.cos(), lat.sin(), -lon.cos() * lat.cos());
        self.centre + self.radius * (self.rotation * q)
    }
}

impl Surface for TexturedSphere {
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<SurfaceHit<'_>> {
        // |o + t d - c|^2 = r^2, solved in the numerically stable form.
        let oc = ray.origin - self.centre;
        let a = ray.dir.dot(ray.dir);
        let half_b = ray.dir.dot(oc);
        let c = oc.dot(oc) - self.radius * self.radius;
        let disc = half_b * half_b - a * c;
        if disc.is_nan() || disc < 0.0 || a == 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let qr = -(half_b + half_b.signum() * sq);
        let (mut t0, mut t1) = if qr != 0.0 {
            (qr / a, c / qr)
        } else {
            (0.0, 0.0)
        };
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        let t = if t0 > T_MIN { t0 } else { t1 };
        if !(t > T_MIN && t < t_max) {
            return None;
        }
        let n = (ray.at(t) - self.centre) / self.radius;
        let q = self.rotation.transpose() * n;
        let lat = q.y.clamp(-1.0, 1.0).asin();
        let lon = q.x.atan2(-q.z);
        let (sl, cl) = lon.sin_cos();
        let (sb, cb) = lat.sin_cos();
        // dP/du = pi dP/dlon, dP/dv = pi dP/dlat.
        let dpdu = self.rotation * DVec3::new(cl * cb, 0.0, sl * cb) * (PI * self.radius);
        let dpdv = self.rotation * DVec3::new(-sl * sb, cb, cl * sb) * (PI * self.radius);
        Some(SurfaceHit {
            t,
            normal: n,
            uv: DVec2::new(0.5 + lon / PI, 0.5 + lat / PI),
            dpdu,
            dpdv,
            texture: &self.texture,
            address: Address::Mirror,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_point_is_the_texture_centre() {
        let tex = Arc::new(Texture::constant(8, 8, 0.5).unwrap());
        let s = TexturedSphere::new(
            Pose::new(DVec3::new(0.0, 0.0, 2.0), Default::default()),
            0.5,
            tex,
        )
        .unwrap();
        let h = s
            .cast_ray(&Ray::new(DVec3::ZERO, DVec3::Z), f64::INFINITY)
            .unwrap();
        assert!((h.t - 1.5).abs() < 1e-12);
        assert!((h.uv - DVec2::splat(0.5)).length() < 1e-12);
        // Up (-y) is towards the texture's top row (smaller v), right (+x) towards larger u.
        let up = s
            .cast_ray(
                &Ray::new(DVec3::ZERO, DVec3::new(0.0, -0.1, 1.0)),
                f64::INFINITY,
            )
            .unwrap();
        assert!(up.uv.y < 0.5);
        let right = s
            .cast_ray(
                &Ray::new(DVec3::ZERO, DVec3::new(0.1, 0.0, 1.0)),
                f64::INFINITY,
            )
            .unwrap();
        assert!(right.uv.x > 0.5);
        // From inside, the far wall is hit.
        let inside = s
            .cast_ray(
                &Ray::new(DVec3::new(0.0, 0.0, 2.0), DVec3::Z),
                f64::INFINITY,
            )
            .unwrap();
        assert!((inside.t - 0.5).abs() < 1e-12);
        assert!(
            s.cast_ray(&Ray::new(DVec3::ZERO, DVec3::X), f64::INFINITY)
                .is_none()
        );
    }

    #[test]
    fn derivatives_match_finite_differences_of_point_at() {
        let tex = Arc::new(Texture::constant(8, 8, 0.5).unwrap());
        let pose = Pose::look_at(
            DVec3::new(0.3, -0.2, 1.5),
            DVec3::new(1.0, 0.5, 4.0),
            DVec3::NEG_Y,
        )
        .unwrap();
        let s = TexturedSphere::new(pose, 0.7, tex).unwrap();
        for &(x, y) in &[(0.05, 0.02), (-0.2, 0.1), (0.3, -0.25)] {
            let ray = Ray::new(DVec3::ZERO, pose.position + DVec3::new(x, y, 0.0));
            let h = s.cast_ray(&ray, f64::INFINITY).unwrap();
            assert!((s.point_at(h.uv) - ray.at(h.t)).length() < 1e-12);
            let e = 1e-6;
            let du = (s.point_at(h.uv + DVec2::new(e, 0.0))
                - s.point_at(h.uv - DVec2::new(e, 0.0)))
                / (2.0 * e);
            let dv = (s.point_at(h.uv + DVec2::new(0.0, e))
                - s.point_at(h.uv - DVec2::new(0.0, e)))
                / (2.0 * e);
            assert!((du - h.dpdu).length() < 1e-6 && (dv - h.dpdv).length() < 1e-6);
        }
    }

    #[test]
    fn bad_radius_is_a_typed_error() {
        let tex = Arc::new(Texture::constant(8, 8, 0.5).unwrap());
        assert!(matches!(
            TexturedSphere::new(Pose::default(), -1.0, tex),
            Err(SurfaceError::Size { what: "radius", .. })
        ));
    }
}
