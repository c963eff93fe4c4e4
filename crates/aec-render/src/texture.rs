//! Grayscale textures with a mip-map pyramid and trilinear sampling by footprint.
//!
//! Texture coordinates `(u, v)` are continuous: `u` runs from 0 at the left edge to 1 at the
//! right edge, `v` from 0 at the top row to 1 at the bottom row, on every mip level. Texel
//! `(i, j)` of a `w x h` level covers `[i/w, (i+1)/w) x [j/h, (j+1)/h)` and its centre is at
//! `((i + 0.5)/w, (j + 0.5)/h)`.

use serde::{Deserialize, Serialize};

use crate::error::TextureError;

/// What texture coordinates outside `[0, 1]` read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Address {
    /// Clamp to edge: outside `[0, 1]` the edge texels repeat (bilinear filtering near the edge
    /// also uses the edge texel). The default; used for the stimulus plane, whose surface ends at
    /// the texture edge anyway.
    #[default]
    Clamp,
    /// Mirrored repeat with period 2: `u` in `[1, 2]` reads the texture mirrored, `[2, 3]`
    /// straight again, and so on, so tiled copies meet without seams. Used to tile a background
    /// and for the back half of a sphere.
    Mirror,
}

/// One level of the pyramid: its texels are `data[offset..offset + width * height]` of the
/// texture's one buffer (all levels back to back, so the SIMD sampler addresses every level
/// from one base pointer).
#[derive(Debug, Clone, PartialEq)]
struct Level {
    width: usize,
    height: usize,
    offset: usize,
    /// `width` and `height` as `f32`, the last column/row index as `f32` and `usize`,
    /// precomputed for the sampling hot path.
    width_f: f32,
    height_f: f32,
    last_xf: f32,
    last_yf: f32,
    last_x: usize,
    last_y: usize,
}

impl Level {
    fn new(width: usize, height: usize, offset: usize) -> Self {
        Self {
            width,
            height,
            offset,
            width_f: width as f32,
            height_f: height as f32,
            last_xf: (width - 1) as f32,
            last_yf: (height - 1) as f32,
            last_x: width - 1,
            last_y: height - 1,
        }
    }
}

/// Each level's constants as tables of 32 entries (zero-padded; a texture has fewer than 32
/// levels), indexed by level in the SIMD samplers (AVX-512: one two-register permute each;
/// AVX2: the offsets, by four permutes, when a group of pixels spans several levels).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // read by the x86-64 samplers only
struct LevelTables {
    /// Offset of the level's texels in the texture's buffer.
    offset: [i32; 32],
    /// Width, as `i32` and `f32`.
    width: [i32; 32],
    width_f: [f32; 32],
    /// Height as `f32`.
    height_f: [f32; 32],
    /// Last column as `f32`, last row as `i32` and `f32`.
    last_xf: [f32; 32],
    last_y: [i32; 32],
    last_yf: [f32; 32],
}

impl LevelTables {
    /// `None` if a table cannot hold the levels or an offset is not an `i32`.
    fn new(levels: &[Level], data_len: usize) -> Option<Self> {
        if i32::try_from(data_len).is_err() || levels.len() >= 32 {
            return None;
        }
        let mut t = Self {
            offset: [0; 32],
            width: [0; 32],
            width_f: [0.0; 32],
            height_f: [0.0; 32],
            last_xf: [0.0; 32],
            last_y: [0; 32],
            last_yf: [0.0; 32],
        };
        for (k, l) in levels.iter().enumerate() {
            // All below data_len, which fits (checked).
            t.offset[k] = l.offset as i32;
            t.width[k] = l.width as i32;
            t.width_f[k] = l.width_f;
            t.height_f[k] = l.height_f;
            t.last_xf[k] = l.last_xf;
            t.last_y[k] = l.last_y as i32;
            t.last_yf[k] = l.last_yf;
        }
        Some(t)
    }
}

/// A grayscale `f32` texture (values in `[0, 1]`) with its mip-map pyramid.
///
/// Level 0 is the image itself; level `k + 1` has size `max(1, floor(w_k / 2))` x
/// `max(1, floor(h_k / 2))` and is the exact area-weighted box average of level `k` (each
/// output texel averages the input area it covers, with fractional weights when the size is
/// odd), down to 1 x 1. Building the pyramid costs about a third more memory than the image.
///
/// Sampling ([`Texture::sample`]) is trilinear: bilinear on the two levels whose texel size
/// brackets the footprint, linearly blended in `log2(footprint)` (the level-`k` texel is taken
/// as `2^k` level-0 texels).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    levels: Vec<Level>,
    /// All levels' texels, level 0 first, and one padding texel (0) at the end, so that the
    /// AVX-512 sampler can read every texel together with its right neighbour.
    data: Vec<f32>,
    /// Per-level constants for the SIMD samplers; `None` if the texture is too large for
    /// 32-bit indices (then only the scalar sampler is used).
    simd_tables: Option<LevelTables>,
}

impl Texture {
    /// A texture from row-major texels (row 0 at the top), building the pyramid.
    ///
    /// # Errors
    /// [`TextureError::ZeroSize`], [`TextureError::LengthMismatch`], and
    /// [`TextureError::TexelOutOfRange`] for a texel that is not finite or outside `[0, 1]`.
    pub fn from_pixels(
        width: usize,
        height: usize,
        pixels: Vec<f32>,
    ) -> Result<Self, TextureError> {
        if width == 0 || height == 0 {
            return Err(TextureError::ZeroSize { width, height });
        }
        if pixels.len() != width * height {
            return Err(TextureError::LengthMismatch {
                width,
                height,
                len: pixels.len(),
            });
        }
        if let Some((index, &value)) = pixels
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
        {
            return Err(TextureError::TexelOutOfRange { index, value });
        }
        let mut levels = vec![Level::new(width, height, 0)];
        let mut data = pixels;
        loop {
            // The vector holds at least level 0.
            let last = &levels[levels.len() - 1];
            if last.width == 1 && last.height == 1 {
                break;
            }
            let (w2, h2) = ((last.width / 2).max(1), (last.height / 2).max(1));
            let next = reduce(
                last.width,
                last.height,
                &data[last.offset..][..last.width * last.height],
                w2,
                h2,
            );
            let offset = data.len();
            data.extend_from_slice(&next);
            levels.push(Level::new(w2, h2, offset));
        }
        data.push(0.0);
        // The AVX2 sampler computes level k's size as max(1, w >> k), which is what the loop
        // above builds (floor(floor(w / 2^k) / 2) = floor(w / 2^(k+1))); both SIMD samplers
        // index with i32.
        let simd_tables = LevelTables::new(&levels, data.len());
        Ok(Self {
            levels,
            data,
            simd_tables,
        })
    }

