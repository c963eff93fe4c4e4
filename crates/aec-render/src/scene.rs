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

/// The kernels of [`Scene::render_roi`]'s fast path (its geometry and texture passes), in
/// increasing order of width. All give the same bits (tested); they differ in speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Kernels {
    /// Scalar code, any CPU.
    Portable,
    /// AVX2 (x86-64): geometry 4 pixels per instruction in `f64`, texture 8 in `f32`.
    Avx2,
    /// AVX-512 F, BW and VL (x86-64): geometry 8 pixels per instruction, texture 16, masked
    /// gathers and stores.
    Avx512,
}

impl Kernels {
    /// The widest kernels this CPU supports (detected at run time).
    pub fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::texture::avx512::cpu_has() {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }
}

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
    /// through [`Surface::cast_ray`] with ray differentials. Allocation-free. Uses the widest
    /// [`Kernels`] the CPU supports.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
    ) -> Result<(), RenderError> {
        self.render_roi_with(camera, roi, out, Kernels::detected())
            .map(|_| ())
    }

    /// [`Scene::render_roi`] with kernels no wider than `kernels` (to compare or time them:
    /// every choice gives the same bits). Returns the kernels used: narrower than asked if the
    /// CPU lacks them or a texture is too large for 32-bit gather indices.
    ///
    /// # Errors
    /// [`RenderError::RoiOutOfFrame`], [`RenderError::BufferLength`].
    pub fn render_roi_with(
        &self,
        camera: &Camera,
        roi: Roi,
        out: &mut [f32],
        kernels: Kernels,
    ) -> Result<Kernels, RenderError> {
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
        // A lower bound of each plane's ray parameter over the pixels this call evaluates (the
        // ROI plus the SIMD padding on the right): |t| = |h / (N . D)| >= |h| / (|N| max |D|),
        // and |D| is largest at a corner (|D|^2 is convex in the pixel coordinates). Lowered by
        // 1e-6 relative, far more than the rounding of t. The SIMD geometry skips a plane for
        // 4 pixels that all have a nearer hit than this bound: the plane could not win there,
        // so skipping it changes no bit.
        let mut t_lower = [0.0f64; MAX_FAST_PLANES];
        let (xa, xb) = (roi.x0 as f64, (roi.x0 + roi.width + 8) as f64);
        let (ya, yb) = (roi.y0 as f64, (roi.y0 + roi.height) as f64);
        let dir_max = [(xa, ya), (xa, yb), (xb, ya), (xb, yb)]
            .iter()
            .map(|&(x, y)| frame.dir(x, y).length())
            .fold(0.0f64, f64::max);
        for (tl, p) in t_lower.iter_mut().zip(planes) {
            if let Some(p) = p {
                let bound = p.h.abs() / (p.n_len * dir_max) * (1.0 - 1e-6);
                *tl = if bound.is_finite() { bound } else { 0.0 };
            }
        }
        let fast_ids = &fast_ids[..n_fast];
        let has_general = self.surfaces.len() > n_fast;
        let kernels = usable_kernels(planes, kernels);

        // Two passes per chunk of a row: first the geometry (nearest hit, texture coordinates,
        // level of detail), then the texture reads. Splitting them keeps the long dependency
        // chain of each pixel (division, footprint, log) out of the texture-read loop, so the
        // reads of neighbouring pixels overlap (measured: 1.6x faster than one pass), and lets
        // each pass run 4 (geometry, f64) or 8 (texture, f32) pixels per AVX2 instruction, 8
        // and 16 with AVX-512. The SIMD passes run over the chunk rounded up to 8 pixels (the
        // extra pixels lie past the ROI's right edge and are discarded), so every pixel's
        // arithmetic depends only on its own coordinates. A chunk holds a row of the iCub
        // camera (320 px; 8 KB of stack): one call per pass and row, whose set-up (tables,
        // broadcasts) cost 5 % of the time with chunks of 64 px.
        const CHUNK: usize = 320;
        let mut which = [NONE; CHUNK];
        let mut ts = [0.0f64; CHUNK];
        let mut us = [0.0f32; CHUNK];
        let mut vs = [0.0f32; CHUNK];
        let mut lods = [0.0f32; CHUNK];
        let mut vals = [0.0f32; CHUNK];
        let (geometry, sample): (GeometryPass, SamplePass) = match kernels {
            Kernels::Portable => (geometry_portable, sample_portable),
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 => (geometry_avx2, crate::texture::avx2::sample_masked),
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx512 => (geometry_avx512, crate::texture::avx512::sample_masked),
            #[cfg(not(target_arch = "x86_64"))]
            _ => (geometry_portable, sample_portable),
        };
        for (row, out_row) in out.chunks_exact_mut(roi.width).enumerate() {
            let py = (roi.y0 + row) as f64 + 0.5;
            for (chunk, out_chunk) in out_row.chunks_mut(CHUNK).enumerate() {
                let x_start = roi.x0 + chunk * CHUNK;
                let n = out_chunk.len();
                let m = if kernels == Kernels::Portable {
                    n
                } else {
                    n.next_multiple_of(8)
                };
                // SAFETY: `usable_kernels` checked the CPU features of the pass.
                unsafe {
                    geometry(
                        planes,
                        &t_lower[..n_fast],
                        x_start,
                        py,
                        &mut which[..m],
                        &mut ts[..m],
                        &mut us[..m],
                        &mut vs[..m],
                        &mut lods[..m],
                    );
                }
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
                            if fast_ids.contains(&i) {
                                continue;
                            }
                            let t_max = best.as_ref().map_or(ts[k], |h| h.t);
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
                for (idx, p) in planes.iter().enumerate() {
                    if let Some(p) = p {
                        // SAFETY: `usable_kernels` checked the CPU features of the pass and
                        // every plane's texture.
                        unsafe {
                            sample(
                                p.texture,
                                p.address,
                                &which[..m],
                                idx as u8,
                                &us[..m],
                                &vs[..m],
                                &lods[..m],
                                &mut vals[..m],
                            );
                        }
                    }
                }
                let hits = which[..n].iter().zip(&vals[..n]);
                if has_general {
                    for (o, (&w, &v)) in out_chunk.iter_mut().zip(hits) {
                        if w != NONE {
                            *o = v;
                        }
                    }
                } else {
                    // Branch-free on values (not on references), so that it vectorises.
                    let miss = self.miss_value;
                    for (o, (&w, &v)) in out_chunk.iter_mut().zip(hits) {
                        *o = if w != NONE { v } else { miss };
                    }
                }
            }
        }
        Ok(kernels)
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

/// "No fast-path plane" in the per-pixel plane index.
const NONE: u8 = u8::MAX;

/// The widest kernels, no wider than `wanted`, that can render `planes` on this CPU.
fn usable_kernels(planes: &[Option<PlaneFrame<'_>>], wanted: Kernels) -> Kernels {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::texture::{avx2, avx512};
        let all = |usable: fn(&Texture) -> bool| planes.iter().flatten().all(|p| usable(p.texture));
        if wanted >= Kernels::Avx512 && all(avx512::usable) {
            return Kernels::Avx512;
        }
        if wanted >= Kernels::Avx2 && all(avx2::usable) {
            return Kernels::Avx2;
        }
    }
    let _ = (planes, wanted);
    Kernels::Portable
}

/// A geometry pass: for pixels `(x_start + k + 0.5, py)`, the nearest plane hit `which[k]`
/// (or [`NONE`]), its ray parameter, texture coordinates and level of detail (arguments in
/// the order of [`geometry_portable`]). The SIMD passes need lengths that are multiples of 8.
type GeometryPass = unsafe fn(
    &[Option<PlaneFrame<'_>>],
    &[f64],
    usize,
    f64,
    &mut [u8],
    &mut [f64],
    &mut [f32],
    &mut [f32],
    &mut [f32],
);

/// A texture pass: `vals[k]` = the trilinear sample of the texture at `(us[k], vs[k])`, level
/// of detail `lods[k]`, for the pixels with `which[k] == id` (the others keep their value;
/// arguments in the order of [`sample_portable`]).
type SamplePass = unsafe fn(&Texture, Address, &[u8], u8, &[f32], &[f32], &[f32], &mut [f32]);

/// The portable geometry pass: `PlaneFrame::hit` per pixel and plane, the nearest wins.
/// `t_lower` is unused (the occlusion bound only saves work in the SIMD passes).
#[allow(clippy::too_many_arguments)]
fn geometry_portable(
    planes: &[Option<PlaneFrame<'_>>],
    _t_lower: &[f64],
    x_start: usize,
    py: f64,
    which: &mut [u8],
    ts: &mut [f64],
    us: &mut [f32],
    vs: &mut [f32],
    lods: &mut [f32],
) {
    for (k, w) in which.iter_mut().enumerate() {
        let px = (x_start + k) as f64 + 0.5;
        ts[k] = f64::INFINITY;
        *w = NONE;
        for (idx, p) in planes.iter().enumerate() {
            if let Some((t, u, v, lod)) = p.as_ref().and_then(|p| p.hit(px, py, ts[k])) {
                ts[k] = t;
                *w = idx as u8;
                us[k] = u;
                vs[k] = v;
                lods[k] = lod;
            }
        }
    }
}

/// The portable texture pass ([`Texture::sample_lod`] per pixel of plane `id`).
#[allow(clippy::too_many_arguments)]
fn sample_portable(
    texture: &Texture,
    address: Address,
    which: &[u8],
    id: u8,
    us: &[f32],
    vs: &[f32],
    lods: &[f32],
    vals: &mut [f32],
) {
    for (k, &w) in which.iter().enumerate() {
        if w == id {
            vals[k] = texture.sample_lod(us[k], vs[k], lods[k], address);
        }
    }
}

/// The portable geometry pass (the nearest plane hit of every pixel, its texture coordinates
/// and level of detail, `PlaneFrame::hit`), 4 pixels per AVX2 instruction in `f64`, two such
/// groups per step (the level of detail from the winner's footprint afterwards, 8 pixels at a
/// time), with the same operations in the same order (no fused multiply-add), hence the same
/// bits. Pixel `k` is `(x_start + k + 0.5, py)`; all slices have the same length, a multiple
/// of 8.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn geometry_avx2(
    planes: &[Option<PlaneFrame<'_>>],
    t_lower: &[f64],
    x_start: usize,
    py: f64,
    which: &mut [u8],
    ts: &mut [f64],
    us: &mut [f32],
    vs: &mut [f32],
    lods: &mut [f32],
) {
    use std::arch::x86_64::*;
    let n = which.len();
    assert!(
        n.is_multiple_of(8) && ts.len() == n && us.len() == n && vs.len() == n && lods.len() == n
    );
    let lanes = _mm256_setr_pd(0.0, 1.0, 2.0, 3.0);
    let half = _mm256_set1_pd(0.5);
    // The low 32 bits of each 64-bit mask lane of two masks, as one 8 x 32-bit mask.
    let narrow = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    let to_ps_mask = |lo: __m256d, hi: __m256d| {
        let n = |m: __m256d| {
            _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(m), narrow))
        };
        _mm256_castsi256_ps(_mm256_set_m128i(n(hi), n(lo)))
    };
    let to_ps =
        |lo: __m256d, hi: __m256d| _mm256_set_m128(_mm256_cvtpd_ps(hi), _mm256_cvtpd_ps(lo));
    // The row's constant terms `a0 + ay * py` of Q, S and T per plane (the same operations as
    // `PlaneFrame::hit`, once per row instead of once per pixel group).
    let mut rows = [[0.0f64; 3]; MAX_FAST_PLANES];
    for (r, p) in rows.iter_mut().zip(planes) {
        if let Some(p) = p {
            *r = [&p.q, &p.s, &p.t].map(|a| a.a0 + a.ay * py);
        }
    }
    // 8 pixels per step, as two groups of 4 lanes: the per-plane tests, branches and
    // broadcasts are shared by both.
    for g in (0..n).step_by(8) {
        let px = [g, g + 4].map(|h| {
            _mm256_add_pd(
                _mm256_add_pd(_mm256_set1_pd((x_start + h) as f64), lanes),
                half,
            )
        });
        let mut best = [_mm256_set1_pd(f64::INFINITY); 2];
        let mut wh = _mm256_set1_epi32(NONE as i32);
        let mut u8s = _mm256_setzero_ps();
        let mut v8s = _mm256_setzero_ps();
        let mut f8 = _mm256_setzero_ps();
        for (idx, ((p, &tl), row)) in planes.iter().zip(t_lower).zip(&rows).enumerate() {
            let Some(p) = p else { continue };
            // Every lane has a hit nearer than this plane can be: skip it (exact, see caller).
            let tlv = _mm256_set1_pd(tl);
            let near = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(best[0], tlv),
                _mm256_cmp_pd::<_CMP_LE_OQ>(best[1], tlv),
            );
            if _mm256_movemask_pd(near) == 0xf {
                continue;
            }
            let [q_row, s_row, t_row] = row.map(|r| _mm256_set1_pd(r));
            let [qx, sx, tx, h] = [p.q.ax, p.s.ax, p.t.ax, p.h].map(|c| _mm256_set1_pd(c));
            let [u0, u1, v0, v1] = p.bounds.map(|b| _mm256_set1_pd(b));
            let tmin = _mm256_set1_pd(T_MIN);
            let hit = |px: __m256d, best: __m256d| {
                let q = _mm256_add_pd(q_row, _mm256_mul_pd(qx, px));
                let inv = _mm256_div_pd(_mm256_set1_pd(1.0), q);
                let t = _mm256_mul_pd(h, inv);
                let u = _mm256_mul_pd(_mm256_add_pd(s_row, _mm256_mul_pd(sx, px)), inv);
                let v = _mm256_mul_pd(_mm256_add_pd(t_row, _mm256_mul_pd(tx, px)), inv);
                let ok = _mm256_and_pd(
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GT_OQ>(t, tmin),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(t, best),
                    ),
                    _mm256_and_pd(
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(u, u0),
                            _mm256_cmp_pd::<_CMP_LE_OQ>(u, u1),
                        ),
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(v, v0),
                            _mm256_cmp_pd::<_CMP_LE_OQ>(v, v1),
                        ),
                    ),
                );
                (ok, inv, t, u, v)
            };
            let (ok_a, inv_a, t_a, u_a, v_a) = hit(px[0], best[0]);
            let (ok_b, inv_b, t_b, u_b, v_b) = hit(px[1], best[1]);
            if _mm256_movemask_pd(_mm256_or_pd(ok_a, ok_b)) == 0 {
                continue;
            }
            let [sxw, qxw, txh, qxh, syw, qyw, tyh, qyh] = p.jac.map(|c| _mm256_set1_pd(c));
            let footprint = |inv: __m256d, u: __m256d, v: __m256d| {
                let d =
                    |a: __m256d, w: __m256d, qa: __m256d| _mm256_sub_pd(a, _mm256_mul_pd(w, qa));
                let (ux, vx) = (d(sxw, u, qxw), d(txh, v, qxh));
                let (uy, vy) = (d(syw, u, qyw), d(tyh, v, qyh));
                _mm256_mul_pd(
                    _mm256_max_pd(
                        _mm256_add_pd(_mm256_mul_pd(ux, ux), _mm256_mul_pd(vx, vx)),
                        _mm256_add_pd(_mm256_mul_pd(uy, uy), _mm256_mul_pd(vy, vy)),
                    ),
                    _mm256_mul_pd(inv, inv),
                )
            };
            // The level of detail is a function of the footprint as f32 only: keep the
            // winner's, take the log below.
            let f = to_ps(footprint(inv_a, u_a, v_a), footprint(inv_b, u_b, v_b));
            let ok8 = to_ps_mask(ok_a, ok_b);
            best = [
                _mm256_blendv_pd(best[0], t_a, ok_a),
                _mm256_blendv_pd(best[1], t_b, ok_b),
            ];
            wh = _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(wh),
                _mm256_castsi256_ps(_mm256_set1_epi32(idx as i32)),
                ok8,
            ));
            u8s = _mm256_blendv_ps(u8s, to_ps(u_a, u_b), ok8);
            v8s = _mm256_blendv_ps(v8s, to_ps(v_a, v_b), ok8);
            f8 = _mm256_blendv_ps(f8, f, ok8);
        }
        // The plane indices (0..=255) as 8 bytes.
        let w16 = _mm_packus_epi32(
            _mm256_castsi256_si128(wh),
            _mm256_extracti128_si256::<1>(wh),
        );
        let w8 = _mm_packus_epi16(w16, w16);
        which[g..g + 8].copy_from_slice(&_mm_cvtsi128_si64(w8).to_le_bytes());
        let t8 = &mut ts[g..g + 8];
        // SAFETY: the slice has exactly the 8 lanes stored (unaligned stores).
        unsafe {
            _mm256_storeu_pd(t8.as_mut_ptr(), best[0]);
            _mm256_storeu_pd(t8.as_mut_ptr().add(4), best[1]);
        }
        crate::texture::avx2::store8(&mut us[g..g + 8], u8s);
        crate::texture::avx2::store8(&mut vs[g..g + 8], v8s);
        crate::texture::avx2::store8(&mut lods[g..g + 8], f8);
    }
    // lod_from_footprint_sq of the winners' footprints, 8 at a time: 0.5 * fast_log2(f) for
    // f > 1, else 0. A pass of its own, as with AVX-512: in the loop above, the polynomial's
    // chain of dependent operations lengthened each group's latency.
    let c = crate::texture::LOG2_POLY;
    for g in (0..n).step_by(8) {
        let f = crate::texture::avx2::load8(&lods[g..g + 8]);
        let bits = _mm256_castps_si256(f);
        let e = _mm256_cvtepi32_ps(_mm256_sub_epi32(
            _mm256_and_si256(_mm256_srli_epi32::<23>(bits), _mm256_set1_epi32(0xff)),
            _mm256_set1_epi32(127),
        ));
        let m = _mm256_castsi256_ps(_mm256_or_si256(
            _mm256_and_si256(bits, _mm256_set1_epi32(0x007f_ffff)),
            _mm256_set1_epi32(0x3f80_0000),
        ));
        let x = _mm256_sub_ps(m, _mm256_set1_ps(1.0));
        // t * (c0 + t * (c1 + t * (c2 + t * (c3 + t * c4)))), as in `fast_log2`.
        let step = |ci: f32, acc: __m256| _mm256_add_ps(_mm256_set1_ps(ci), _mm256_mul_ps(x, acc));
        let poly = step(
            c[0],
            step(c[1], step(c[2], step(c[3], _mm256_set1_ps(c[4])))),
        );
        let log = _mm256_add_ps(e, _mm256_mul_ps(x, poly));
        let lod = _mm256_and_ps(
            _mm256_mul_ps(_mm256_set1_ps(0.5), log),
            _mm256_cmp_ps::<_CMP_GT_OQ>(f, _mm256_set1_ps(1.0)),
        );
        crate::texture::avx2::store8(&mut lods[g..g + 8], lod);
    }
}

