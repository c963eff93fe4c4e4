//! Procedural textures: seeded, deterministic dead-leaves images with natural-image statistics.
//!
//! A dead-leaves image (Matheron; Lee, Mumford and Huang 2001) is a stack of opaque shapes
//! ("leaves") of random position, size and gray level, seen from above: each pixel shows the
//! topmost leaf covering it. With leaf sizes drawn from a power law `p(r) ~ r^-3` between a
//! small and a large size the image is approximately scale invariant, so its amplitude
//! spectrum falls roughly as `1/f`, like natural images (the crate's tests measure the slope).
//!
//! The "man-made" variant ([`DeadLeavesParams::man_made`], the default) uses rectangles, most
//! of them axis-aligned, with random aspect ratios: like the urban McGill images the paper
//! trains on (section 2.2), it has more horizontal and vertical edges than oblique ones, which
//! shows in the orientation histogram of the learned receptive fields. The "natural" variant
//! ([`DeadLeavesParams::natural`]) uses disks (isotropic).
//!
//! Generation paints front to back: each new leaf only fills pixels no earlier (higher) leaf
//! covers, and stops when every pixel is covered (exact dead leaves), or after `max_leaves`
//! leaves, in which case the few uncovered pixels take the mean gray level.

use std::f64::consts::PI;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::DeadLeavesParamsError;
use crate::texture::Texture;

/// Shape of the leaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LeafShape {
    /// Disks of radius `r` (isotropic, "natural").
    Disk,
    /// Rectangles of area `4 r^2` with aspect ratio log-uniform in
    /// `[1 / max_aspect, max_aspect]`; a fraction `axis_aligned` of them is axis-aligned, the
    /// rest is rotated by a uniform angle ("man-made").
    Rectangle,
}

/// Parameters of the dead-leaves generator (unchecked; see [`DeadLeavesParams::check`]).
///
/// Sizes are in texels: a leaf's size `r` is a disk's radius or a rectangle's half side (for
/// aspect ratio 1), drawn from `p(r) ~ r^-exponent` on `[min_size, max_size]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeadLeavesParams {
    /// Texture side (square), texels. Default 600 (the paper's stimulus resolution).
    pub size: usize,
    /// Leaf shape. Default [`LeafShape::Rectangle`].
    pub shape: LeafShape,
    /// Smallest leaf size (texels). Default 1.5.
    pub min_size: f64,
    /// Largest leaf size (texels). Default 150 (a quarter of the default texture).
    pub max_size: f64,
    /// Power-law exponent of the size density. Default 3 (scale invariance).
    pub exponent: f64,
    /// Fraction of axis-aligned rectangles (ignored for disks). Default 0.9.
    pub axis_aligned: f64,
    /// Largest rectangle aspect ratio (>= 1; ignored for disks). Default 4.
    pub max_aspect: f64,
    /// Gray levels are uniform in `[gray_lo, gray_hi]`. Default `[0, 1]`.
    pub gray_lo: f32,
    /// Upper gray level.
    pub gray_hi: f32,
    /// Leaf budget. Default 3,000,000 (the default texture is covered long before).
    pub max_leaves: usize,
    /// Seed of the ChaCha8 stream. Default 0.
    pub seed: u64,
}

impl Default for DeadLeavesParams {
    fn default() -> Self {
        Self::man_made()
    }
}

impl DeadLeavesParams {
    /// The default: the man-made variant ([`DeadLeavesParams::man_made`]).
    pub fn new() -> Self {
        Self::man_made()
    }

    /// Mostly axis-aligned rectangles (90 %), aspect ratios up to 4, 600 x 600.
    pub fn man_made() -> Self {
        Self {
            size: 600,
            shape: LeafShape::Rectangle,
            min_size: 1.5,
            max_size: 150.0,
            exponent: 3.0,
            axis_aligned: 0.9,
            max_aspect: 4.0,
            gray_lo: 0.0,
            gray_hi: 1.0,
            max_leaves: 3_000_000,
            seed: 0,
        }
    }

    /// Disks, 600 x 600 (isotropic).
    pub fn natural() -> Self {
        Self {
            shape: LeafShape::Disk,
            ..Self::man_made()
        }
    }

    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Sets the texture side.
    pub fn size(mut self, size: usize) -> Self {
        self.size = size;
        self
    }

    /// Sets the leaf size range (texels).
    pub fn leaf_sizes(mut self, min: f64, max: f64) -> Self {
        self.min_size = min;
        self.max_size = max;
        self
    }

    /// Sets the size-density exponent.
    pub fn exponent(mut self, exponent: f64) -> Self {
        self.exponent = exponent;
        self
    }

    /// Sets the fraction of axis-aligned rectangles.
    pub fn axis_aligned(mut self, fraction: f64) -> Self {
        self.axis_aligned = fraction;
        self
    }

    /// Sets the largest aspect ratio.
    pub fn max_aspect(mut self, max_aspect: f64) -> Self {
        self.max_aspect = max_aspect;
        self
    }