    /// A checkerboard of `cell` x `cell` texel squares, 0 and 1, texel (0, 0) black.
    ///
    /// # Errors
    /// [`TextureError::ZeroSize`], [`TextureError::ZeroCell`].
    pub fn checkerboard(width: usize, height: usize, cell: usize) -> Result<Self, TextureError> {
        if cell == 0 {
            return Err(TextureError::ZeroCell { cell });
        }
        let mut px = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                px.push(((x / cell + y / cell) % 2) as f32);
            }
        }
        Self::from_pixels(width, height, px)
    }

    /// A texture of one constant value (clamped to `[0, 1]`; NaN reads as 0).
    ///
    /// # Errors
    /// [`TextureError::ZeroSize`].
    pub fn constant(width: usize, height: usize, value: f32) -> Result<Self, TextureError> {
        let v = if value.is_nan() {
            0.0
        } else {
            value.clamp(0.0, 1.0)
        };
        Self::from_pixels(width, height, vec![v; width * height])
    }

    /// Width of level 0 in texels.
    pub fn width(&self) -> usize {
        self.levels[0].width
    }

    /// Height of level 0 in texels.
    pub fn height(&self) -> usize {
        self.levels[0].height
    }

    /// Level-0 texels, row-major.
    pub fn pixels(&self) -> &[f32] {
        &self.data[..self.width() * self.height()]
    }

    /// Number of mip levels (level 0 included; the last one is 1 x 1).
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// `(width, height, texels)` of mip level `k`, or `None` past the last level.
    pub fn level(&self, k: usize) -> Option<(usize, usize, &[f32])> {
        self.levels.get(k).map(|l| {
            (
                l.width,
                l.height,
                &self.data[l.offset..][..l.width * l.height],
            )
        })
    }

    /// Bilinear sample of mip level `k` (clamped to the last level) at `(u, v)`.
    pub fn sample_level(&self, k: usize, u: f32, v: f32, address: Address) -> f32 {
        let l = &self.levels[k.min(self.levels.len() - 1)];
        bilinear(
            l,
            &self.data,
            address_coord(u, address),
            address_coord(v, address),
        )
    }

    /// Trilinear sample at `(u, v)` for a pixel footprint of `texels_per_pixel` level-0 texels
    /// (the length of the larger of the two screen-axis derivatives of the texel coordinates).
    ///
    /// A footprint `<= 1` (magnification) samples level 0 bilinearly; larger footprints blend
    /// the two levels around `log2(texels_per_pixel)`; beyond the pyramid, the 1 x 1 level.
    /// NaN or negative footprints read as magnification.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, texels_per_pixel: f32, address: Address) -> f32 {
        let lod = if texels_per_pixel > 1.0 {
            fast_log2(texels_per_pixel)
        } else {
            0.0
        };
        self.sample_lod(u, v, lod, address)
    }

    /// Trilinear sample at level of detail `lod` (`log2` of the footprint in level-0 texels;
    /// `<= 0` or NaN reads level 0 bilinearly). NaN texture coordinates read the edge texel.
    #[inline(always)]
    pub fn sample_lod(&self, u: f32, v: f32, lod: f32, address: Address) -> f32 {
        let u = address_coord(u, address);
        let v = address_coord(v, address);
        let top = self.levels.len() - 1;
        if lod.is_nan() || lod <= 0.0 {
            return bilinear(&self.levels[0], &self.data, u, v);
        }
        let k = floor_small(lod).min(top);
        let a = bilinear(&self.levels[k], &self.data, u, v);
        if k == top {
            a
        } else {
            let b = bilinear(&self.levels[k + 1], &self.data, u, v);
            a + (lod - k as f32) * (b - a)
        }
    }
}

