//! A scene (nearest hit over surfaces) and its rendering into caller buffers, full frame or a
//! region of interest, by per-frame homographies for planes and ray casting for the rest.

use std::any::Any;

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::error::RenderError;
use crate::ray::Ray;
use crate::surface::{PlanarMap, Surface, SurfaceHit, T_MIN, lod_from_footprint_sq};
use crate::texture::{Address, Texture};

/// Planar surfaces beyond this many (in insertion order) are rendered by the general ray-cast
/// path instead of the homography fast path (keeps the fast path allocation-free).
pub const MAX_FAST_PLANES: usize = 8;

/// Handle of a surface in a [`Scene`] (its insertion index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SurfaceId(pub usize);

/// A rectangle of the pixel grid: columns `x0 .. x0 + width`, rows `y0 .. y0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row (row 0 is the top of the frame).
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl Roi {
    /// The region `x0 .. x0 + width`, `y0 .. y0 + height`.
    pub fn new(x0: usize, y0: usize, width: usize, height: usize) -> Self {
        Self {
            x0,
            y0,
            width,
            height,
        }
    }

    /// The whole frame of `camera`.
    pub fn full(camera: &Camera) -> Self {
        Self::new(0, 0, camera.width(), camera.height())
    }

    /// A `width` x `height` region centred on the frame centre (`x0 = (W - width) / 2`, exact
    /// when the parities match, as for the 160 x 160 ROI of a 320 x 240 frame: `x0 = 80`,
    /// `y0 = 40`). Saturates at 0 for regions larger than the frame (then it does not fit and
    /// rendering reports it).
    pub fn centred(camera: &Camera, width: usize, height: usize) -> Self {
        Self::new(
            camera.width().saturating_sub(width) / 2,
            camera.height().saturating_sub(height) / 2,
            width,
            height,
        )
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// `true` for an empty region.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Surfaces and what a ray that hits none of them sees.
///
/// A ray sees the nearest hit over all surfaces (smallest ray parameter); a ray that hits
/// nothing reads [`Scene::miss_value`] (default 0.5, mid gray). Surfaces are owned; textures
/// are shared through `Arc`, so building or updating a scene every frame is cheap.
#[derive(Debug)]
pub struct Scene {
    surfaces: Vec<Box<dyn Surface>>,
    miss_value: f32,
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    /// An empty scene (every ray reads the miss value 0.5).
    pub fn new() -> Self {
        Self {
            surfaces: Vec::new(),
            miss_value: 0.5,
        }
    }

    /// Sets the value of rays that hit nothing (clamped to `[0, 1]`, NaN reads as 0.5).
    pub fn set_miss_value(&mut self, value: f32) {
        self.miss_value = if value.is_nan() {
            0.5
        } else {
            value.clamp(0.0, 1.0)
        };
    }

    /// The value of rays that hit nothing.
    pub fn miss_value(&self) -> f32 {
        self.miss_value
    }

    /// Adds a surface and returns its handle.
    pub fn push<S: Surface>(&mut self, surface: S) -> SurfaceId {
        self.surfaces.push(Box::new(surface));
        SurfaceId(self.surfaces.len() - 1)
    }

    /// Number of surfaces.
    pub fn len(&self) -> usize {
        self.surfaces.len()
    }

    /// `true` if the scene has no surface.
    pub fn is_empty(&self) -> bool {
        self.surfaces.is_empty()
    }

    /// The surface `id` as a trait object.
    pub fn surface(&self, id: SurfaceId) -> Option<&dyn Surface> {
        self.surfaces.get(id.0).map(|b| &**b)
    }

    /// The surface `id` if it is an `S`.
    pub fn get<S: Surface>(&self, id: SurfaceId) -> Option<&S> {
        let s: &dyn Any = &**self.surfaces.get(id.0)?;
        s.downcast_ref::<S>()
    }

    /// The surface `id`, mutably, if it is an `S` (to move a stimulus between frames).
    pub fn get_mut<S: Surface>(&mut self, id: SurfaceId) -> Option<&mut S> {
        let s: &mut dyn Any = &mut **self.surfaces.get_mut(id.0)?;
        s.downcast_mut::<S>()
    }

    /// The nearest hit of `ray` over all surfaces.
    pub fn cast_ray(&self, ray: &Ray) -> Option<SurfaceHit<'_>> {
        let mut best: Option<SurfaceHit<'_>> = None;
        for s in &self.surfaces {
            let t_max = best.as_ref().map_or(f64::INFINITY, |h| h.t);
            if let Some(h) = s.cast_ray(ray, t_max) {
                best = Some(h);
            }
        }
        best
    }

    /// Renders the whole frame of `camera` into `out` (row-major, `W * H` values).
    ///
    /// # Errors
    /// [`RenderError::BufferLength`].
    pub fn render(&self, camera: &Camera, out: &mut [f32]) -> Result<(), RenderError> {
        self.render_roi(camera, Roi::full(camera), out)
    }

    /// Renders the region `roi` of `camera`'s pixel grid into `out` (row-major,
    /// `roi.width * roi.height` values, row 0 = frame row `roi.y0`).
    ///
    /// Every pixel is shaded exactly as in [`Scene::render`] (bit-identical: the per-pixel
    /// arithmetic depends only on the absolute pixel coordinates). Planar surfaces (up to
    /// [`MAX_FAST_PLANES`]) go through a per-frame pixel-to-texture homography; other surfaces
    /// through [`Surface::cast_ray`] with ray differentials. Allocation-free.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
    ) -> Result<(), RenderError> {
        check_roi(camera, roi, out)?;
        let frame = CameraFrame::new(camera);
        let mut planes: [Option<PlaneFrame<'_>>; MAX_FAST_PLANES] = [None; MAX_FAST_PLANES];
        let mut fast_ids = [usize::MAX; MAX_FAST_PLANES];
        let mut n_fast = 0;
        for (i, s) in self.surfaces.iter().enumerate() {
            if n_fast == MAX_FAST_PLANES {
                break;
            }
            if let Some(map) = s.planar_map() {
                // A camera on the plane sees it edge-on: nothing to draw, nothing to hide.
                planes[n_fast] = PlaneFrame::new(&map, &frame);
                fast_ids[n_fast] = i;
                n_fast += 1;
            }
        }
        let planes = &planes[..n_fast];
        let fast_ids = &fast_ids[..n_fast];
        let has_general = self.surfaces.len() > n_fast;

        // Two passes per chunk of a row: first the geometry (nearest hit, texture coordinates,
        // level of detail), then the texture reads. Splitting them keeps the long dependency
        // chain of each pixel (division, footprint, log) out of the texture-read loop, so the
        // reads of neighbouring pixels overlap (measured: 1.6x faster than one pass).
        const CHUNK: usize = 64;
        const NONE: u8 = u8::MAX;
        let mut which = [NONE; CHUNK];
        let mut us = [0.0f32; CHUNK];
        let mut vs = [0.0f32; CHUNK];
        let mut lods = [0.0f32; CHUNK];
        for (row, out_row) in out.chunks_exact_mut(roi.width).enumerate() {
            let py = (roi.y0 + row) as f64 + 0.5;
            for (chunk, out_chunk) in out_row.chunks_mut(CHUNK).enumerate() {
                let x_start = roi.x0 + chunk * CHUNK;
                for (k, o) in out_chunk.iter_mut().enumerate() {
                    let px = (x_start + k) as f64 + 0.5;
                    let mut best_t = f64::INFINITY;
                    which[k] = NONE;
                    for (idx, p) in planes.iter().enumerate() {
                        if let Some((t, u, v, lod)) = p.as_ref().and_then(|p| p.hit(px, py, best_t))
                        {
                            best_t = t;
                            which[k] = idx as u8;
                            us[k] = u;
                            vs[k] = v;
                            lods[k] = lod;
                        }
                    }
                    *o = self.miss_value;
                    if has_general {
                        let dir = frame.dir(px, py);
                        let ray = Ray::new(frame.origin, dir);
                        let mut best: Option<SurfaceHit<'_>> = None;
                        for (i, s) in self.surfaces.iter().enumerate() {
                            if fast_ids.contains(&i) {
                                continue;
                            }
                            let t_max = best.as_ref().map_or(best_t, |h| h.t);
                            if let Some(h) = s.cast_ray(&ray, t_max) {
                                best = Some(h);
                            }
                        }
                        if let Some(h) = best {
                            which[k] = NONE;
                            *o = h.shade(dir, frame.dx, frame.dy);
                        }
                    }
                }
                for (k, o) in out_chunk.iter_mut().enumerate() {
                    if let Some(Some(p)) = planes.get(which[k] as usize) {
                        *o = p.texture.sample_lod(us[k], vs[k], lods[k], p.address);
                    }
                }
            }
        }
        Ok(())
    }

    /// Renders `roi` by the general path only: one [`Scene::cast_ray`] per pixel and the
    /// texture footprint from ray differentials. The reference that [`Scene::render_roi`]'s
    /// homography fast path is tested against; slower.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi_raycast(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
    ) -> Result<(), RenderError> {
        check_roi(camera, roi, out)?;
        let frame = CameraFrame::new(camera);
        for (row, out_row) in out.chunks_exact_mut(roi.width).enumerate() {
            for (col, o) in out_row.iter_mut().enumerate() {
                let p = DVec2::new((roi.x0 + col) as f64 + 0.5, (roi.y0 + row) as f64 + 0.5);
                let ray = camera.ray_through(p);
                *o = match self.cast_ray(&ray) {
                    Some(h) => h.shade(ray.dir, frame.dx, frame.dy),
                    None => self.miss_value,
                };
            }
        }
        Ok(())
    }
}

