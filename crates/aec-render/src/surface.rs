//! The `Surface` trait (ray hit with texture coordinates and their surface derivatives) and the
//! texel-footprint computation from ray differentials.

use std::any::Any;
use std::fmt::Debug;

use glam::{DVec2, DVec3};

use crate::ray::Ray;
use crate::texture::{Address, Texture, fast_log2};

/// Smallest ray parameter accepted as a hit (avoids self-hits at the origin).
pub const T_MIN: f64 = 1e-9;

/// Where a ray meets a surface, with what the renderer needs to filter the texture.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceHit<'a> {
    /// Ray parameter of the hit: the point is `ray.origin + t * ray.dir` (for camera rays,
    /// the depth along the optical axis).
    pub t: f64,
    /// Unit geometric normal at the hit (either side; only its direction line is used).
    pub normal: DVec3,
    /// Texture coordinates (see [`crate::texture`]: `u` right, `v` down, `[0, 1]` spans the
    /// texture once).
    pub uv: DVec2,
    /// World displacement per unit of `u` at the hit (`dP/du`).
    pub dpdu: DVec3,
    /// World displacement per unit of `v` at the hit (`dP/dv`).
    pub dpdv: DVec3,
    /// The texture to read.
    pub texture: &'a Texture,
    /// How to address `uv` outside `[0, 1]`.
    pub address: Address,
}

impl SurfaceHit<'_> {
    /// Screen-space derivatives of the texture coordinates, `(duv/dx, duv/dy)`, from ray
    /// differentials (Igehy 1999): `ddir_dx`, `ddir_dy` are the derivatives of the ray
    /// direction with respect to the pixel coordinates (for a pinhole camera, the camera's
    /// right and down axes divided by the focal length in pixels; the origin is fixed).
    ///
    /// The hit point moves by `dP = t ddir + dt dir` with `dt = -t (n . ddir) / (n . dir)`
    /// (staying on the tangent plane), and `dP` is expressed in the `(dpdu, dpdv)` basis by least
    /// squares. For a plane this is the exact Jacobian of the pixel-to-texture homography. If the
    /// parametrisation is degenerate at the hit (a sphere's pole) or the ray grazes the surface,
    /// the result is infinite.
    pub fn uv_derivatives(&self, dir: DVec3, ddir_dx: DVec3, ddir_dy: DVec3) -> (DVec2, DVec2) {
        let n_d = self.normal.dot(dir);
        let e = self.dpdu.dot(self.dpdu);
        let f = self.dpdu.dot(self.dpdv);
        let g = self.dpdv.dot(self.dpdv);
        let det = e * g - f * f;
        let scale = e.max(g);
        if n_d == 0.0 || det.is_nan() || det <= 1e-300 * scale * scale {
            return (DVec2::splat(f64::INFINITY), DVec2::splat(f64::INFINITY));
        }
        let solve = |dd: DVec3| {
            let dt = -self.t * self.normal.dot(dd) / n_d;
            let dp = self.t * dd + dt * dir;
            let a = self.dpdu.dot(dp);
            let b = self.dpdv.dot(dp);
            DVec2::new((g * a - f * b) / det, (e * b - f * a) / det)
        };
        (solve(ddir_dx), solve(ddir_dy))
    }

    /// The pixel footprint in level-0 texels: the longer of the two screen-axis derivative
    /// vectors of the texel coordinates `(u W, v H)` (isotropic filtering; see
    /// `docs/rendering.md`).
    pub fn texels_per_pixel(&self, dir: DVec3, ddir_dx: DVec3, ddir_dy: DVec3) -> f64 {
        let (dx, dy) = self.uv_derivatives(dir, ddir_dx, ddir_dy);
        footprint_sq(dx, dy, self.texture).sqrt()
    }

    /// The texture value seen by a pixel whose ray direction and direction derivatives are
    /// given: a trilinear sample at the level of detail of the footprint (the renderer's
    /// general path).
    pub fn shade(&self, dir: DVec3, ddir_dx: DVec3, ddir_dy: DVec3) -> f32 {
        let (dx, dy) = self.uv_derivatives(dir, ddir_dx, ddir_dy);
        let lod = lod_from_footprint_sq(footprint_sq(dx, dy, self.texture));
        self.texture
            .sample_lod(self.uv.x as f32, self.uv.y as f32, lod, self.address)
    }
}

/// `max(|duv/dx|^2, |duv/dy|^2)` in level-0 texels of `texture`.
#[inline]
pub(crate) fn footprint_sq(dx: DVec2, dy: DVec2, texture: &Texture) -> f64 {
    let s = DVec2::new(texture.width() as f64, texture.height() as f64);
    let a = (dx * s).length_squared();
    let b = (dy * s).length_squared();
    a.max(b)
}

/// Level of detail `log2(footprint)` from the squared footprint (0 for magnification; NaN
/// reads as magnification, infinity as the coarsest level).
#[inline]
pub(crate) fn lod_from_footprint_sq(fp2: f64) -> f32 {
    let f = fp2 as f32;
    if f > 1.0 { 0.5 * fast_log2(f) } else { 0.0 }
}

/// A planar, affinely textured surface, as seen by the renderer's homography fast path.
///
/// The surface is the set of points `origin + s * dpdu + r * dpdv` with `(s, r)` inside
/// `bounds` (or the whole plane for `None`), and `(s, r)` are its texture coordinates.
#[derive(Debug, Clone, Copy)]
pub struct PlanarMap<'a> {
    /// The point with texture coordinates `(0, 0)`.
    pub origin: DVec3,
    /// World displacement per unit of `u` (must not be parallel to `dpdv`).
    pub dpdu: DVec3,
    /// World displacement per unit of `v`.
    pub dpdv: DVec3,
    /// `[u_min, u_max, v_min, v_max]` (inclusive), or `None` for an unbounded plane.
    pub bounds: Option<[f64; 4]>,
    /// The texture.
    pub texture: &'a Texture,
    /// Addressing of `uv` outside `[0, 1]`.
    pub address: Address,
}

/// A textured surface a ray can hit.
///
/// One required method, [`Surface::cast_ray`]. Surfaces that are planar and affinely textured
/// also describe themselves through [`Surface::planar_map`], which lets the renderer replace
/// the per-pixel ray cast by a per-frame homography; `cast_ray` and `planar_map` must describe
/// the same surface (the renderer's tests check this for the crate's own surfaces).
///
/// `Any` is a supertrait so that [`crate::Scene::get_mut`] can hand back the concrete type.
pub trait Surface: Any + Debug + Send + Sync {
    /// The hit of `ray` with parameter `T_MIN < t < t_max` nearest to the origin, if any.
    fn cast_ray(&self, ray: &Ray, t_max: f64) -> Option<SurfaceHit<'_>>;

    /// The planar description for the homography fast path, for planar surfaces only.
    fn planar_map(&self) -> Option<PlanarMap<'_>> {
        None
    }
}