/// Trilinear sampling of 8 pixels at a time with AVX2 gathers: the same arithmetic, in the
/// same order, as [`Texture::sample_lod`] (no fused multiply-add), so the results are
/// bit-identical to the scalar sampler (tested).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    use super::{Address, Level, Texture};

    /// Whether [`sample_masked`] can run on this CPU for `texture`.
    pub(crate) fn usable(texture: &Texture) -> bool {
        texture.simd_tables.is_some() && std::arch::is_x86_feature_detected!("avx2")
    }

    /// For every group of 8 pixels with at least one `which[k] == id`, samples `texture` at
    /// `(us[k], vs[k])` with level of detail `lods[k]` and stores the result in `vals[k]` for
    /// the pixels with `which[k] == id` (the others keep their value). Lengths: equal and a
    /// multiple of 8. Any input value is safe (NaN and out-of-range coordinates are clamped).
    ///
    /// # Safety
    /// The CPU must support AVX2 and `texture` must pass [`usable`].
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn sample_masked(
        texture: &Texture,
        address: Address,
        which: &[u8],
        id: u8,
        us: &[f32],
        vs: &[f32],
        lods: &[f32],
        vals: &mut [f32],
    ) {
        let n = which.len();
        assert!(
            n.is_multiple_of(8)
                && us.len() == n
                && vs.len() == n
                && lods.len() == n
                && vals.len() == n
        );
        let top = _mm256_set1_epi32(texture.levels.len() as i32 - 1);
        let w0 = _mm256_set1_epi32(texture.levels[0].width as i32);
        let h0 = _mm256_set1_epi32(texture.levels[0].height as i32);
        let idv = _mm256_set1_epi32(id as i32);
        // The caller's contract (`usable`); checked because the gathers' safety relies on it.
        let table = &texture
            .simd_tables
            .as_ref()
            .expect("sample_masked needs a `usable` texture")
            .offset;
        // SAFETY: 32 readable entries; unaligned loads.
        let offsets: [__m256i; 4] = std::array::from_fn(|j| unsafe {
            _mm256_loadu_si256(table.as_ptr().add(8 * j).cast())
        });
        for g in (0..n).step_by(8) {
            // which[g..g + 8] as i32 lanes.
            let wb = load8_u8(&which[g..g + 8]);
            let mask = _mm256_cmpeq_epi32(_mm256_cvtepu8_epi32(wb), idv);
            if _mm256_movemask_ps(_mm256_castsi256_ps(mask)) == 0 {
                continue;
            }
            let u = address_coord(load8(&us[g..g + 8]), address);
            let v = address_coord(load8(&vs[g..g + 8]), address);
            let lod = load8(&lods[g..g + 8]);
            // Scalar: lod NaN or <= 0 reads level 0 only; else k = min(floor(lod), top) and
            // the blend with level k + 1 unless k == top. A zero blend weight reproduces
            // "level k only" exactly (a + 0 * (b - a) = a).
            let pos = _mm256_cmp_ps::<_CMP_GT_OQ>(lod, _mm256_setzero_ps());
            let lod_c = _mm256_min_ps(lod, _mm256_set1_ps(1.0e4));
            let k = _mm256_and_si256(
                _mm256_min_epi32(_mm256_cvttps_epi32(lod_c), top),
                _mm256_castps_si256(pos),
            );
            let below_top = _mm256_cmpgt_epi32(top, k);
            let f = _mm256_and_ps(
                _mm256_sub_ps(lod, _mm256_cvtepi32_ps(k)),
                _mm256_and_ps(pos, _mm256_castsi256_ps(below_top)),
            );
            let k1 = _mm256_min_epi32(_mm256_add_epi32(k, _mm256_set1_epi32(1)), top);
            // The levels as broadcasts if all the plane's lanes have the same k (the other
            // lanes are not stored, and any level keeps their reads in bounds), else per lane.
            let k_first = _mm256_cvtsi256_si32(k);
            let same = _mm256_or_si256(
                _mm256_cmpeq_epi32(k, _mm256_set1_epi32(k_first)),
                _mm256_xor_si256(mask, _mm256_set1_epi32(-1)),
            );
            let (la, lb) = if _mm256_movemask_ps(_mm256_castsi256_ps(same)) == 0xff {
                // k_first is a level index (0 ..= top).
                let k = k_first as usize;
                (
                    LevelLanes::broadcast(&texture.levels[k]),
                    LevelLanes::broadcast(&texture.levels[(k + 1).min(texture.levels.len() - 1)]),
                )
            } else {
                (
                    LevelLanes::per_lane(&offsets, w0, h0, k),
                    LevelLanes::per_lane(&offsets, w0, h0, k1),
                )
            };
            // SAFETY: AVX2 is enabled here; `la`, `lb` are levels of `texture`.
            let (a, b) = unsafe { (bilinear(texture, &la, u, v), bilinear(texture, &lb, u, v)) };
            let r = _mm256_add_ps(a, _mm256_mul_ps(f, _mm256_sub_ps(b, a)));
            let old = load8(&vals[g..g + 8]);
            let out = _mm256_blendv_ps(old, r, _mm256_castsi256_ps(mask));
            store8(&mut vals[g..g + 8], out);
        }
    }

    /// The 8 values of `s` (length 8).
    #[target_feature(enable = "avx2")]
    pub(crate) fn load8(s: &[f32]) -> __m256 {
        assert!(s.len() == 8);
        // SAFETY: 8 readable f32 (checked); unaligned load.
        unsafe { _mm256_loadu_ps(s.as_ptr()) }
    }

    /// Stores 8 values into `s` (length 8).
    #[target_feature(enable = "avx2")]
    pub(crate) fn store8(s: &mut [f32], x: __m256) {
        assert!(s.len() == 8);
        // SAFETY: 8 writable f32 (checked); unaligned store.
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), x) }
    }

    /// The 8 bytes of `s` (length 8) in the low half of a vector.
    #[target_feature(enable = "avx2")]
    fn load8_u8(s: &[u8]) -> __m128i {
        assert!(s.len() == 8);
        // SAFETY: 8 readable bytes (checked); unaligned load.
        unsafe { _mm_loadl_epi64(s.as_ptr().cast()) }
    }

    /// Scalar `address_coord`, lane-wise.
    #[target_feature(enable = "avx2")]
    fn address_coord(u: __m256, address: Address) -> __m256 {
        match address {
            Address::Clamp => u,
            Address::Mirror => {
                // max first: it maps NaN to -1e6 like the scalar `max`.
                let u = _mm256_min_ps(
                    _mm256_max_ps(u, _mm256_set1_ps(-1.0e6)),
                    _mm256_set1_ps(1.0e6),
                );
                let q = _mm256_mul_ps(_mm256_set1_ps(0.5), u);
                let t = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(q));
                let gt = _mm256_cmp_ps::<_CMP_GT_OQ>(t, q);
                let fl = _mm256_blendv_ps(t, _mm256_sub_ps(t, _mm256_set1_ps(1.0)), gt);
                let m = _mm256_sub_ps(u, _mm256_mul_ps(_mm256_set1_ps(2.0), fl));
                let over = _mm256_cmp_ps::<_CMP_GT_OQ>(m, _mm256_set1_ps(1.0));
                _mm256_blendv_ps(m, _mm256_sub_ps(_mm256_set1_ps(2.0), m), over)
            }
        }
    }

    /// Entry `k` (per lane, `< 32`) of a 32-entry table held as 4 registers: a permute of
    /// each, selected by bits 3 and 4 of `k` (instead of a gather, which AMD Zen 3 runs as
    /// ~40 micro-ops).
    #[target_feature(enable = "avx2")]
    fn look_up(t: &[__m256i; 4], k: __m256i) -> __m256i {
        let pick = |a: __m256i, b: __m256i, sign: __m256i| {
            _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(a),
                _mm256_castsi256_ps(b),
                _mm256_castsi256_ps(sign),
            ))
        };
        let bit3 = _mm256_slli_epi32::<28>(k);
        let lo = pick(
            _mm256_permutevar8x32_epi32(t[0], k),
            _mm256_permutevar8x32_epi32(t[1], k),
            bit3,
        );
        let hi = pick(
            _mm256_permutevar8x32_epi32(t[2], k),
            _mm256_permutevar8x32_epi32(t[3], k),
            bit3,
        );
        pick(lo, hi, _mm256_slli_epi32::<27>(k))
    }

    /// The constants of each lane's mip level, the values of the scalar `Level` fields.
    #[derive(Clone, Copy)]
    struct LevelLanes {
        offset: __m256i,
        width: __m256i,
        last_y: __m256i,
        width_f: __m256,
        height_f: __m256,
        last_xf: __m256,
        last_yf: __m256,
    }

    impl LevelLanes {
        /// Level `k` (per lane, a level index) of a texture whose level 0 is `w0 x h0`, with
        /// the level offsets `offsets`.
        #[target_feature(enable = "avx2")]
        fn per_lane(offsets: &[__m256i; 4], w0: __m256i, h0: __m256i, k: __m256i) -> Self {
            let one = _mm256_set1_epi32(1);
            let width = _mm256_max_epi32(_mm256_srlv_epi32(w0, k), one);
            let height = _mm256_max_epi32(_mm256_srlv_epi32(h0, k), one);
            let last_y = _mm256_sub_epi32(height, one);
            Self {
                offset: look_up(offsets, k),
                width,
                last_y,
                width_f: _mm256_cvtepi32_ps(width),
                height_f: _mm256_cvtepi32_ps(height),
                last_xf: _mm256_cvtepi32_ps(_mm256_sub_epi32(width, one)),
                last_yf: _mm256_cvtepi32_ps(last_y),
            }
        }

        /// One level in every lane (the common case: all pixels of a group on one level).
        #[target_feature(enable = "avx2")]
        fn broadcast(l: &Level) -> Self {
            // All below the data length, which fits an i32 (`LevelTables::new`).
            let i = |x: usize| _mm256_set1_epi32(x as i32);
            Self {
                offset: i(l.offset),
                width: i(l.width),
                last_y: i(l.last_y),
                width_f: _mm256_set1_ps(l.width_f),
                height_f: _mm256_set1_ps(l.height_f),
                last_xf: _mm256_set1_ps(l.last_xf),
                last_yf: _mm256_set1_ps(l.last_yf),
            }
        }
    }

    /// Scalar `bilinear`, lane-wise, on the levels `l` of `texture`.
    ///
    /// # Safety
    /// AVX2; `l` holds level constants of `texture`.
    #[target_feature(enable = "avx2")]
    unsafe fn bilinear(texture: &Texture, l: &LevelLanes, u: __m256, v: __m256) -> __m256 {
        let one = _mm256_set1_epi32(1);
        let half = _mm256_set1_ps(0.5);
        let zero = _mm256_setzero_ps();
        // max(x, 0) returns 0 for NaN x, like the scalar `max`.
        let x = _mm256_min_ps(
            _mm256_max_ps(_mm256_sub_ps(_mm256_mul_ps(u, l.width_f), half), zero),
            l.last_xf,
        );
        let y = _mm256_min_ps(
            _mm256_max_ps(_mm256_sub_ps(_mm256_mul_ps(v, l.height_f), half), zero),
            l.last_yf,
        );
        let x0 = _mm256_cvttps_epi32(x);
        let y0 = _mm256_cvttps_epi32(y);
        let fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0));
        let fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
        let y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one), l.last_y);
        let r0 = _mm256_add_epi32(l.offset, _mm256_mullo_epi32(y0, l.width));
        let r1 = _mm256_add_epi32(l.offset, _mm256_mullo_epi32(y1, l.width));
        // Each texel with its right neighbour as one 64-bit element: two 4-element gathers
        // per row instead of two 8-element ones (the AVX-512 sampler's pairs; the same
        // argument for the right edge). The index lanes go in the order 0, 1, 4, 5 | 2, 3, 6,
        // 7, so that `shuffle_ps` of the two gathers gives the left and the right texels in
        // pixel order.
        let d = texture.data.as_ptr().cast::<f64>();
        // SAFETY: every index i = offset + y * w + x has x < w, y < h of level k, so i and
        // i + 1 lie inside `data` (which ends with a padding texel).
        let pairs = |row: __m256i| unsafe {
            let i = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_add_epi32(row, x0));
            let p = _mm256_castpd_ps(_mm256_i32gather_pd::<4>(d, _mm256_castsi256_si128(i)));
            let q = _mm256_castpd_ps(_mm256_i32gather_pd::<4>(
                d,
                _mm256_extracti128_si256::<1>(i),
            ));
            (
                _mm256_shuffle_ps::<0b10_00_10_00>(p, q),
                _mm256_shuffle_ps::<0b11_01_11_01>(p, q),
            )
        };
        let (a0, a1) = pairs(r0);
        let (b0, b1) = pairs(r1);
        let a = _mm256_add_ps(a0, _mm256_mul_ps(fx, _mm256_sub_ps(a1, a0)));
        let b = _mm256_add_ps(b0, _mm256_mul_ps(fx, _mm256_sub_ps(b1, b0)));
        _mm256_add_ps(a, _mm256_mul_ps(fy, _mm256_sub_ps(b, a)))
    }
}

