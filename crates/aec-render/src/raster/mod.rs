//! The fast path of [`Scene::render_roi`](crate::Scene::render_roi): the planes of a scene
//! through per-frame pixel-to-texture homographies, two passes per chunk of a row.
//!
//! Per chunk of (up to) [`CHUNK`] pixels of a row, first the **geometry pass** (per pixel the
//! nearest plane hit, its ray parameter, texture coordinates and level of detail), then the
//! **texture pass** (per plane, the trilinear texture reads of its pixels). Splitting them
//! keeps the long dependency chain of each pixel (division, footprint, log) out of the
//! texture-read loop, so the reads of neighbouring pixels overlap (measured: 1.6x faster than
//! one pass), and lets each pass run 4 (geometry, `f64`) or 8 (texture, `f32`) pixels per AVX2
//! instruction, 8 and 16 with AVX-512. The passes hand their per-pixel values over in a
//! [`Chunk`]. Every [`Level`] (portable, AVX2, AVX-512; see aec-simd) gives the same bits (tested in
//! `tests.rs`).
//!
//! # Layout
//!
//! This file holds the choice of the kernels ([`Raster`]: the level and the dispatch), the buffer of the passes ([`Chunk`]) and the per-frame geometry they share
//! ([`CameraFrame`], [`PlaneFrame`], [`FastPlanes`]). Each instruction set's two passes are in
//! their own file: `scalar.rs` (portable, the reference of the bits), `avx2.rs` and
//! `avx512.rs`, all called only from here.

use aec_simd::Level;
use glam::DVec3;

use crate::camera::Camera;
use crate::roi::Roi;
use crate::surface::{PlanarMap, Surface, T_MIN, lod_from_footprint_sq};
use crate::texture::{Address, Texture};

mod scalar;

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(target_arch = "x86_64")]
mod avx512;

#[cfg(test)]
mod tests;

/// Planar surfaces beyond this many (in insertion order) are rendered by the general ray-cast
/// path instead of the homography fast path (keeps the fast path allocation-free).
pub const MAX_FAST_PLANES: usize = 8;

/// "No fast-path plane" in the per-pixel plane index.
pub(crate) const NONE: u8 = u8::MAX;

/// Pixels per chunk: a row of the iCub camera (320 px; 8 KB of stack), so one call per pass
/// and row, whose set-up (tables, broadcasts) cost 5 % of the time with chunks of 64 px.
pub(crate) const CHUNK: usize = 320;

/// The pixels `(x_start + k + 0.5, py)`, `k < len`, of one chunk of a row, and what the
/// passes compute for them: the geometry pass writes `which` (the index of the nearest plane
/// in [`FastPlanes::planes`], or [`NONE`]), `ts` (its ray parameter, infinite without a
/// hit), `us`, `vs` (texture coordinates) and `lods` (level of detail); the texture pass reads
/// those and writes `vals` (the texture value) for every pixel of a plane. The values of
/// pixels without a plane hit are unspecified except `which` and `ts`.
///
/// The SIMD passes run over `len` rounded up to 8 pixels ([`Raster::begin`]): the extra pixels
/// lie past the end of the chunk and are discarded, and every pixel's arithmetic depends only
/// on its own coordinates.
#[derive(Debug, Clone)]
pub(crate) struct Chunk {
    x_start: usize,
    py: f64,
    /// Pixels the passes compute (`<= CHUNK`).
    len: usize,
    which: [u8; CHUNK],
    ts: [f64; CHUNK],
    us: [f32; CHUNK],
    vs: [f32; CHUNK],
    lods: [f32; CHUNK],
    vals: [f32; CHUNK],
}

impl Chunk {
    /// An empty chunk.
    pub(crate) fn new() -> Self {
        Self {
            x_start: 0,
            py: 0.5,
            len: 0,
            which: [NONE; CHUNK],
            ts: [0.0; CHUNK],
            us: [0.0; CHUNK],
            vs: [0.0; CHUNK],
            lods: [0.0; CHUNK],
            vals: [0.0; CHUNK],
        }
    }

    /// The ray parameter of pixel `k`'s nearest plane hit (infinite without one).
    pub(crate) fn t(&self, k: usize) -> f64 {
        self.ts[..self.len][k]
    }

    /// Marks pixel `k` as hitting no plane (a nearer surface of the general path hides it).
    pub(crate) fn clear_hit(&mut self, k: usize) {
        self.which[..self.len][k] = NONE;
    }

    /// The first `n` pixels as `(plane index or NONE, texture value)`.
    pub(crate) fn hits(&self, n: usize) -> impl Iterator<Item = (u8, f32)> + '_ {
        assert!(n <= self.len);
        self.which[..n]
            .iter()
            .copied()
            .zip(self.vals[..n].iter().copied())
    }
}

/// The planes of a scene that go through the fast path (at most [`MAX_FAST_PLANES`]), as one
/// camera sees them.
#[derive(Debug, Clone)]
pub(crate) struct FastPlanes<'a> {
    /// `None` for a plane the camera sees edge-on.
    planes: [Option<PlaneFrame<'a>>; MAX_FAST_PLANES],
    /// Each plane's index in the scene.
    ids: [usize; MAX_FAST_PLANES],
    /// A lower bound of each plane's ray parameter over the pixels of the call (see
    /// [`FastPlanes::new`]).
    t_lower: [f64; MAX_FAST_PLANES],
    len: usize,
}