fn check_roi(camera: &Camera, roi: Roi, out: &[f32]) -> Result<(), RenderError> {
    let fits = roi.width > 0
        && roi.height > 0
        && roi
            .x0
            .checked_add(roi.width)
            .is_some_and(|e| e <= camera.width())
        && roi
            .y0
            .checked_add(roi.height)
            .is_some_and(|e| e <= camera.height());
    if !fits {
        return Err(RenderError::RoiOutOfFrame {
            x0: roi.x0,
            y0: roi.y0,
            width: roi.width,
            height: roi.height,
            cam_width: camera.width(),
            cam_height: camera.height(),
        });
    }
    if out.len() != roi.len() {
        return Err(RenderError::BufferLength {
            len: out.len(),
            needed: roi.len(),
        });
    }
    Ok(())
}

/// The camera as an affine map from continuous pixel coordinates to world ray directions:
/// `dir(px, py) = d0 + px * dx + py * dy`.
#[derive(Debug, Clone, Copy)]
struct CameraFrame {
    origin: DVec3,
    d0: DVec3,
    dx: DVec3,
    dy: DVec3,
}

impl CameraFrame {
    fn new(camera: &Camera) -> Self {
        let r = camera.pose.rotation_matrix();
        let f = camera.focal_length_px();
        let c = camera.principal_point();
        let dx = r.col(0) / f;
        let dy = r.col(1) / f;
        Self {
            origin: camera.pose.position,
            d0: r.col(2) - c.x * dx - c.y * dy,
            dx,
            dy,
        }
    }