/// Trilinear sampling of 16 pixels at a time with AVX-512: the AVX2 sampler's arithmetic
/// lane for lane (same operations, same order, no fused multiply-add), hence the scalar
/// sampler's bits (tested). Differences that change no value: the per-level offsets come from
/// a register table (`vpermt2d`) instead of a gather, only the lanes of the plane are gathered
/// and stored (write masks), and a last group of 8 pixels runs with the upper half masked off.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512 {
    use std::arch::x86_64::*;

    use super::{Address, Texture};

    /// Whether this CPU has the AVX-512 subsets the kernels use (F, BW, VL; and AVX2).
    pub(crate) fn cpu_has() -> bool {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx2")
    }

    /// Whether [`sample_masked`] can run on this CPU for `texture`.
    pub(crate) fn usable(texture: &Texture) -> bool {
        texture.simd_tables.is_some() && cpu_has()
    }

    /// [`super::avx2::sample_masked`] (same contract and results), 16 pixels at a time.
    ///
    /// # Safety
    /// The CPU must pass [`cpu_has`] and `texture` must pass [`usable`].
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn sample_masked(
        texture: &Texture,
        address: Address,
        which: &[u8],
        id: u8,
        us: &[f32],
        vs: &[f32],
        lods: &[f32],
        vals: &mut [f32],
    ) {
        let n = which.len();
        assert!(
            n.is_multiple_of(8)
                && us.len() == n
                && vs.len() == n
                && lods.len() == n
                && vals.len() == n
        );
        // The caller's contract (`usable`); checked because the gathers' safety relies on it.
        let tables = texture
            .simd_tables
            .as_ref()
            .expect("sample_masked needs a `usable` texture");
        let levels = Tables::load(tables);
        let top = _mm512_set1_epi32(texture.levels.len() as i32 - 1);
        let idv = _mm_set1_epi8(id as i8);
        for g in (0..n).step_by(16) {
            let lanes: __mmask16 = if n - g >= 16 { 0xffff } else { 0x00ff };
            // SAFETY: the lanes of `lanes` are in bounds (g + 8 <= n, or g + 16 <= n); masked
            // lanes are not accessed. Unaligned, masked loads.
            let (wb, u, v, lod) = unsafe {
                (
                    _mm_maskz_loadu_epi8(lanes, which.as_ptr().add(g).cast()),
                    _mm512_maskz_loadu_ps(lanes, us.as_ptr().add(g)),
                    _mm512_maskz_loadu_ps(lanes, vs.as_ptr().add(g)),
                    _mm512_maskz_loadu_ps(lanes, lods.as_ptr().add(g)),
                )
            };
            let mask = _mm_mask_cmpeq_epi8_mask(lanes, wb, idv);
            if mask == 0 {
                continue;
            }
            let u = address_coord(u, address);
            let v = address_coord(v, address);
            let pos = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(lod, _mm512_setzero_ps());
            let lod_c = _mm512_min_ps(lod, _mm512_set1_ps(1.0e4));
            let k = _mm512_maskz_min_epi32(pos, _mm512_cvttps_epi32(lod_c), top);
            let below_top = _mm512_cmpgt_epi32_mask(top, k);
            let f = _mm512_maskz_sub_ps(pos & below_top, lod, _mm512_cvtepi32_ps(k));
            let k1 = _mm512_min_epi32(_mm512_add_epi32(k, _mm512_set1_epi32(1)), top);
            // SAFETY: AVX-512 is enabled here; every k, k1 is a level index.
            let (a, b) = unsafe {
                (
                    bilinear(texture, &levels, mask, k, u, v),
                    bilinear(texture, &levels, mask, k1, u, v),
                )
            };
            let r = _mm512_add_ps(a, _mm512_mul_ps(f, _mm512_sub_ps(b, a)));
            // SAFETY: the lanes of `mask` are within `lanes`, in bounds; masked store.
            unsafe { _mm512_mask_storeu_ps(vals.as_mut_ptr().add(g), mask, r) };
        }
    }

    /// [`super::LevelTables`] in registers: each table as its two 16-lane halves.
    struct Tables {
        offset: [__m512i; 2],
        width: [__m512i; 2],
        width_f: [__m512; 2],
        height_f: [__m512; 2],
        last_xf: [__m512; 2],
        last_y: [__m512i; 2],
        last_yf: [__m512; 2],
    }

    impl Tables {
        #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
        fn load(t: &super::LevelTables) -> Self {
            // SAFETY: each table has 32 readable entries; unaligned loads.
            let i = |a: &[i32; 32]| unsafe {
                [
                    _mm512_loadu_si512(a.as_ptr().cast()),
                    _mm512_loadu_si512(a.as_ptr().add(16).cast()),
                ]
            };
            // SAFETY: as above.
            let f = |a: &[f32; 32]| unsafe {
                [
                    _mm512_loadu_ps(a.as_ptr()),
                    _mm512_loadu_ps(a.as_ptr().add(16)),
                ]
            };
            Self {
                offset: i(&t.offset),
                width: i(&t.width),
                width_f: f(&t.width_f),
                height_f: f(&t.height_f),
                last_xf: f(&t.last_xf),
                last_y: i(&t.last_y),
                last_yf: f(&t.last_yf),
            }
        }
    }

    /// Entry `k` (per lane, `< 32`) of a 32-entry table.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    fn look_up_i(t: &[__m512i; 2], k: __m512i) -> __m512i {
        _mm512_permutex2var_epi32(t[0], k, t[1])
    }

    /// Entry `k` (per lane, `< 32`) of a 32-entry table.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    fn look_up_f(t: &[__m512; 2], k: __m512i) -> __m512 {
        _mm512_permutex2var_ps(t[0], k, t[1])
    }

    /// Scalar `address_coord`, lane-wise (as the AVX2 one).
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    fn address_coord(u: __m512, address: Address) -> __m512 {
        match address {
            Address::Clamp => u,
            Address::Mirror => {
                // max first: it maps NaN to -1e6 like the scalar `max`.
                let u = _mm512_min_ps(
                    _mm512_max_ps(u, _mm512_set1_ps(-1.0e6)),
                    _mm512_set1_ps(1.0e6),
                );
                let q = _mm512_mul_ps(_mm512_set1_ps(0.5), u);
                let t = _mm512_cvtepi32_ps(_mm512_cvttps_epi32(q));
                let gt = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, q);
                let fl = _mm512_mask_sub_ps(t, gt, t, _mm512_set1_ps(1.0));
                let m = _mm512_sub_ps(u, _mm512_mul_ps(_mm512_set1_ps(2.0), fl));
                let over = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(m, _mm512_set1_ps(1.0));
                _mm512_mask_sub_ps(m, over, _mm512_set1_ps(2.0), m)
            }
        }
    }

    /// Scalar `bilinear` on level `k` (per lane) of `texture`, for the lanes of `mask` (the
    /// others read 0). The level's sizes come from `levels` (the same values as the scalar
    /// `Level` fields, so the same arithmetic).
    ///
    /// # Safety
    /// AVX-512 (F, BW, VL); `levels` holds `texture`'s tables and every `k` of `mask` is a
    /// level index.
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    unsafe fn bilinear(
        texture: &Texture,
        levels: &Tables,
        mask: __mmask16,
        k: __m512i,
        u: __m512,
        v: __m512,
    ) -> __m512 {
        let one = _mm512_set1_epi32(1);
        let w = look_up_i(&levels.width, k);
        let last_y = look_up_i(&levels.last_y, k);
        let half = _mm512_set1_ps(0.5);
        let zero = _mm512_setzero_ps();
        // max(x, 0) returns 0 for NaN x, like the scalar `max`.
        let x = _mm512_min_ps(
            _mm512_max_ps(
                _mm512_sub_ps(_mm512_mul_ps(u, look_up_f(&levels.width_f, k)), half),
                zero,
            ),
            look_up_f(&levels.last_xf, k),
        );
        let y = _mm512_min_ps(
            _mm512_max_ps(
                _mm512_sub_ps(_mm512_mul_ps(v, look_up_f(&levels.height_f, k)), half),
                zero,
            ),
            look_up_f(&levels.last_yf, k),
        );
        let x0 = _mm512_cvttps_epi32(x);
        let y0 = _mm512_cvttps_epi32(y);
        let fx = _mm512_sub_ps(x, _mm512_cvtepi32_ps(x0));
        let fy = _mm512_sub_ps(y, _mm512_cvtepi32_ps(y0));
        let y1 = _mm512_min_epi32(_mm512_add_epi32(y0, one), last_y);
        let off = look_up_i(&levels.offset, k);
        let r0 = _mm512_add_epi32(off, _mm512_mullo_epi32(y0, w));
        let r1 = _mm512_add_epi32(off, _mm512_mullo_epi32(y1, w));
        // Each texel with its right neighbour, as one 64-bit gather per 8 lanes (half the
        // loads of four 32-bit gathers). At the right edge (x0 = last_x) the scalar code reads
        // x1 = x0 and this reads the next texel instead, which changes no bit: there x = x0
        // exactly, so fx = 0, and a0 + 0 * (a1 - a0) is a0 + (+-0), the bits of the scalar
        // a0 + 0 * 0 for every finite texel value (texels lie in [0, 1]; for a0 = -0 both give
        // +0).
        let d = texture.data.as_ptr();
        let lo = mask as __mmask8;
        let hi = (mask >> 8) as __mmask8;
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_add_epi32(even, one);
        // SAFETY: for the lanes of `mask`, every index i = offset + y * w + x has x < w, y < h
        // of level k, so i and i + 1 lie inside `data` (which ends with a padding texel); the
        // other lanes are not read.
        let pairs = |row: __m512i| unsafe {
            let i = _mm512_add_epi32(row, x0);
            let p_lo = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64::<4>(
                _mm512_setzero_si512(),
                lo,
                _mm512_castsi512_si256(i),
                d.cast(),
            ));
            let p_hi = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64::<4>(
                _mm512_setzero_si512(),
                hi,
                _mm512_extracti64x4_epi64::<1>(i),
                d.cast(),
            ));
            let left = _mm512_permutex2var_ps(p_lo, even, p_hi);
            let right = _mm512_permutex2var_ps(p_lo, odd, p_hi);
            (left, right)
        };
        let (a0, a1) = pairs(r0);
        let (b0, b1) = pairs(r1);
        let a = _mm512_add_ps(a0, _mm512_mul_ps(fx, _mm512_sub_ps(a1, a0)));
        let b = _mm512_add_ps(b0, _mm512_mul_ps(fx, _mm512_sub_ps(b1, b0)));
        _mm512_add_ps(a, _mm512_mul_ps(fy, _mm512_sub_ps(b, a)))
    }
}