impl<'a> FastPlanes<'a> {
    /// The first [`MAX_FAST_PLANES`] planar `surfaces` (those with a [`Surface::planar_map`])
    /// seen by the camera `frame`, for rendering `roi`.
    pub(crate) fn new(surfaces: &'a [Box<dyn Surface>], frame: &CameraFrame, roi: Roi) -> Self {
        let mut planes: [Option<PlaneFrame<'_>>; MAX_FAST_PLANES] = [None; MAX_FAST_PLANES];
        let mut ids = [usize::MAX; MAX_FAST_PLANES];
        let mut n_fast = 0;
        for (i, s) in surfaces.iter().enumerate() {
            if n_fast == MAX_FAST_PLANES {
                break;
            }
            if let Some(map) = s.planar_map() {
                // A camera on the plane sees it edge-on: nothing to draw, nothing to hide.
                planes[n_fast] = PlaneFrame::new(&map, frame);
                ids[n_fast] = i;
                n_fast += 1;
            }
        }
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
        for (tl, p) in t_lower.iter_mut().zip(&planes[..n_fast]) {
            if let Some(p) = p {
                let bound = p.h.abs() / (p.n_len * dir_max) * (1.0 - 1e-6);
                *tl = if bound.is_finite() { bound } else { 0.0 };
            }
        }
        Self {
            planes,
            ids,
            t_lower,
            len: n_fast,
        }
    }

    /// Number of fast-path planes.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The planes; a pixel's plane index in [`Chunk`] indexes this.
    pub(crate) fn planes(&self) -> &[Option<PlaneFrame<'a>>] {
        &self.planes[..self.len]
    }

    /// The planes' lower bounds of the ray parameter.
    pub(crate) fn t_lower(&self) -> &[f64] {
        &self.t_lower[..self.len]
    }

    /// Whether the scene's surface `i` is one of the planes.
    pub(crate) fn contains(&self, i: usize) -> bool {
        self.ids[..self.len].contains(&i)
    }
}

/// The kernels chosen for one frame: the widest that this CPU runs and that can sample every
/// fast-path plane's texture, no wider than asked. Constructed only by [`Raster::new`], which
/// checks the CPU, so that its passes can call the SIMD kernels safely.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Raster {
    level: Level,
}

impl Raster {
    /// The widest kernels, no wider than `wanted`, that can render `planes` on this CPU (the
    /// SIMD samplers need a texture small enough for 32-bit gather indices).
    pub(crate) fn new(planes: &FastPlanes<'_>, wanted: Level) -> Self {
        let simd_textures = planes
            .planes()
            .iter()
            .flatten()
            .all(|p| p.texture.simd_tables().is_some());
        let level = [Level::Avx512, Level::Avx2]
            .into_iter()
            .find(|&k| wanted >= k && simd_textures && k.runs_here())
            .unwrap_or(Level::Portable);
        Self { level }
    }

    /// The level of the kernels used.
    pub(crate) fn level(self) -> Level {
        self.level
    }

    /// Starts the chunk of the `n` pixels `(x_start + k + 0.5, py)` (`n <= CHUNK`): the passes
    /// will compute `n` pixels, rounded up to a multiple of 8 for the SIMD kernels.
    pub(crate) fn begin(self, chunk: &mut Chunk, x_start: usize, py: f64, n: usize) {
        let len = if self.level == Level::Portable {
            n
        } else {
            n.next_multiple_of(8)
        };
        assert!(len <= CHUNK, "a chunk holds at most {CHUNK} pixels");
        chunk.x_start = x_start;
        chunk.py = py;
        chunk.len = len;
    }

    /// The geometry pass over the chunk: per pixel the nearest of `planes`, its ray
    /// parameter, texture coordinates and level of detail (see [`Chunk`]).
    pub(crate) fn geometry(self, planes: &FastPlanes<'_>, chunk: &mut Chunk) {
        match self.level {
            Level::Portable => scalar::geometry(planes, chunk),
            // SAFETY: `Raster::new` chose these kernels only if the CPU runs them.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::geometry(planes, chunk) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::geometry(planes, chunk) },
            // `Raster::new` never chooses SIMD kernels off x86-64 (nor a later level).
            _ => scalar::geometry(planes, chunk),
        }
    }

    /// The texture pass over the chunk: every pixel whose nearest plane is one of `planes`
    /// gets that plane's trilinear texture value (the geometry pass must have run).
    pub(crate) fn texture(self, planes: &FastPlanes<'_>, chunk: &mut Chunk) {
        for (idx, p) in planes.planes().iter().enumerate() {
            if let Some(p) = p {
                self.sample(p.texture, p.address, idx as u8, chunk);
            }
        }
    }

    /// `vals[k]` = the trilinear sample of `texture` at `(us[k], vs[k])`, level of detail
    /// `lods[k]`, for the pixels of the chunk with `which[k] == id` (the others keep their
    /// value).
    ///
    /// # Panics
    /// With SIMD kernels, if `texture` has no SIMD tables (`Raster::new` checked the planes'
    /// textures).
    fn sample(self, texture: &Texture, address: Address, id: u8, chunk: &mut Chunk) {
        match self.level {
            Level::Portable => scalar::sample(texture, address, id, chunk),
            // SAFETY: `Raster::new` chose these kernels only if the CPU runs them.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::sample(texture, address, id, chunk) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::sample(texture, address, id, chunk) },
            // `Raster::new` never chooses SIMD kernels off x86-64 (nor a later level).
            _ => scalar::sample(texture, address, id, chunk),
        }
    }
}

/// The camera as an affine map from continuous pixel coordinates to world ray directions:
/// `dir(px, py) = d0 + px * dx + py * dy`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CameraFrame {
    pub(crate) origin: DVec3,
    d0: DVec3,
    pub(crate) dx: DVec3,
    pub(crate) dy: DVec3,
}

impl CameraFrame {
    pub(crate) fn new(camera: &Camera) -> Self {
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
    pub(crate) fn dir(&self, px: f64, py: f64) -> DVec3 {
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
pub(crate) struct PlaneFrame<'a> {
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