/// [`geometry_avx2`] with AVX-512: 8 pixels per instruction in `f64` (the texture
/// coordinates and the winner's footprint kept in 8 `f32` lanes), then the level of detail
/// from the footprint 16 pixels at a time; the same operations in the same order as the
/// portable code (no fused multiply-add), hence its bits. Lane masks are `__mmask8` registers
/// instead of vector masks. All slices have the same length, a multiple of 8.
///
/// # Safety
/// The CPU must support AVX-512 F, BW, VL and AVX2 (`texture::avx512::cpu_has`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn geometry_avx512(
    planes: &[Option<PlaneFrame<'_>>],
    t_lower: &[f64],
    x_start: usize,
    py: f64,
    which: &mut [u8],
    ts: &mut [f64],
    us: &mut [f32],
    vs: &mut [f32],
    lods: &mut [f32],
) {
    use std::arch::x86_64::*;
    let n = which.len();
    assert!(
        n.is_multiple_of(8) && ts.len() == n && us.len() == n && vs.len() == n && lods.len() == n
    );
    let lanes = _mm512_setr_pd(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let half = _mm512_set1_pd(0.5);
    for g in (0..n).step_by(8) {
        let px = _mm512_add_pd(
            _mm512_add_pd(_mm512_set1_pd((x_start + g) as f64), lanes),
            half,
        );
        let mut best = _mm512_set1_pd(f64::INFINITY);
        let mut wh = _mm256_set1_epi32(NONE as i32);
        let mut u8s = _mm256_setzero_ps();
        let mut v8s = _mm256_setzero_ps();
        let mut f8 = _mm256_setzero_ps();
        for (idx, (p, &tl)) in planes.iter().zip(t_lower).enumerate() {
            let Some(p) = p else { continue };
            // Every lane has a hit nearer than this plane can be: skip it (exact, see caller).
            if _mm512_cmp_pd_mask::<_CMP_LE_OQ>(best, _mm512_set1_pd(tl)) == 0xff {
                continue;
            }
            let row = |a: &Affine| _mm512_set1_pd(a.a0 + a.ay * py);
            let q = _mm512_add_pd(row(&p.q), _mm512_mul_pd(_mm512_set1_pd(p.q.ax), px));
            let inv = _mm512_div_pd(_mm512_set1_pd(1.0), q);
            let t = _mm512_mul_pd(_mm512_set1_pd(p.h), inv);
            let u = _mm512_mul_pd(
                _mm512_add_pd(row(&p.s), _mm512_mul_pd(_mm512_set1_pd(p.s.ax), px)),
                inv,
            );
            let v = _mm512_mul_pd(
                _mm512_add_pd(row(&p.t), _mm512_mul_pd(_mm512_set1_pd(p.t.ax), px)),
                inv,
            );
            let [u0, u1, v0, v1] = p.bounds.map(|b| _mm512_set1_pd(b));
            let ok = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(t, _mm512_set1_pd(T_MIN));
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(ok, t, best);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(ok, u, u0);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LE_OQ>(ok, u, u1);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(ok, v, v0);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LE_OQ>(ok, v, v1);
            if ok == 0 {
                continue;
            }
            let [sxw, qxw, txh, qxh, syw, qyw, tyh, qyh] = p.jac;
            let d = |a: f64, w: __m512d, qa: f64| {
                _mm512_sub_pd(_mm512_set1_pd(a), _mm512_mul_pd(w, _mm512_set1_pd(qa)))
            };
            let (ux, vx) = (d(sxw, u, qxw), d(txh, v, qxh));
            let (uy, vy) = (d(syw, u, qyw), d(tyh, v, qyh));
            let fp2 = _mm512_mul_pd(
                _mm512_max_pd(
                    _mm512_add_pd(_mm512_mul_pd(ux, ux), _mm512_mul_pd(vx, vx)),
                    _mm512_add_pd(_mm512_mul_pd(uy, uy), _mm512_mul_pd(vy, vy)),
                ),
                _mm512_mul_pd(inv, inv),
            );
            // The level of detail is a function of the footprint as f32 only: keep the
            // winner's, take the log below.
            let f = _mm512_cvtpd_ps(fp2);
            best = _mm512_mask_blend_pd(ok, best, t);
            wh = _mm256_mask_blend_epi32(ok, wh, _mm256_set1_epi32(idx as i32));
            u8s = _mm256_mask_blend_ps(ok, u8s, _mm512_cvtpd_ps(u));
            v8s = _mm256_mask_blend_ps(ok, v8s, _mm512_cvtpd_ps(v));
            f8 = _mm256_mask_blend_ps(ok, f8, f);
        }
        // The plane indices (0..=255) as 8 bytes.
        let w8 = _mm256_cvtepi32_epi8(wh);
        let (w8s, t8, u8o, v8o, l8o) = (
            &mut which[g..g + 8],
            &mut ts[g..g + 8],
            &mut us[g..g + 8],
            &mut vs[g..g + 8],
            &mut lods[g..g + 8],
        );
        // SAFETY: each slice has exactly the 8 lanes stored (unaligned stores).
        unsafe {
            _mm_storel_epi64(w8s.as_mut_ptr().cast(), w8);
            _mm512_storeu_pd(t8.as_mut_ptr(), best);
            _mm256_storeu_ps(u8o.as_mut_ptr(), u8s);
            _mm256_storeu_ps(v8o.as_mut_ptr(), v8s);
            _mm256_storeu_ps(l8o.as_mut_ptr(), f8);
        }
    }
    // lod_from_footprint_sq of the winners' footprints, 16 at a time: 0.5 * fast_log2(f) for
    // f > 1, else 0. A pass of its own: in the loop above, the polynomial's chain of dependent
    // operations lengthened each group's latency, which bounded the speed.
    let c = crate::texture::LOG2_POLY;
    for g in (0..n).step_by(16) {
        let lanes: __mmask16 = if n - g >= 16 { 0xffff } else { 0x00ff };
        // SAFETY: the lanes of `lanes` are in bounds (g + 8 <= n, or g + 16 <= n); masked lanes
        // are not accessed.
        let f = unsafe { _mm512_maskz_loadu_ps(lanes, lods.as_ptr().add(g)) };
        let bits = _mm512_castps_si512(f);
        let e = _mm512_cvtepi32_ps(_mm512_sub_epi32(
            _mm512_and_si512(_mm512_srli_epi32::<23>(bits), _mm512_set1_epi32(0xff)),
            _mm512_set1_epi32(127),
        ));
        let m = _mm512_castsi512_ps(_mm512_or_si512(
            _mm512_and_si512(bits, _mm512_set1_epi32(0x007f_ffff)),
            _mm512_set1_epi32(0x3f80_0000),
        ));
        let x = _mm512_sub_ps(m, _mm512_set1_ps(1.0));
        // t * (c0 + t * (c1 + t * (c2 + t * (c3 + t * c4)))), as in `fast_log2`.
        let step = |ci: f32, acc: __m512| _mm512_add_ps(_mm512_set1_ps(ci), _mm512_mul_ps(x, acc));
        let poly = step(
            c[0],
            step(c[1], step(c[2], step(c[3], _mm512_set1_ps(c[4])))),
        );
        let log = _mm512_add_ps(e, _mm512_mul_ps(x, poly));
        let above_one = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(f, _mm512_set1_ps(1.0));
        let lod = _mm512_maskz_mul_ps(above_one, _mm512_set1_ps(0.5), log);
        // SAFETY: as for the load.
        unsafe { _mm512_mask_storeu_ps(lods.as_mut_ptr().add(g), lanes, lod) };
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
    /// `|N|`, the length of `Q`'s linear form.
    n_len: f64,
    bounds: [f64; 4],
    /// The Jacobian's numerators in level-0 texels: `[S_x w, Q_x w, T_x h, Q_x h, S_y w,
    /// Q_y w, T_y h, Q_y h]` for a `w x h` texture.
    jac: [f64; 8],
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
        let (s, t, q) = (
            Affine::of_linear_form(sv, f),
            Affine::of_linear_form(tv, f),
            Affine::of_linear_form(n, f),
        );
        let (w, hh) = (map.texture.width() as f64, map.texture.height() as f64);
        Some(Self {
            s,
            t,
            q,
            h,
            n_len: nn.sqrt(),
            bounds: map.bounds.unwrap_or([
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
            ]),
            jac: [
                s.ax * w,
                q.ax * w,
                t.ax * hh,
                q.ax * hh,
                s.ay * w,
                q.ay * w,
                t.ay * hh,
                q.ay * hh,
            ],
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
        // Jacobian of the homography: du/dpx = (S_x - u Q_x) / Q, etc., in texels; the common
        // factor 1/Q^2 of the squared lengths is applied once.
        let [sxw, qxw, txh, qxh, syw, qyw, tyh, qyh] = self.jac;
        let (ux, vx) = (sxw - u * qxw, txh - v * qxh);
        let (uy, vy) = (syw - u * qyw, tyh - v * qyh);
        let fp2 = (ux * ux + vx * vx).max(uy * uy + vy * vy) * (inv * inv);
        Some((t, u as f32, v as f32, lod_from_footprint_sq(fp2)))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::DQuat;

    use super::*;
    use crate::{DeadLeavesParams, Pose, TexturedRect, TexturedSphere};

    /// Stimulus (clamped, slanted), tiled background (mirrored), optionally a sphere (general
    /// path), and a small checkerboard-textured plane whose odd-sized texture has levels that
    /// do not halve evenly.
    fn scene(with_sphere: bool) -> Scene {
        let a = Arc::new(
            DeadLeavesParams::man_made()
                .size(256)
                .seed(3)
                .generate()
                .unwrap(),
        );
        let b = Arc::new(
            DeadLeavesParams::natural()
                .size(200)
                .seed(4)
                .generate()
                .unwrap(),
        );
        let c = Arc::new(Texture::checkerboard(75, 13, 1).unwrap());
        let mut s = Scene::new();
        let centre = DVec3::new(0.1, -0.05, 1.5);
        let facing = Pose::look_at(centre, centre * 2.0, DVec3::NEG_Y).unwrap();
        let slanted = Pose::new(centre, facing.rotation * DQuat::from_rotation_y(0.6));
        s.push(TexturedRect::from_pose(slanted, 1.5, 1.5, a.clone()).unwrap());
        let small = Pose::new(DVec3::new(-0.3, 0.2, 0.9), DQuat::from_rotation_x(0.9));
        s.push(TexturedRect::from_pose(small, 0.3, 0.2, c).unwrap());
        let wall = Pose::new(DVec3::new(0.0, 0.0, 6.0), DQuat::from_rotation_y(0.1));
        s.push(
            TexturedRect::from_pose(wall, 30.0, 30.0, b)
                .unwrap()
                .with_tile_size(1.5)
                .unwrap(),
        );
        if with_sphere {
            let p = Pose::new(DVec3::new(0.3, 0.1, 1.0), DQuat::IDENTITY);
            s.push(TexturedSphere::new(p, 0.2, a).unwrap());
        }
        s
    }

    /// The SIMD kernels this CPU supports, narrowest first.
    fn simd_levels() -> Vec<Kernels> {
        let detected = Kernels::detected();
        [Kernels::Avx2, Kernels::Avx512]
            .into_iter()
            .filter(|&k| k <= detected)
            .collect()
    }

    #[test]
    fn simd_kernels_give_the_portable_bits() {
        let levels = simd_levels();
        for with_sphere in [false, true] {
            let s = scene(with_sphere);
            for pose in [
                Pose::default(),
                Pose::look_at(
                    DVec3::new(-0.034, 0.0, 0.0),
                    DVec3::new(0.0, 0.0, 1.2),
                    DVec3::NEG_Y,
                )
                .unwrap(),
                Pose::new(DVec3::new(0.2, -0.1, -0.5), DQuat::from_rotation_y(-0.3)),
            ] {
                let cam = Camera::new(320, 240, 90f64.to_radians(), pose).unwrap();
                // Widths 37 and 8 end in a group of 8 pixels (AVX-512 texture tail); the
                // 648-px rows of the wide camera span three chunks, the last of 8 pixels.
                let wide = Camera::new(648, 40, 120f64.to_radians(), pose).unwrap();
                for (cam, roi) in [
                    (&cam, Roi::full(&cam)),
                    (&cam, Roi::new(3, 5, 37, 11)),
                    (&cam, Roi::new(250, 100, 8, 3)),
                    (&cam, Roi::new(80, 40, 160, 160)),
                    (&wide, Roi::full(&wide)),
                ] {
                    let mut portable = vec![0.0f32; roi.len()];
                    let used = s
                        .render_roi_with(cam, roi, &mut portable, Kernels::Portable)
                        .unwrap();
                    assert_eq!(used, Kernels::Portable);
                    for &k in &levels {
                        let mut simd = vec![0.0f32; roi.len()];
                        // Each level really runs (the scene's textures fit 32-bit indices).
                        let used = s.render_roi_with(cam, roi, &mut simd, k).unwrap();
                        assert_eq!(used, k);
                        let same = simd
                            .iter()
                            .zip(&portable)
                            .all(|(x, y)| x.to_bits() == y.to_bits());
                        assert!(same, "{k:?}, sphere {with_sphere}, roi {roi:?}");
                    }
                }
            }
        }
    }

    /// `Kernels::detected` agrees with the CPU flags the kernel reports, so the bit-identity
    /// test above runs every kernel this machine has (it would silently test fewer if the
    /// detection were broken).
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    #[test]
    fn detection_matches_the_cpu_flags() {
        let info = std::fs::read_to_string("/proc/cpuinfo").unwrap();
        let flags: Vec<&str> = info
            .lines()
            .find(|l| l.starts_with("flags"))
            .unwrap()
            .split_whitespace()
            .collect();
        let has = |f: &str| flags.contains(&f);
        let expected = if ["avx512f", "avx512bw", "avx512vl", "avx2"]
            .iter()
            .all(|f| has(f))
        {
            Kernels::Avx512
        } else if has("avx2") {
            Kernels::Avx2
        } else {
            Kernels::Portable
        };
        assert_eq!(Kernels::detected(), expected);
    }

    #[test]
    fn render_roi_with_never_uses_wider_kernels_than_asked() {
        let s = scene(false);
        let cam = Camera::new(320, 240, 90f64.to_radians(), Pose::default()).unwrap();
        let roi = Roi::new(80, 40, 160, 160);
        let mut out = vec![0.0f32; roi.len()];
        for k in [Kernels::Portable, Kernels::Avx2, Kernels::Avx512] {
            let used = s.render_roi_with(&cam, roi, &mut out, k).unwrap();
            assert!(
                used <= k && used <= Kernels::detected(),
                "{k:?} -> {used:?}"
            );
        }
    }
}