/// `log2(x)` for finite `x > 0`, absolute error below 1e-4 (exponent bits plus a polynomial
/// for the mantissa); used for the level of detail only.
#[inline]
pub(crate) fn fast_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // mantissa in [1, 2)
    let t = m - 1.0;
    let c = LOG2_POLY;
    let p = t * (c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * c[4]))));
    e as f32 + p
}

/// Least-squares fit of `log2(1 + t)` on `[0, 1)` by `t * (c0 + t (c1 + ...))`; max error 3e-5.
pub(crate) const LOG2_POLY: [f32; 5] = [
    1.441_825_5,
    -0.708_678_9,
    0.415_411_2,
    -0.194_408_3,
    0.045_878_95,
];

/// `floor(x)` for `x >= 0` (truncation; NaN reads 0, huge values saturate).
#[inline(always)]
fn floor_small(x: f32) -> usize {
    x as u32 as usize
}

/// Folds a coordinate into `[0, 1]` by mirrored repeat (a triangle wave of period 2).
/// Bilinear filtering with clamp-to-edge on the folded coordinate equals bilinear filtering
/// with mirrored-repeat texel addressing: both read the edge texel twice across a fold.
#[inline(always)]
fn mirror_fold(u: f32) -> f32 {
    // |u| <= 1e6 here, so the i32 conversion is exact after truncation.
    let q = 0.5 * u;
    let t = q as i32 as f32;
    let fl = if t > q { t - 1.0 } else { t };
    let m = u - 2.0 * fl; // in [0, 2)
    if m > 1.0 { 2.0 - m } else { m }
}