    /// Sets the gray-level range.
    pub fn gray_range(mut self, lo: f32, hi: f32) -> Self {
        self.gray_lo = lo;
        self.gray_hi = hi;
        self
    }

    /// Sets the leaf budget.
    pub fn max_leaves(mut self, max_leaves: usize) -> Self {
        self.max_leaves = max_leaves;
        self
    }

    /// Checks the parameters into a generator.
    ///
    /// # Errors
    /// A [`DeadLeavesParamsError`] naming the first bad value.
    pub fn check(&self) -> Result<DeadLeaves, DeadLeavesParamsError> {
        if self.size == 0 {
            return Err(DeadLeavesParamsError::Size { size: self.size });
        }
        let (min, max) = (self.min_size, self.max_size);
        if !(min.is_finite() && max.is_finite() && min > 0.0 && min <= max) {
            return Err(DeadLeavesParamsError::LeafSizes { min, max });
        }
        if !(self.exponent.is_finite() && self.exponent > 1.0) {
            return Err(DeadLeavesParamsError::Exponent {
                exponent: self.exponent,
            });
        }
        if !(0.0..=1.0).contains(&self.axis_aligned) {
            return Err(DeadLeavesParamsError::Fraction {
                what: "axis_aligned",
                value: self.axis_aligned,
            });
        }
        if !(self.max_aspect.is_finite() && self.max_aspect >= 1.0) {
            return Err(DeadLeavesParamsError::Aspect {
                value: self.max_aspect,
            });
        }
        let (lo, hi) = (self.gray_lo, self.gray_hi);
        if !(0.0 <= lo && lo <= hi && hi <= 1.0) {
            return Err(DeadLeavesParamsError::GrayRange { lo, hi });
        }
        if self.max_leaves == 0 {
            return Err(DeadLeavesParamsError::MaxLeaves {
                value: self.max_leaves,
            });
        }
        Ok(DeadLeaves {
            params: self.clone(),
        })
    }

    /// Checks and generates in one step.
    ///
    /// # Errors
    /// As [`DeadLeavesParams::check`].
    pub fn generate(&self) -> Result<Texture, DeadLeavesParamsError> {
        Ok(self.check()?.generate())
    }
}

/// A checked dead-leaves generator.
#[derive(Debug, Clone, PartialEq)]
pub struct DeadLeaves {
    params: DeadLeavesParams,
}

impl DeadLeaves {
    /// The checked parameters.
    pub fn params(&self) -> &DeadLeavesParams {
        &self.params
    }

    /// The texture of the configured seed (deterministic: same parameters, same texels).
    pub fn generate(&self) -> Texture {
        self.generate_seeded(self.params.seed)
    }

    /// The texture of another seed (everything else as configured).
    pub fn generate_seeded(&self, seed: u64) -> Texture {
        let p = &self.params;
        let n = p.size;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut img = vec![0.0f32; n * n];
        let mut covered = vec![false; n * n];
        let mut remaining = n * n;
        // Inverse CDF of p(r) ~ r^-a on [min, max]: r = (A + U (B - A))^(1 / (1 - a)).
        let e = 1.0 - p.exponent;
        let (lo_pow, hi_pow) = (p.min_size.powf(e), p.max_size.powf(e));
        let log_aspect = p.max_aspect.ln();
        let nf = n as f64;
        for _ in 0..p.max_leaves {
            if remaining == 0 {
                break;
            }
            let u: f64 = rng.random();
            let r = (lo_pow + u * (hi_pow - lo_pow)).powf(1.0 / e);
            let cx = rng.random::<f64>() * nf;
            let cy = rng.random::<f64>() * nf;
            let gray = p.gray_lo + rng.random::<f32>() * (p.gray_hi - p.gray_lo);
            let mut paint = |x: usize, y: usize| {
                let i = y * n + x;
                if !covered[i] {
                    covered[i] = true;
                    img[i] = gray;
                    remaining -= 1;
                }
            };
            match p.shape {
                LeafShape::Disk => {
                    let (x0, x1) = span(cx - r, cx + r, n);
                    let (y0, y1) = span(cy - r, cy + r, n);
                    for y in y0..y1 {
                        let dy = y as f64 + 0.5 - cy;
                        for x in x0..x1 {
                            let dx = x as f64 + 0.5 - cx;
                            if dx * dx + dy * dy <= r * r {
                                paint(x, y);
                            }
                        }
                    }
                }
                LeafShape::Rectangle => {
                    let s = (rng.random::<f64>() * 2.0 - 1.0) * log_aspect * 0.5;
                    let (hw, hh) = (r * s.exp(), r * (-s).exp());
                    let aligned = rng.random::<f64>() < p.axis_aligned;
                    let angle = rng.random::<f64>() * PI;
                    if aligned {
                        let (x0, x1) = span(cx - hw, cx + hw, n);
                        let (y0, y1) = span(cy - hh, cy + hh, n);
                        for y in y0..y1 {
                            for x in x0..x1 {
                                paint(x, y);
                            }
                        }
                    } else {
                        let (sa, ca) = angle.sin_cos();
                        let ex = hw * ca.abs() + hh * sa.abs();
                        let ey = hw * sa.abs() + hh * ca.abs();
                        let (x0, x1) = span(cx - ex, cx + ex, n);
                        let (y0, y1) = span(cy - ey, cy + ey, n);
                        for y in y0..y1 {
                            let dy = y as f64 + 0.5 - cy;
                            for x in x0..x1 {
                                let dx = x as f64 + 0.5 - cx;
                                let a = dx * ca + dy * sa;
                                let b = -dx * sa + dy * ca;
                                if a.abs() <= hw && b.abs() <= hh {
                                    paint(x, y);
                                }
                            }
                        }
                    }
                }
            }
        }
        if remaining > 0 {
            let mean = 0.5 * (p.gray_lo + p.gray_hi);
            for (v, c) in img.iter_mut().zip(&covered) {
                if !c {
                    *v = mean;
                }
            }
        }
        // Every texel is a gray level in [gray_lo, gray_hi] within [0, 1] (checked), so
        // building the texture cannot fail.
        Texture::from_pixels(n, n, img).expect("dead-leaves texels lie in [0, 1]")
    }

