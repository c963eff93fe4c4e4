//! A scene (nearest hit over surfaces) and its rendering into caller buffers, full frame or a
//! region of interest, by per-frame homographies for planes and ray casting for the rest.

use std::any::Any;

use glam::DVec2;

use crate::camera::Camera;
use crate::error::RenderError;
pub use crate::raster::MAX_FAST_PLANES;
use crate::raster::{CHUNK, CameraFrame, Chunk, FastPlanes, NONE, Raster};
use crate::ray::Ray;
use crate::roi::Roi;
use crate::surface::{Surface, SurfaceHit};
pub use aec_simd::Level;

/// Handle of a surface in a [`Scene`] (its insertion index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SurfaceId(pub usize);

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

    /// All surfaces, in insertion order (for the tests of the fast path).
    #[cfg(test)]
    pub(crate) fn surfaces(&self) -> &[Box<dyn Surface>] {
        &self.surfaces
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
    /// through [`Surface::cast_ray`] with ray differentials. Allocation-free. Uses the widest
    /// [`Level`] of kernels the CPU supports.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
    ) -> Result<(), RenderError> {
        self.render_roi_with(camera, roi, out, Level::detected())
            .map(|_| ())
    }

    /// [`Scene::render_roi`] with kernels no wider than `level` (to compare or time them: every
    /// level gives the same bits). Returns the level used: narrower than asked if the CPU lacks
    /// it or a texture is too large for 32-bit gather indices.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi_with(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
        level: Level,
    ) -> Result<Level, RenderError> {
        check_roi(camera, roi, out)?;
        let frame = CameraFrame::new(camera);
        let planes = FastPlanes::new(&self.surfaces, &frame, roi);
        let has_general = self.surfaces.len() > planes.len();
        let raster = Raster::new(&planes, level);

        // Two passes per chunk of a row (see `raster`): first the geometry (nearest plane hit,
        // texture coordinates, level of detail), then the texture reads; in between, the
        // surfaces of the general path.
        let mut chunk = Chunk::new();
        for (row, out_row) in out.chunks_exact_mut(roi.width).enumerate() {
            let py = (roi.y0 + row) as f64 + 0.5;
            for (c, out_chunk) in out_row.chunks_mut(CHUNK).enumerate() {
                let x_start = roi.x0 + c * CHUNK;
                let n = out_chunk.len();
                raster.begin(&mut chunk, x_start, py, n);
                raster.geometry(&planes, &mut chunk);
                // Non-planar surfaces: a ray cast per pixel, limited to the nearest plane hit.
                // Without them, pixels that hit no plane get the miss value below.
                if has_general {
                    for (k, o) in out_chunk.iter_mut().enumerate() {
                        *o = self.miss_value;
                        let px = (x_start + k) as f64 + 0.5;
                        let dir = frame.dir(px, py);
                        let ray = Ray::new(frame.origin, dir);
                        let mut best: Option<SurfaceHit<'_>> = None;
                        for (i, s) in self.surfaces.iter().enumerate() {
                            if planes.contains(i) {
                                continue;
                            }
                            let t_max = best.as_ref().map_or(chunk.t(k), |h| h.t);
                            if let Some(h) = s.cast_ray(&ray, t_max) {
                                best = Some(h);
                            }
                        }
                        if let Some(h) = best {
                            chunk.clear_hit(k);
                            *o = h.shade(dir, frame.dx, frame.dy);
                        }
                    }
                }
                raster.texture(&planes, &mut chunk);
                let hits = chunk.hits(n);
                if has_general {
                    for (o, (w, v)) in out_chunk.iter_mut().zip(hits) {
                        if w != NONE {
                            *o = v;
                        }
                    }
                } else {
                    // Branch-free on values (not on references), so that it vectorises.
                    let miss = self.miss_value;
                    for (o, (w, v)) in out_chunk.iter_mut().zip(hits) {
                        *o = if w != NONE { v } else { miss };
                    }
                }
            }
        }
        Ok(raster.level())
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
