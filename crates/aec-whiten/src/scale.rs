//! Scales: a window centred on the image centre, optionally reduced by the Gaussian pyramid,
//! cut into overlapping patches that are normalised to zero mean and unit norm (section 2.3).

use serde::{Deserialize, Serialize};

use crate::error::{Result, ScaleParamsError, check_len};
use crate::layout::BinocularLayout;
use crate::patches::MonocularPatches;
use crate::pyramid::{reduce_strided, reduced_len};

/// Configuration of one scale (section 2.3): the window side, the number of pyramid
/// reductions, the patch side and the stride of the patch grid, all in pixels.
///
/// The paper's scales are [`ScaleParams::coarse`] (128 px window reduced twice to 32 px) and
/// [`ScaleParams::fine`] (64 px, not reduced), both with 8 x 8 patches every 4 px. The "no fine
/// scale" ablation is simply a configuration with the coarse scale alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ScaleParams {
    /// Side of the square window cut from the centre of the image, before reduction.
    pub window: usize,
    /// Number of Gaussian-pyramid reductions (each halves the side).
    pub reductions: u32,
    /// Side of the square patches.
    pub patch: usize,
    /// Distance between neighbouring patch origins.
    pub stride: usize,
}

impl ScaleParams {
    /// The paper's coarse scale: 128 x 128 window, two reductions (to 32 x 32), 8 x 8 patches,
    /// stride 4: 7 x 7 = 49 patches.
    pub const fn coarse() -> Self {
        Self {
            window: 128,
            reductions: 2,
            patch: 8,
            stride: 4,
        }
    }

    /// The paper's fine scale: 64 x 64 window, not reduced, 8 x 8 patches, stride 4:
    /// 15 x 15 = 225 patches.
    pub const fn fine() -> Self {
        Self {
            window: 64,
            reductions: 0,
            patch: 8,
            stride: 4,
        }
    }

    /// Checks the parameters against the `width x height` (whitened) image the windows are cut
    /// from, and builds the [`Scale`] with its scratch buffers.
    ///
    /// # Errors
    /// A [`ScaleParamsError`] naming the value: zero window/patch/stride, a window that does not
    /// fit or cannot be centred in the image, a window not divisible by `2^reductions`, a patch
    /// larger than the reduced window, or a stride that does not tile the reduced window.
    pub fn check(&self, width: usize, height: usize) -> Result<Scale, ScaleParamsError> {
        let Self {
            window,
            reductions,
            patch,
            stride,
        } = *self;
        if window == 0 {
            return Err(ScaleParamsError::ZeroWindow);
        }
        if patch == 0 {
            return Err(ScaleParamsError::ZeroPatch);
        }
        if stride == 0 {
            return Err(ScaleParamsError::ZeroStride);
        }
        if window > width || window > height {
            return Err(ScaleParamsError::WindowDoesNotFit {
                window,
                width,
                height,
            });
        }
        if !(width - window).is_multiple_of(2) || !(height - window).is_multiple_of(2) {
            return Err(ScaleParamsError::WindowNotCentred {
                window,
                width,
                height,
            });
        }
        if reductions > 16 {
            return Err(ScaleParamsError::TooManyReductions(reductions));
        }
        if !window.is_multiple_of(1 << reductions) {
            return Err(ScaleParamsError::WindowNotDivisible { window, reductions });
        }
        let reduced_window = window >> reductions;
        if patch > reduced_window {
            return Err(ScaleParamsError::PatchLargerThanWindow {
                patch,
                reduced_window,
            });
        }
        if !(reduced_window - patch).is_multiple_of(stride) {
            return Err(ScaleParamsError::StrideDoesNotTile {
                stride,
                patch,
                reduced_window,
            });
        }
        let levels = (1..=reductions)
            .map(|r| vec![0.0; (window >> r) * (window >> r)])
            .collect();
        Ok(Scale {
            params: *self,
            width,
            height,
            reduced_window,
            per_side: (reduced_window - patch) / stride + 1,
            levels,
            line: vec![0.0; window],
        })
    }
}