    /// `count` textures with the seeds `seed, seed + 1, ...` (wrapping), in that order.
    pub fn generate_many(&self, count: usize) -> Vec<Texture> {
        (0..count as u64)
            .map(|i| self.generate_seeded(self.params.seed.wrapping_add(i)))
            .collect()
    }
}

/// Pixel index range whose centres can lie in `[lo, hi]`, clipped to `[0, n)`.
fn span(lo: f64, hi: f64, n: usize) -> (usize, usize) {
    let a = (lo - 0.5).ceil().max(0.0);
    let b = ((hi - 0.5).floor() + 1.0).min(n as f64);
    if b <= a {
        (0, 0)
    } else {
        (a as usize, b as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_texture_other_seed_other_texture() {
        let g = DeadLeavesParams::man_made().size(128).check().unwrap();
        let a = g.generate_seeded(7);
        let b = g.generate_seeded(7);
        let c = g.generate_seeded(8);
        assert_eq!(a.pixels(), b.pixels());
        assert_ne!(a.pixels(), c.pixels());
        let many = g.generate_many(3);
        assert_eq!(many[0].pixels(), g.generate_seeded(0).pixels());
        assert_eq!(many[2].pixels(), g.generate_seeded(2).pixels());
    }

    #[test]
    fn the_default_texture_is_fully_covered_and_uses_the_gray_range() {
        let t = DeadLeavesParams::new().seed(3).generate().unwrap();
        assert_eq!((t.width(), t.height()), (600, 600));
        let (mut lo, mut hi) = (1.0f32, 0.0f32);
        for &v in t.pixels() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        assert!(lo < 0.05 && hi > 0.95, "{lo} {hi}");
        // A budget of one leaf leaves most pixels to the mean gray.
        let t = DeadLeavesParams::natural()
            .size(64)
            .leaf_sizes(1.0, 2.0)
            .max_leaves(1)
            .gray_range(0.2, 0.4)
            .generate()
            .unwrap();
        let at_mean = t
            .pixels()
            .iter()
            .filter(|&&v| (v - 0.3).abs() < 1e-6)
            .count();
        assert!(at_mean > 64 * 64 - 20);
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        let p = DeadLeavesParams::new;
        assert!(matches!(
            p().size(0).check(),
            Err(DeadLeavesParamsError::Size { .. })
        ));
        assert!(matches!(
            p().leaf_sizes(5.0, 1.0).check(),
            Err(DeadLeavesParamsError::LeafSizes { .. })
        ));
        assert!(matches!(
            p().leaf_sizes(0.0, 1.0).check(),
            Err(DeadLeavesParamsError::LeafSizes { .. })
        ));
        assert!(matches!(
            p().exponent(1.0).check(),
            Err(DeadLeavesParamsError::Exponent { .. })
        ));
        assert!(matches!(
            p().axis_aligned(1.5).check(),
            Err(DeadLeavesParamsError::Fraction { .. })
        ));
        assert!(matches!(
            p().max_aspect(0.5).check(),
            Err(DeadLeavesParamsError::Aspect { .. })
        ));
        assert!(matches!(
            p().gray_range(0.6, 0.5).check(),
            Err(DeadLeavesParamsError::GrayRange { .. })
        ));
        assert!(matches!(
            p().max_leaves(0).check(),
            Err(DeadLeavesParamsError::MaxLeaves { .. })
        ));
    }

    #[test]
    fn span_covers_exactly_the_pixel_centres_inside() {
        assert_eq!(span(0.5, 2.5, 10), (0, 3));
        assert_eq!(span(0.6, 2.4, 10), (1, 2));
        assert_eq!(span(-5.0, 100.0, 10), (0, 10));
        assert_eq!(span(3.6, 3.9, 10), (0, 0));
    }
}