/// Clamp addressing needs nothing here (each level clamps to its edge texels); mirror
/// addressing folds into `[0, 1]`. NaN is left to the level clamp, which maps it to texel 0.
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min on purpose: they drop NaN, clamp would keep it
fn address_coord(u: f32, address: Address) -> f32 {
    match address {
        Address::Clamp => u,
        Address::Mirror => mirror_fold(u.max(-1.0e6).min(1.0e6)),
    }
}

/// Bilinear sample of one level with clamp-to-edge: the continuous texel-centre coordinate is
/// clamped to `[0, w - 1]` first (reading the edge texel beyond it, exactly as clamped texel
/// indices would), so every index is in range and no NaN gets through (`max`/`min` drop NaN).
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min on purpose: they drop NaN, clamp would keep it
fn bilinear(l: &Level, data: &[f32], u: f32, v: f32) -> f32 {
    let x = (u * l.width_f - 0.5).max(0.0).min(l.last_xf);
    let y = (v * l.height_f - 0.5).max(0.0).min(l.last_yf);
    let x0 = floor_small(x);
    let y0 = floor_small(y);
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    let x1 = (x0 + 1).min(l.last_x);
    let y1 = (y0 + 1).min(l.last_y);
    let r0 = l.offset + y0 * l.width;
    let r1 = l.offset + y1 * l.width;
    let d = data;
    let (a0, a1, b0, b1) = (d[r0 + x0], d[r0 + x1], d[r1 + x0], d[r1 + x1]);
    let a = a0 + fx * (a1 - a0);
    let b = b0 + fx * (b1 - b0);
    a + fy * (b - a)
}