    #[inline]
    fn dir(&self, px: f64, py: f64) -> DVec3 {
        self.d0 + px * self.dx + py * self.dy
    }
}

/// Affine function `a0 + ax * px + ay * py` of the continuous pixel coordinates.
#[derive(Debug, Clone, Copy)]
struct Affine {
    a0: f64,
    ax: f64,
    ay: f64,
}

impl Affine {
    /// `w . dir(px, py)` for the camera frame `f`.
    fn of_linear_form(w: DVec3, f: &CameraFrame) -> Self {
        Self {
            a0: w.dot(f.d0),
            ax: w.dot(f.dx),
            ay: w.dot(f.dy),
        }
    }

    #[inline]
    fn at(&self, px: f64, py: f64) -> f64 {
        (self.a0 + self.ay * py) + self.ax * px
    }
}

/// One plane seen by one camera: texture coordinates `u = S/Q`, `v = T/Q` and ray parameter
/// `t = h/Q`, with `S`, `T`, `Q` affine in the pixel coordinates (a homography).
#[derive(Debug, Clone, Copy)]
struct PlaneFrame<'a> {
    s: Affine,
    t: Affine,
    q: Affine,
    h: f64,
    bounds: [f64; 4],
    tex_w: f64,
    tex_h: f64,
    texture: &'a Texture,
    address: Address,
}