/// A checked scale for one image size; owns the scratch of its pyramid reductions, so
/// [`Scale::extract`] allocates nothing.
#[derive(Debug, Clone)]
pub struct Scale {
    params: ScaleParams,
    width: usize,
    height: usize,
    reduced_window: usize,
    per_side: usize,
    /// Reduction `r` (1-based) of the window, `window >> r` square, for `r = 1..=reductions`.
    levels: Vec<Vec<f32>>,
    line: Vec<f32>,
}

impl Scale {
    /// The checked parameters.
    pub fn params(&self) -> ScaleParams {
        self.params
    }

    /// The image size `(width, height)` this scale cuts its window from.
    pub fn image_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Top-left pixel `(x, y)` of the window in the image: `((W - window)/2, (H - window)/2)`.
    pub fn window_origin(&self) -> (usize, usize) {
        let w = self.params.window;
        ((self.width - w) / 2, (self.height - w) / 2)
    }

    /// Side of the window after the reductions (32 coarse, 64 fine).
    pub fn reduced_window(&self) -> usize {
        self.reduced_window
    }

    /// Patches per side of the grid (7 coarse, 15 fine).
    pub fn patches_per_side(&self) -> usize {
        self.per_side
    }

    /// Number of patches `P` (49 coarse, 225 fine).
    pub fn patch_count(&self) -> usize {
        self.per_side * self.per_side
    }

    /// Values per monocular patch (`patch * patch`, 64).
    pub fn patch_len(&self) -> usize {
        self.params.patch * self.params.patch
    }

    /// The binocular spatio-temporal layout of this scale's patches.
    pub fn layout(&self) -> BinocularLayout {
        BinocularLayout::new(self.params.patch)
    }

    /// Top-left pixel `(x, y)` of patch `j` in the reduced window. Patches are numbered
    /// row-major over the grid: `j = row * patches_per_side + column`. `None` if `j` is out of
    /// range.
    pub fn patch_origin(&self, j: usize) -> Option<(usize, usize)> {
        (j < self.patch_count()).then(|| {
            let s = self.params.stride;
            ((j % self.per_side) * s, (j / self.per_side) * s)
        })
    }

    /// An all-zero patch set of this scale's shape, to be filled by [`Scale::extract`].
    pub fn new_patches(&self) -> MonocularPatches {
        MonocularPatches::zeros(self.patch_count(), self.patch_len())
    }

    /// The window after the reductions, as left by the last [`Scale::extract`] (for a scale
    /// without reductions, `None`: the window is read from the image directly). Row-major,
    /// [`Scale::reduced_window`] square.
    pub fn reduced(&self) -> Option<&[f32]> {
        self.levels.last().map(Vec::as_slice)
    }

    /// Cuts this scale's patches from one eye's whitened `width x height` image.
    ///
    /// The window centred on the image centre is reduced `reductions` times
    /// ([`reduce_into`](crate::reduce_into) semantics, the window's own border mirrored),
    /// then the `patch x patch` patches are cut with the stride in row-major order of their
    /// positions ([`Scale::patch_origin`]) and each is normalised ([`normalise_patch`]).
    /// Allocates nothing.
    ///
    /// # Errors
    /// [`Error::BufferLength`](crate::Error::BufferLength) if `image` does not have
    /// `width * height` values, [`Error::PatchShape`](crate::Error::PatchShape) if `out` does not
    /// have this scale's shape.
    pub fn extract(&mut self, image: &[f32], out: &mut MonocularPatches) -> Result<()> {
        check_len("scale input image", self.width * self.height, image.len())?;
        out.check_shape("scale output", self.patch_count(), self.patch_len())?;
        let (x0, y0) = self.window_origin();
        let window = self.params.window;
        // The source of the patches: the window in the image, or the last reduction.
        let (mut src, mut offset, mut stride): (&[f32], usize, usize) =
            (image, y0 * self.width + x0, self.width);
        let mut side = window;
        for level in &mut self.levels {
            reduce_strided(
                src,
                offset,
                stride,
                side,
                side,
                level,
                &mut self.line[..side],
            );
            side = reduced_len(side);
            (src, offset, stride) = (level, 0, side);
        }
        let p = self.params.patch;
        let s = self.params.stride;
        for (j, dst) in out.as_mut_slice().chunks_exact_mut(p * p).enumerate() {
            let (px, py) = ((j % self.per_side) * s, (j / self.per_side) * s);
            for (r, dst_row) in dst.chunks_exact_mut(p).enumerate() {
                let start = offset + (py + r) * stride + px;
                dst_row.copy_from_slice(&src[start..start + p]);
            }
            normalise_patch(dst);
        }
        Ok(())
    }
}