/// Area weights for reducing `n` samples to `m`: for each output index, `(first input, weights)`.
fn box_weights(n: usize, m: usize) -> Vec<(usize, Vec<f32>)> {
    let r = n as f64 / m as f64;
    (0..m)
        .map(|j| {
            let a = j as f64 * r;
            let b = (j + 1) as f64 * r;
            let first = a.floor() as usize;
            let last = ((b.ceil() as usize).min(n)).max(first + 1);
            let w = (first..last)
                .map(|i| {
                    let lo = a.max(i as f64);
                    let hi = b.min(i as f64 + 1.0);
                    ((hi - lo).max(0.0) / r) as f32
                })
                .collect();
            (first, w)
        })
        .collect()
}

/// The next pyramid level (`w2 x h2`) of the `w x h` texels `src`: exact area-weighted box
/// reduction.
fn reduce(w: usize, h: usize, src: &[f32], w2: usize, h2: usize) -> Vec<f32> {
    let wx = box_weights(w, w2);
    let wy = box_weights(h, h2);
    // Rows first (width w -> w2), then columns.
    let mut tmp = vec![0.0f32; w2 * h];
    for y in 0..h {
        let src = &src[y * w..(y + 1) * w];
        for (x, (first, w)) in wx.iter().enumerate() {
            tmp[y * w2 + x] = w.iter().enumerate().map(|(k, c)| c * src[first + k]).sum();
        }
    }
    let mut data = vec![0.0f32; w2 * h2];
    for (y, (first, w)) in wy.iter().enumerate() {
        for (k, c) in w.iter().enumerate() {
            let src = &tmp[(first + k) * w2..(first + k + 1) * w2];
            let dst = &mut data[y * w2..(y + 1) * w2];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += c * s;
            }
        }
    }
    // Area weights sum to one, so values stay in [0, 1] up to rounding; clamp the rounding.
    for d in &mut data {
        *d = d.clamp(0.0, 1.0);
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn mean(d: &[f32]) -> f64 {
        d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64
    }

    #[test]
    fn pyramid_sizes_of_a_600_texture() {
        let t = Texture::constant(600, 600, 0.25).unwrap();
        let sizes: Vec<usize> = (0..t.level_count())
            .map(|k| t.level(k).unwrap().0)
            .collect();
        assert_eq!(sizes, vec![600, 300, 150, 75, 37, 18, 9, 4, 2, 1]);
        for k in 0..t.level_count() {
            assert!(
                t.level(k)
                    .unwrap()
                    .2
                    .iter()
                    .all(|&v| (v - 0.25).abs() < 1e-6)
            );
        }
    }

    #[test]
    fn box_reduction_preserves_the_mean_for_odd_and_rectangular_sizes() {
        let (w, h) = (75, 13);
        let px: Vec<f32> = (0..w * h)
            .map(|i| ((i * 37) % 101) as f32 / 100.0)
            .collect();
        let m0 = mean(&px);
        let t = Texture::from_pixels(w, h, px).unwrap();
        for k in 1..t.level_count() {
            let (lw, lh, d) = t.level(k).unwrap();
            assert_eq!(d.len(), lw * lh);
            assert!((mean(d) - m0).abs() < 1e-5, "level {k}");
        }
        assert_eq!(t.level(t.level_count() - 1).unwrap().0, 1);
    }

    #[test]
    fn one_texel_checker_averages_to_half_from_level_one() {
        let t = Texture::checkerboard(600, 600, 1).unwrap();
        let (_, _, d) = t.level(1).unwrap();
        assert!(d.iter().all(|&v| (v - 0.5).abs() < 1e-6));
    }

    #[test]
    fn bilinear_hits_texel_centres_and_addresses_edges() {
        let t = Texture::from_pixels(2, 1, vec![0.0, 1.0]).unwrap();
        let s = |u: f32, a| t.sample_level(0, u, 0.5, a);
        assert_eq!(s(0.25, Address::Clamp), 0.0);
        assert_eq!(s(0.75, Address::Clamp), 1.0);
        assert!((s(0.5, Address::Clamp) - 0.5).abs() < 1e-6);
        assert_eq!(s(-3.0, Address::Clamp), 0.0);
        assert_eq!(s(7.0, Address::Clamp), 1.0);
        // Mirror: [1, 2] is the texture reversed, [2, 3] straight again.
        assert_eq!(s(1.25, Address::Mirror), 1.0);
        assert_eq!(s(1.75, Address::Mirror), 0.0);
        assert_eq!(s(2.25, Address::Mirror), 0.0);
        assert_eq!(s(-0.25, Address::Mirror), 0.0);
    }

    #[test]
    fn bad_texels_are_typed_errors() {
        assert!(matches!(
            Texture::from_pixels(2, 2, vec![0.0; 3]),
            Err(TextureError::LengthMismatch { len: 3, .. })
        ));
        assert!(matches!(
            Texture::from_pixels(2, 1, vec![0.0, f32::NAN]),
            Err(TextureError::TexelOutOfRange { index: 1, .. })
        ));
        assert!(matches!(
            Texture::from_pixels(2, 1, vec![1.5, 0.0]),
            Err(TextureError::TexelOutOfRange { index: 0, .. })
        ));
        assert!(matches!(
            Texture::from_pixels(0, 1, vec![]),
            Err(TextureError::ZeroSize { .. })
        ));
        assert!(Texture::checkerboard(4, 4, 0).is_err());
    }

    #[test]
    fn trilinear_blends_levels_by_log2_footprint() {
        let t = Texture::checkerboard(64, 64, 1).unwrap();
        let (u, v) = (0.5 / 64.0, 0.5 / 64.0); // centre of texel (0, 0), black
        assert_eq!(t.sample(u, v, 1.0, Address::Clamp), 0.0);
        assert_eq!(t.sample(u, v, 0.3, Address::Clamp), 0.0);
        // Footprint sqrt(2): half way between level 0 (0) and level 1 (0.5).
        let s = t.sample(u, v, 2f32.sqrt(), Address::Clamp);
        assert!((s - 0.25).abs() < 1e-3, "{s}");
        assert!((t.sample(u, v, 1e9, Address::Clamp) - 0.5).abs() < 1e-6);
        assert_eq!(t.sample(u, v, f32::NAN, Address::Clamp), 0.0);
    }

    /// The AVX2 and AVX-512 samplers against the scalar one, bit for bit, on hostile input:
    /// NaN, infinite and huge coordinates and levels of detail, both address modes, `-0.0`
    /// texels, odd sizes, a 1 x 1 texture and one with 18 levels (the upper halves of the
    /// offset tables), levels of detail mixed within a group of 8 pixels or shared by it,
    /// 120 pixels (a last group of 8 for AVX-512), and pixels of other planes left untouched.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn simd_samplers_give_the_scalar_bits() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 33) as f32 / (1u64 << 31) as f32
        };
        let special = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            1.0,
            2.0,
            0.5,
            1e7,
            -1e7,
        ];
        let n = 120;
        let coord = |next: &mut dyn FnMut() -> f32, i: usize| {
            if i.is_multiple_of(7) {
                special[(i / 7) % special.len()]
            } else {
                10.0 * next() - 5.0
            }
        };
        let us: Vec<f32> = (0..n).map(|i| coord(&mut next, i)).collect();
        let vs: Vec<f32> = (0..n).map(|i| coord(&mut next, i + 3)).collect();
        let lods: Vec<f32> = (0..n)
            .map(|i| match i % 5 {
                0 => special[(i / 5) % special.len()],
                1 => (24.0 * next() - 2.0).floor(),
                _ => 24.0 * next() - 2.0,
            })
            .collect();
        // And one level per group of 8 pixels (the AVX2 sampler's broadcast levels), with a
        // lane of another level in every third group.
        let lods_grouped: Vec<f32> = (0..n)
            .map(|i| match (i / 8 % 3, i % 8) {
                (0, 5) => 24.0 * next() - 2.0,
                _ => ((i / 8) % 22) as f32 - 2.0 + next(),
            })
            .collect();
        let which: Vec<u8> = (0..n).map(|i| [0, 1, 0, 255][i % 4]).collect();
        // Values in [0, 1] with some -0.0 (valid texels, the one signed case of the edge reads).
        let texels = |w: usize, h: usize| -> Vec<f32> {
            (0..w * h)
                .map(|i| match (i * 7919) % 1000 {
                    0 => -0.0,
                    j => j as f32 / 999.0,
                })
                .collect()
        };
        let textures = [
            Texture::from_pixels(35, 21, texels(35, 21)).unwrap(),
            Texture::from_pixels(600, 600, texels(600, 600)).unwrap(),
            Texture::constant(1, 1, 0.3).unwrap(),
            Texture::from_pixels(1 << 17, 1, texels(1 << 17, 1)).unwrap(),
        ];
        assert_eq!(textures[3].level_count(), 18);
        let sentinel = -7.0f32;
        for (t, lods) in textures
            .iter()
            .flat_map(|t| [(t, &lods), (t, &lods_grouped)])
        {
            for address in [Address::Clamp, Address::Mirror] {
                let expected: Vec<f32> = (0..n)
                    .map(|k| {
                        if which[k] == 0 {
                            t.sample_lod(us[k], vs[k], lods[k], address)
                        } else {
                            sentinel
                        }
                    })
                    .collect();
                let mut runs = 0;
                if avx2::usable(t) {
                    let mut vals = vec![sentinel; n];
                    // SAFETY: `usable` checked the CPU and the texture.
                    unsafe {
                        avx2::sample_masked(t, address, &which, 0, &us, &vs, lods, &mut vals)
                    };
                    assert!(
                        vals.iter()
                            .zip(&expected)
                            .all(|(a, b)| a.to_bits() == b.to_bits())
                    );
                    runs += 1;
                }
                if avx512::usable(t) {
                    let mut vals = vec![sentinel; n];
                    // SAFETY: `usable` checked the CPU and the texture.
                    unsafe {
                        avx512::sample_masked(t, address, &which, 0, &us, &vs, lods, &mut vals)
                    };
                    assert!(
                        vals.iter()
                            .zip(&expected)
                            .all(|(a, b)| a.to_bits() == b.to_bits())
                    );
                    runs += 1;
                }
                let cpu = usize::from(std::arch::is_x86_feature_detected!("avx2"))
                    + usize::from(avx512::cpu_has());
                assert_eq!(runs, cpu);
            }
        }
    }

    proptest! {
        #[test]
        fn fast_log2_is_accurate(x in 1e-6f32..1e6) {
            prop_assert!((fast_log2(x) - x.log2()).abs() < 1e-4);
        }

        #[test]
        fn samples_stay_in_range(u in -5.0f32..5.0, v in -5.0f32..5.0, f in 0.0f32..1e4, mirror in any::<bool>()) {
            let px: Vec<f32> = (0..35 * 21).map(|i| ((i * 7919) % 1000) as f32 / 999.0).collect();
            let t = Texture::from_pixels(35, 21, px).unwrap();
            let a = if mirror { Address::Mirror } else { Address::Clamp };
            let s = t.sample(u, v, f, a);
            prop_assert!((0.0..=1.0).contains(&s));
        }
    }
}