impl<'a> PlaneFrame<'a> {
    /// `None` if the camera lies on the plane or the plane is degenerate.
    fn new(map: &PlanarMap<'a>, f: &CameraFrame) -> Option<Self> {
        // C + t D = O + u A + v B. With N = A x B and E = C - O:
        //   t = h / (N . D), h = -N . E,
        //   u = (E + t D) . (B x N) / |N|^2,  v = (E + t D) . (N x A) / |N|^2,
        // and multiplying through by N . D makes u, v ratios of linear forms in D.
        let (a, b) = (map.dpdu, map.dpdv);
        let n = a.cross(b);
        let nn = n.length_squared();
        let e = f.origin - map.origin;
        let h = -n.dot(e);
        if nn.is_nan() || nn <= 0.0 || h == 0.0 || !h.is_finite() {
            return None;
        }
        let bn = b.cross(n);
        let an = n.cross(a);
        let sv = (e.dot(bn) * n + h * bn) / nn;
        let tv = (e.dot(an) * n + h * an) / nn;
        Some(Self {
            s: Affine::of_linear_form(sv, f),
            t: Affine::of_linear_form(tv, f),
            q: Affine::of_linear_form(n, f),
            h,
            bounds: map.bounds.unwrap_or([
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
            ]),
            tex_w: map.texture.width() as f64,
            tex_h: map.texture.height() as f64,
            texture: map.texture,
            address: map.address,
        })
    }

    /// `(t, u, v, lod)` if the plane is hit at pixel `(px, py)` with `T_MIN < t < t_max`.
    #[inline(always)]
    fn hit(&self, px: f64, py: f64, t_max: f64) -> Option<(f64, f32, f32, f32)> {
        let q = self.q.at(px, py);
        let inv = 1.0 / q;
        let t = self.h * inv;
        if !(t > T_MIN && t < t_max) {
            return None;
        }
        let u = self.s.at(px, py) * inv;
        let v = self.t.at(px, py) * inv;
        let [u0, u1, v0, v1] = self.bounds;
        if !(u >= u0 && u <= u1 && v >= v0 && v <= v1) {
            return None;
        }
        // Jacobian of the homography: du/dpx = (S_x - u Q_x) / Q, etc.
        let dudx = (self.s.ax - u * self.q.ax) * inv * self.tex_w;
        let dvdx = (self.t.ax - v * self.q.ax) * inv * self.tex_h;
        let dudy = (self.s.ay - u * self.q.ay) * inv * self.tex_w;
        let dvdy = (self.t.ay - v * self.q.ay) * inv * self.tex_h;
        let fp2 = (dudx * dudx + dvdx * dvdx).max(dudy * dudy + dvdy * dvdy);
        Some((t, u as f32, v as f32, lod_from_footprint_sq(fp2)))
    }
}