/// Normalises one patch in place to zero mean and unit L2 norm (section 2.3).
///
/// Sums are accumulated in `f64`, so the mean of a constant patch is exact and the patch becomes
/// exactly zero. A patch whose variation is below the `f32` resolution of its values
/// (`||p - mean|| <= f32::EPSILON * ||p||`, rounding noise) is set to all zeros rather than
/// blown up to unit norm; the result is never NaN for finite input.
pub fn normalise_patch(patch: &mut [f32]) {
    if patch.is_empty() {
        return;
    }
    let n = patch.len() as f64;
    let (sum, energy) = lane_sums(patch, 0.0);
    let mean = sum / n;
    let (_, centred) = lane_sums(patch, mean);
    let eps = f64::from(f32::EPSILON);
    if centred <= eps * eps * energy || centred == 0.0 {
        patch.fill(0.0);
        return;
    }
    let scale = 1.0 / centred.sqrt();
    for v in patch.iter_mut() {
        *v = ((f64::from(*v) - mean) * scale) as f32;
    }
}

/// `(sum (x - shift), sum (x - shift)^2)` in `f64`, with four independent accumulators so the
/// reduction vectorises.
#[inline]
fn lane_sums(values: &[f32], shift: f64) -> (f64, f64) {
    let (mut s0, mut s1, mut s2, mut s3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut q0, mut q1, mut q2, mut q3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let chunks = values.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        let (d0, d1) = (f64::from(c[0]) - shift, f64::from(c[1]) - shift);
        let (d2, d3) = (f64::from(c[2]) - shift, f64::from(c[3]) - shift);
        (s0, s1, s2, s3) = (s0 + d0, s1 + d1, s2 + d2, s3 + d3);
        (q0, q1, q2, q3) = (q0 + d0 * d0, q1 + d1 * d1, q2 + d2 * d2, q3 + d3 * d3);
    }
    for &v in rest {
        let d = f64::from(v) - shift;
        s0 += d;
        q0 += d * d;
    }
    ((s0 + s1) + (s2 + s3), (q0 + q1) + (q2 + q3))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;
    use proptest::prelude::*;

    #[test]
    fn paper_patch_counts() {
        let coarse = ScaleParams::coarse().check(160, 160).unwrap();
        assert_eq!(
            (coarse.reduced_window(), coarse.patches_per_side()),
            (32, 7)
        );
        assert_eq!(coarse.patch_count(), 49);
        let fine = ScaleParams::fine().check(160, 160).unwrap();
        assert_eq!(fine.patch_count(), 225);
        assert_eq!(fine.patch_len(), 64);
        assert_eq!(coarse.window_origin(), (16, 16));
        assert_eq!(fine.window_origin(), (48, 48));
        let full = ScaleParams::coarse().check(320, 240).unwrap();
        assert_eq!(full.window_origin(), (96, 56));
    }

    #[test]
    fn bad_params_are_errors_naming_the_value() {
        let c = ScaleParams::coarse();
        let err = |p: ScaleParams, w, h| p.check(w, h).unwrap_err();
        assert_eq!(
            err(ScaleParams { stride: 0, ..c }, 160, 160),
            ScaleParamsError::ZeroStride
        );
        assert_eq!(
            err(ScaleParams { window: 0, ..c }, 160, 160),
            ScaleParamsError::ZeroWindow
        );
        assert_eq!(
            err(ScaleParams { patch: 0, ..c }, 160, 160),
            ScaleParamsError::ZeroPatch
        );
        assert_eq!(
            err(c, 160, 100),
            ScaleParamsError::WindowDoesNotFit {
                window: 128,
                width: 160,
                height: 100
            }
        );
        assert_eq!(
            err(c, 161, 160),
            ScaleParamsError::WindowNotCentred {
                window: 128,
                width: 161,
                height: 160
            }
        );
        assert_eq!(
            err(ScaleParams { window: 102, ..c }, 160, 160),
            ScaleParamsError::WindowNotDivisible {
                window: 102,
                reductions: 2
            }
        );
        assert_eq!(
            err(ScaleParams { patch: 40, ..c }, 160, 160),
            ScaleParamsError::PatchLargerThanWindow {
                patch: 40,
                reduced_window: 32
            }
        );
        assert_eq!(
            err(ScaleParams { stride: 5, ..c }, 160, 160),
            ScaleParamsError::StrideDoesNotTile {
                stride: 5,
                patch: 8,
                reduced_window: 32
            }
        );
        assert_eq!(
            err(
                ScaleParams {
                    reductions: 40,
                    ..c
                },
                160,
                160
            ),
            ScaleParamsError::TooManyReductions(40)
        );
    }

    #[test]
    fn hand_checked_patch_positions() {
        // 10 x 8 image, window 6 at (2, 1), no reduction, 2 x 2 patches with stride 2:
        // a 3 x 3 grid. Pixel value = 100 y + x, so patch j holds known pixels.
        let params = ScaleParams {
            window: 6,
            reductions: 0,
            patch: 2,
            stride: 2,
        };
        let scale = params.check(10, 8).unwrap();
        assert_eq!(scale.window_origin(), (2, 1));
        assert_eq!(scale.patch_count(), 9);
        assert_eq!(scale.patch_origin(0), Some((0, 0)));
        assert_eq!(scale.patch_origin(1), Some((2, 0)));
        assert_eq!(scale.patch_origin(3), Some((0, 2)));
        assert_eq!(scale.patch_origin(8), Some((4, 4)));
        assert_eq!(scale.patch_origin(9), None);
        // Raw values are checked through the ordering of the normalised patches: a patch
        // [a, a+1, a+100, a+101] normalises to the same vector for every a, so use distinct
        // curvature instead: image value = (100 y + x)^2 makes each patch distinct.
        let image: Vec<f32> = (0..80)
            .map(|i| ((100 * (i / 10) + i % 10) as f32).powi(2))
            .collect();
        let mut scale = scale;
        let mut out = scale.new_patches();
        scale.extract(&image, &mut out).unwrap();
        for j in 0..9 {
            let (px, py) = scale.patch_origin(j).unwrap();
            let (x, y) = (2 + px, 1 + py);
            let mut expected: Vec<f32> = [(x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)]
                .iter()
                .map(|&(x, y)| image[y * 10 + x])
                .collect();
            normalise_patch(&mut expected);
            assert_eq!(out.patch(j).unwrap(), &expected[..], "patch {j}");
        }
        // Patch 4 starts at image pixel (4, 3).
        assert_eq!(
            scale.patch_origin(4).map(|(x, y)| (x + 2, y + 1)),
            Some((4, 3))
        );
    }

    #[test]
    fn reduced_scale_cuts_from_the_reduced_window() {
        // A coarse-like scale on a 12 x 12 image: window 8 reduced once to 4, patch 2, stride 2.
        let params = ScaleParams {
            window: 8,
            reductions: 1,
            patch: 2,
            stride: 2,
        };
        let mut scale = params.check(12, 12).unwrap();
        let image: Vec<f32> = (0..144).map(|i| ((i * 37) % 11) as f32).collect();
        let mut out = scale.new_patches();
        scale.extract(&image, &mut out).unwrap();
        let window: Vec<f32> = (0..64)
            .map(|i| image[(2 + i / 8) * 12 + 2 + i % 8])
            .collect();
        let (reduced, w, _) = crate::reduce(&window, 8, 8).unwrap();
        assert_eq!(scale.reduced(), Some(&reduced[..]));
        let mut expected: Vec<f32> = vec![reduced[0], reduced[1], reduced[w], reduced[w + 1]];
        normalise_patch(&mut expected);
        assert_eq!(out.patch(0).unwrap(), &expected[..]);
    }

    #[test]
    fn wrong_shapes_are_errors() {
        let mut scale = ScaleParams::fine().check(64, 64).unwrap();
        let mut out = scale.new_patches();
        assert!(matches!(
            scale.extract(&[0.0; 10], &mut out),
            Err(Error::BufferLength { .. })
        ));
        let mut wrong = MonocularPatches::zeros(49, 64);
        assert!(matches!(
            scale.extract(&[0.0; 64 * 64], &mut wrong),
            Err(Error::PatchShape {
                expected_count: 225,
                actual_count: 49,
                ..
            })
        ));
    }

    #[test]
    fn constant_patch_stays_zero() {
        for c in [0.0f32, 1.0, -3.7, 1e-30, 1e30, 0.1] {
            let mut p = [c; 64];
            normalise_patch(&mut p);
            assert!(p.iter().all(|&v| v == 0.0), "constant {c}: {p:?}");
        }
        let mut scale = ScaleParams::coarse().check(160, 160).unwrap();
        let mut out = scale.new_patches();
        scale.extract(&[0.25; 160 * 160], &mut out).unwrap();
        assert!(out.as_slice().iter().all(|&v| v == 0.0));
    }

    fn assert_normalised(p: &[f32]) -> std::result::Result<(), TestCaseError> {
        prop_assert!(p.iter().all(|v| v.is_finite()));
        if p.iter().all(|&v| v == 0.0) {
            return Ok(());
        }
        let n = p.len() as f64;
        let mean = p.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let norm = p.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt();
        prop_assert!(mean.abs() < 1e-6, "mean {mean}");
        prop_assert!((norm - 1.0).abs() < 1e-5, "norm {norm}");
        Ok(())
    }

    proptest! {
        #[test]
        fn every_normalised_patch_has_zero_mean_and_unit_norm(
            values in proptest::collection::vec(-1e4f32..1e4, 64),
            offset in -1e4f32..1e4,
            constant in any::<bool>(),
        ) {
            let mut p: Vec<f32> = if constant { vec![offset; 64] } else {
                values.iter().map(|v| v + offset).collect()
            };
            normalise_patch(&mut p);
            assert_normalised(&p)?;
            if constant {
                prop_assert!(p.iter().all(|&v| v == 0.0));
            }
        }

        #[test]
        fn extracted_patches_are_normalised(
            seed in any::<u64>(), flat_rows in 0usize..64,
        ) {
            // Random image with a flat band, so some patches are constant.
            let mut state = seed | 1;
            let image: Vec<f32> = (0..96 * 96).map(|i| {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                if i / 96 < flat_rows { 2.0 } else { (state >> 40) as f32 / (1u64 << 24) as f32 }
            }).collect();
            for params in [ScaleParams::coarse(), ScaleParams::fine()] {
                let mut scale = params.check(128, 128).unwrap();
                let mut padded = vec![2.0; 128 * 128];
                for (y, row) in image.chunks_exact(96).enumerate() {
                    padded[(y + 16) * 128 + 16..(y + 16) * 128 + 112].copy_from_slice(row);
                }
                let mut out = scale.new_patches();
                scale.extract(&padded, &mut out).unwrap();
                for p in out.iter() {
                    assert_normalised(p)?;
                }
            }
        }
    }
}
