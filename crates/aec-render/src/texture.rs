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
pub(crate) struct Level {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) offset: usize,
    /// `width` and `height` as `f32`, the last column/row index as `f32` and `usize`,
    /// precomputed for the sampling hot path.
    pub(crate) width_f: f32,
    pub(crate) height_f: f32,
    pub(crate) last_xf: f32,
    pub(crate) last_yf: f32,
    pub(crate) last_x: usize,
    pub(crate) last_y: usize,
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
pub(crate) struct LevelTables {
    /// Offset of the level's texels in the texture's buffer.
    pub(crate) offset: [i32; 32],
    /// Width, as `i32` and `f32`.
    pub(crate) width: [i32; 32],
    pub(crate) width_f: [f32; 32],
    /// Height as `f32`.
    pub(crate) height_f: [f32; 32],
    /// Last column as `f32`, last row as `i32` and `f32`.
    pub(crate) last_xf: [f32; 32],
    pub(crate) last_y: [i32; 32],
    pub(crate) last_yf: [f32; 32],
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

    /// The pyramid's levels, level 0 first (for the SIMD samplers in `raster`).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // x86-64 samplers only
    pub(crate) fn mip_levels(&self) -> &[Level] {
        &self.levels
    }

    /// All levels' texels back to back, level 0 first, and one padding texel (0) at the end
    /// (the SIMD samplers read every texel together with its right neighbour).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))] // x86-64 samplers only
    pub(crate) fn texels_padded(&self) -> &[f32] {
        &self.data
    }

    /// The per-level tables of the SIMD samplers; `None` if the texture is too large for
    /// 32-bit indices (then only the scalar sampler can read it).
    pub(crate) fn simd_tables(&self) -> Option<&LevelTables> {
        self.simd_tables.as_ref()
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
