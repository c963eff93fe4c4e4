//! The combined whitening / low-pass filter `R(f) = f exp(-(f/f0)^n)` (section 2.3; Olshausen
//! and Field 2004), applied by fast cosine transforms so that the image border is mirrored.
//!
//! # Boundary rule
//!
//! The filter is a convolution with an isotropic kernel of infinite support, so something must
//! be assumed about the image outside its border. [`WhiteningFilter`] uses the half-sample
//! symmetric extension (MATLAB `padarray(..., 'symmetric')`: `x[-1] = x[0]`, `x[-2] = x[1]`,
//! ..., `x[W] = x[W-1]`, ...): the image is mirrored about each border into a `2W x 2H`
//! periodic image and filtered exactly (circularly) there. Natural images are continuous across
//! a mirror, whereas the plain periodic FFT glues the left border to the right one and produces a
//! strong step there.
//!
//! The even symmetry is diagonalised by the type-II discrete cosine transform: the cosine
//! `cos(pi k (2x + 1) / (2W))` has the frequency `k / (2W)` cycles/pixel, so
//! `output = DCT-III(R(f_k) * DCT-II(input))` with `f_k = sqrt((kx / 2W)^2 + (ky / 2H)^2)`. The
//! cosine transforms of length `N` are computed with FFTs of length `N` (Makhoul 1980; two real
//! rows per complex FFT), so the mirrored filter costs the same as a periodic FFT filter of the
//! unpadded image.

use std::f64::consts::PI;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};

use crate::error::{Result, WhiteningParamsError, check_len};

/// Parameters of the whitening / low-pass filter `R(f) = f exp(-(f/f0)^n)` (section 2.3).
///
/// `f` is the isotropic radial spatial frequency in cycles per pixel. The paper gives the cutoff
/// as "96 px/image"; DESIGN.md reads it as `96 / 240 = 0.4` cycles/pixel (240 rows).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WhiteningParams {
    /// Cutoff frequency `f0` in cycles/pixel; finite, `> 0` and `<= 0.5` (Nyquist). Paper: 0.4.
    pub cutoff: f32,
    /// Steepness `n` of the low-pass roll-off; finite and `> 0`. Paper: 4.
    pub steepness: f32,
}

impl Default for WhiteningParams {
    /// The paper's filter: `f0 = 0.4` cycles/pixel, `n = 4`.
    fn default() -> Self {
        Self::paper()
    }
}

impl WhiteningParams {
    /// The paper's filter: `f0 = 0.4` cycles/pixel, `n = 4`.
    pub const fn paper() -> Self {
        Self {
            cutoff: 0.4,
            steepness: 4.0,
        }
    }

    /// Sets the cutoff frequency `f0` (cycles/pixel).
    pub const fn with_cutoff(mut self, cutoff: f32) -> Self {
        self.cutoff = cutoff;
        self
    }

    /// Sets the steepness `n`.
    pub const fn with_steepness(mut self, steepness: f32) -> Self {
        self.steepness = steepness;
        self
    }

    /// Checks the parameters: what a [`WhiteningFilter`] is planned from.
    ///
    /// # Errors
    /// [`WhiteningParamsError::Cutoff`], [`WhiteningParamsError::CutoffAboveNyquist`] or
    /// [`WhiteningParamsError::Steepness`] naming the bad value.
    pub fn check(&self) -> Result<WhiteningValidParams, WhiteningParamsError> {
        if !(self.cutoff.is_finite() && self.cutoff > 0.0) {
            return Err(WhiteningParamsError::Cutoff(self.cutoff));
        }
        if self.cutoff > 0.5 {
            return Err(WhiteningParamsError::CutoffAboveNyquist(self.cutoff));
        }
        if !(self.steepness.is_finite() && self.steepness > 0.0) {
            return Err(WhiteningParamsError::Steepness(self.steepness));
        }
        Ok(WhiteningValidParams(*self))
    }

    /// The frequency response `R(f) = f exp(-(f/f0)^n)` at radial frequency `f`
    /// (cycles/pixel).
    pub fn response(&self, f: f64) -> f64 {
        let f = f.abs();
        f * (-(f / f64::from(self.cutoff)).powf(f64::from(self.steepness))).exp()
    }

    /// Checks the parameters and plans a [`WhiteningFilter`] for `width x height` images.
    ///
    /// # Errors
    /// Invalid parameters or an empty image ([`WhiteningParamsError`]).
    pub fn plan(self, width: usize, height: usize) -> Result<WhiteningFilter> {
        WhiteningFilter::new(self.check()?, width, height)
    }
}

/// Whitening parameters that passed [`WhiteningParams::check`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiteningValidParams(WhiteningParams);

impl WhiteningValidParams {
    /// The parameters.
    pub fn params(&self) -> WhiteningParams {
        self.0
    }
}

/// Batched cosine transforms of one length `N` (Makhoul 1980): the even samples of a row
/// forwards, the odd ones backwards, one FFT, one twiddle. Two real rows share one complex FFT
/// (`a + i b`), and all row pairs of an image go through one batched rustfft call.
struct CosineTransform {
    len: usize,
    forward: Arc<dyn Fft<f32>>,
    inverse: Arc<dyn Fft<f32>>,
    /// `exp(-i pi k / (2N))` for `k = 0..N`.
    twiddles: Vec<Complex<f32>>,
}

impl CosineTransform {
    fn new(planner: &mut FftPlanner<f32>, len: usize) -> Self {
        let twiddles = (0..len)
            .map(|k| {
                let angle = -PI * k as f64 / (2.0 * len as f64);
                Complex::new(angle.cos() as f32, angle.sin() as f32)
            })
            .collect();
        Self {
            len,
            forward: planner.plan_fft_forward(len),
            inverse: planner.plan_fft_inverse(len),
            twiddles,
        }
    }

    fn scratch_len(&self) -> usize {
        self.forward
            .get_inplace_scratch_len()
            .max(self.inverse.get_inplace_scratch_len())
    }

    /// Packs rows `a` and `b` (`b` may be absent: zeros) into `z = v_a + i v_b`, where `v` is
    /// Makhoul's reordering `v[i] = x[2i]`, `v[N-1-i] = x[2i+1]`.
    fn pack_rows(&self, a: &[f32], b: Option<&[f32]>, z: &mut [Complex<f32>]) {
        let n = self.len;
        let (front, back) = z[..n].split_at_mut(n.div_ceil(2));
        // front[i] = x[2i]; back (reversed) [i] = x[2i + 1].
        match b {
            Some(b) => {
                let pairs = a.chunks_exact(2).zip(b.chunks_exact(2));
                for (zf, (pa, pb)) in front.iter_mut().zip(pairs.clone()) {
                    *zf = Complex::new(pa[0], pb[0]);
                }
                for (zb, (pa, pb)) in back.iter_mut().rev().zip(pairs) {
                    *zb = Complex::new(pa[1], pb[1]);
                }
                if n % 2 == 1 {
                    front[n / 2] = Complex::new(a[n - 1], b[n - 1]);
                }
            }
            None => {
                for (zf, pa) in front.iter_mut().zip(a.chunks_exact(2)) {
                    *zf = Complex::new(pa[0], 0.0);
                }
                for (zb, pa) in back.iter_mut().rev().zip(a.chunks_exact(2)) {
                    *zb = Complex::new(pa[1], 0.0);
                }
                if n % 2 == 1 {
                    front[n / 2] = Complex::new(a[n - 1], 0.0);
                }
            }
        }
    }

    /// From the FFT `z` of a packed pair, the unnormalised DCT-II of both rows:
    /// `X[k] = sum_x x[x] cos(pi k (2x + 1) / (2N))`.
    fn unpack_forward(&self, z: &[Complex<f32>], xa: &mut [f32], xb: &mut [f32]) {
        let n = self.len;
        // k = 0: Z[N - 0] is Z[0]; the twiddle is 1.
        xa[0] = z[0].re;
        xb[0] = z[0].im;
        // k >= 1 pairs Z[k] with Z[N-k]: the reversed tail of the same slice.
        let tail = &z[1..n];
        let pairs = tail.iter().zip(tail.iter().rev());
        let out = xa[1..n].iter_mut().zip(xb[1..n].iter_mut());
        for ((a, b), ((zk, zm), t)) in out.zip(pairs.zip(&self.twiddles[1..n])) {
            // V_a = (Z[k] + conj Z[N-k]) / 2, V_b = (Z[k] - conj Z[N-k]) / 2i; X = Re(t V).
            let (va_re, va_im) = (zk.re + zm.re, zk.im - zm.im);
            let (vb_re, vb_im) = (zk.im + zm.im, zm.re - zk.re);
            *a = 0.5 * (t.re * va_re - t.im * va_im);
            *b = 0.5 * (t.re * vb_re - t.im * vb_im);
        }
    }

    /// Packs two coefficient rows for the inverse: `Z = V_a + i V_b` with
    /// `V[k] = conj(t_k) (X[k] - i X[N-k])`, `X[N] = 0`.
    fn pack_inverse(&self, xa: &[f32], xb: &[f32], z: &mut [Complex<f32>]) {
        let n = self.len;
        z[0] = Complex::new(xa[0], xb[0]);
        // k >= 1 pairs X[k] with X[N-k]: the reversed tail of the same row.
        let (ta, tb) = (&xa[1..n], &xb[1..n]);
        let coefficients = ta
            .iter()
            .zip(ta.iter().rev())
            .zip(tb.iter().zip(tb.iter().rev()));
        for (zk, (((&a, &ya), (&b, &yb)), t)) in z[1..n]
            .iter_mut()
            .zip(coefficients.zip(&self.twiddles[1..n]))
        {
            let (va_re, va_im) = (t.re * a - t.im * ya, -(t.im * a + t.re * ya));
            let (vb_re, vb_im) = (t.re * b - t.im * yb, -(t.im * b + t.re * yb));
            *zk = Complex::new(va_re - vb_im, va_im + vb_re);
        }
    }

    /// From the inverse FFT `z` of a packed pair, both rows (times `N`), undoing Makhoul's
    /// reordering.
    fn unpack_inverse(&self, z: &[Complex<f32>], xa: &mut [f32], xb: &mut [f32]) {
        let n = self.len;
        for i in 0..n / 2 {
            let (e, o) = (z[i], z[n - 1 - i]);
            xa[2 * i] = e.re;
            xb[2 * i] = e.im;
            xa[2 * i + 1] = o.re;
            xb[2 * i + 1] = o.im;
        }
        if n % 2 == 1 {
            xa[n - 1] = z[n / 2].re;
            xb[n - 1] = z[n / 2].im;
        }
    }
}

/// The whitening filter planned for one image size: owns the FFT plans, the sampled frequency
/// response and all scratch, so [`WhiteningFilter::apply`] allocates nothing.
///
/// # Boundary rule
///
/// The image is extended by the half-sample mirror (MATLAB `padarray(..., 'symmetric')`:
/// `x[-1] = x[0]`, `x[-2] = x[1]`, `x[W] = x[W-1]`) into a `2W x 2H` periodic image, which is
/// filtered exactly. The even extension is diagonalised by the DCT-II, whose basis function `k`
/// has the frequency `k / (2N)` cycles/pixel, so
/// `output = DCT-III(R(f_k) DCT-II(input)) / (W H)` with
/// `f_k = sqrt((kx / 2W)^2 + (ky / 2H)^2)`. Natural images continue smoothly across a mirror,
/// whereas a plain periodic FFT glues the left border to the right one and whitens the step.
///
/// Whitening a region of interest that extends [`RECOMMENDED_MARGIN`] pixels beyond a window on
/// every side gives, in that window, the values of whitening the whole frame, to the tolerance
/// stated at [`RECOMMENDED_MARGIN`].
pub struct WhiteningFilter {
    params: WhiteningParams,
    width: usize,
    height: usize,
    rows: CosineTransform,
    cols: CosineTransform,
    /// `R(f) / (W H)` in the transposed layout `[kx * H + ky]`.
    gain: Vec<f32>,
    /// Row coefficients, transposed: `W x H`.
    transposed: Vec<f32>,
    /// Column-filtered rows coefficients, back in image layout: `H x W`.
    work: Vec<f32>,
    /// Packed row pairs: `ceil(max(W, H) / 2)` rows of `max(W, H)` complex values.
    packed: Vec<Complex<f32>>,
    /// Two rows of `max(W, H)` values.
    pair: Vec<f32>,
    scratch: Vec<Complex<f32>>,
}

impl std::fmt::Debug for WhiteningFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WhiteningFilter")
            .field("params", &self.params)
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

/// Margin (pixels on every side) that a region of interest needs around a window so that
/// whitening the ROI gives the window the values of whitening the whole frame.
///
/// Measured in `tests/whitening.rs` with the paper's filter on ten dead-leaves frames
/// (320 x 240, with an illumination gradient) and the centred coarse window: with 16 px
/// (ROI 160 x 160) the whitened 128 x 128 window differs from the full-frame one by at most
/// 0.7 % RMS of its signal (the difference sits in the outermost pixels). The normalised
/// (unit-norm) patches differ on average by 0.0065 (coarse) and 0.003 (fine) in L2 distance,
/// at worst by 0.021 (coarse) and 0.045 (fine: a low-contrast patch, where normalisation
/// magnifies a small absolute difference). 32 px halves these numbers; see
/// `docs/preprocessing.md` for the table over margins.
pub const RECOMMENDED_MARGIN: usize = 16;

impl WhiteningFilter {
    /// Plans the filter of `params` for `width x height` images ([`WhiteningParams::plan`]
    /// checks and plans in one step).
    ///
    /// # Errors
    /// A zero side ([`WhiteningParamsError::EmptyImage`]).
    pub fn new(params: WhiteningValidParams, width: usize, height: usize) -> Result<Self> {
        let params = params.params();
        if width == 0 || height == 0 {
            return Err(WhiteningParamsError::EmptyImage { width, height }.into());
        }
        let mut planner = FftPlanner::<f32>::new();
        let rows = CosineTransform::new(&mut planner, width);
        let cols = CosineTransform::new(&mut planner, height);
        let norm = 1.0 / (width as f64 * height as f64);
        let mut gain = Vec::with_capacity(width * height);
        for kx in 0..width {
            let fx = kx as f64 / (2.0 * width as f64);
            for ky in 0..height {
                let fy = ky as f64 / (2.0 * height as f64);
                gain.push((params.response(fx.hypot(fy)) * norm) as f32);
            }
        }
        let longest = width.max(height);
        let scratch_len = rows.scratch_len().max(cols.scratch_len());
        Ok(Self {
            params,
            width,
            height,
            rows,
            cols,
            gain,
            transposed: vec![0.0; width * height],
            work: vec![0.0; width * height],
            packed: vec![Complex::new(0.0, 0.0); longest.div_ceil(2) * longest],
            pair: vec![0.0; 2 * longest],
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
        })
    }

    /// The margin a region of interest needs around a window: [`RECOMMENDED_MARGIN`].
    pub const fn recommended_margin() -> usize {
        RECOMMENDED_MARGIN
    }

    /// The filter parameters.
    pub fn params(&self) -> WhiteningParams {
        self.params
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Whitens one row-major `width x height` image into `output` (same size).
    ///
    /// Computes `output = DCT-III(R(f) DCT-II(input))`, the convolution of the mirrored image
    /// with the kernel of `R(f) = f exp(-(f/f0)^n)`. Allocates nothing. Since `R(0) = 0` the
    /// output has zero mean.
    ///
    /// # Errors
    /// [`Error::BufferLength`](crate::Error::BufferLength) if `input` or `output` does not have
    /// `width * height` elements.
    pub fn apply(&mut self, input: &[f32], output: &mut [f32]) -> Result<()> {
        let (w, h) = (self.width, self.height);
        check_len("whitening input", w * h, input.len())?;
        check_len("whitening output", w * h, output.len())?;
        let Self {
            rows,
            cols,
            gain,
            transposed,
            work,
            packed,
            pair,
            scratch,
            ..
        } = self;
        // Pass 1: DCT-II along x of every image row, then transposed (W x H).
        let packed_rows = &mut packed[..h.div_ceil(2) * w];
        for (src, z) in input.chunks(2 * w).zip(packed_rows.chunks_exact_mut(w)) {
            rows.pack_rows(&src[..w], (src.len() > w).then(|| &src[w..]), z);
        }
        rows.forward.process_with_scratch(packed_rows, scratch);
        for (z, dst) in packed_rows.chunks_exact(w).zip(work.chunks_mut(2 * w)) {
            let (xa, xb) = dst.split_at_mut(w);
            let xb = if xb.is_empty() { &mut pair[..w] } else { xb };
            rows.unpack_forward(z, xa, xb);
        }
        transpose(work, h, w, transposed);
        // Pass 2: DCT-II along y, multiply by R(f), DCT-III along y; transposed back to the
        // image layout (H x W).
        let packed_cols = &mut packed[..w.div_ceil(2) * h];
        for (src, z) in transposed
            .chunks(2 * h)
            .zip(packed_cols.chunks_exact_mut(h))
        {
            cols.pack_rows(&src[..h], (src.len() > h).then(|| &src[h..]), z);
        }
        cols.forward.process_with_scratch(packed_cols, scratch);
        for (z, g) in packed_cols.chunks_exact_mut(h).zip(gain.chunks(2 * h)) {
            let (xa, xb) = pair[..2 * h].split_at_mut(h);
            cols.unpack_forward(z, xa, xb);
            for (x, g) in xa.iter_mut().chain(xb.iter_mut()).zip(g) {
                *x *= g;
            }
            cols.pack_inverse(xa, xb, z);
        }
        cols.inverse.process_with_scratch(packed_cols, scratch);
        for (z, dst) in packed_cols
            .chunks_exact(h)
            .zip(transposed.chunks_mut(2 * h))
        {
            let (ya, yb) = dst.split_at_mut(h);
            let yb = if yb.is_empty() { &mut pair[..h] } else { yb };
            cols.unpack_inverse(z, ya, yb);
        }
        transpose(transposed, w, h, work);
        // Pass 3: DCT-III along x of every row (an odd last row is paired with zeros).
        let packed_rows = &mut packed[..h.div_ceil(2) * w];
        pair[..w].fill(0.0);
        for (src, z) in work.chunks(2 * w).zip(packed_rows.chunks_exact_mut(w)) {
            let (xa, xb) = src.split_at(w);
            let xb = if xb.is_empty() { &pair[..w] } else { xb };
            rows.pack_inverse(xa, xb, z);
        }
        rows.inverse.process_with_scratch(packed_rows, scratch);
        for (dst, z) in output.chunks_mut(2 * w).zip(packed_rows.chunks_exact(w)) {
            let (xa, rest) = dst.split_at_mut(w);
            if rest.is_empty() {
                let xb = &mut pair[..w];
                rows.unpack_inverse(z, xa, xb);
            } else {
                rows.unpack_inverse(z, xa, rest);
            }
        }
        Ok(())
    }
}

/// Transposes the row-major `rows x cols` matrix `src` into the `cols x rows` matrix `dst`, in
/// tiles that stay in the L1 cache.
fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    const TILE: usize = 16;
    for r0 in (0..rows).step_by(TILE) {
        let r1 = (r0 + TILE).min(rows);
        for c0 in (0..cols).step_by(TILE) {
            let c1 = (c0 + TILE).min(cols);
            for r in r0..r1 {
                let row = &src[r * cols + c0..r * cols + c1];
                for (c, &v) in (c0..c1).zip(row) {
                    dst[c * rows + r] = v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_image(width: usize, height: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..width * height)
            .map(|_| rng.random::<f32>() - 0.5)
            .collect()
    }

    #[test]
    fn packed_dct_pairs_match_the_definition_and_invert() {
        for n in [1, 2, 3, 5, 8, 13, 16] {
            let mut planner = FftPlanner::<f32>::new();
            let t = CosineTransform::new(&mut planner, n);
            let a = random_image(n, 1, n as u64);
            let b = random_image(n, 1, 100 + n as u64);
            let mut z = vec![Complex::new(0.0, 0.0); n];
            let mut scratch = vec![Complex::new(0.0, 0.0); t.scratch_len()];
            t.pack_rows(&a, Some(&b), &mut z);
            t.forward.process_with_scratch(&mut z, &mut scratch);
            let (mut xa, mut xb) = (vec![0.0; n], vec![0.0; n]);
            t.unpack_forward(&z, &mut xa, &mut xb);
            for (x, coef) in [(&a, &xa), (&b, &xb)] {
                for (k, &c) in coef.iter().enumerate() {
                    let naive: f64 = x
                        .iter()
                        .enumerate()
                        .map(|(i, &v)| {
                            let arg = PI * k as f64 * (2 * i + 1) as f64 / (2 * n) as f64;
                            f64::from(v) * arg.cos()
                        })
                        .sum();
                    assert!((f64::from(c) - naive).abs() < 1e-5, "n={n} k={k}");
                }
            }
            t.pack_inverse(&xa, &xb, &mut z);
            t.inverse.process_with_scratch(&mut z, &mut scratch);
            let (mut ra, mut rb) = (vec![0.0; n], vec![0.0; n]);
            t.unpack_inverse(&z, &mut ra, &mut rb);
            for (r, x) in ra.iter().zip(&a).chain(rb.iter().zip(&b)) {
                assert!((r / n as f32 - x).abs() < 1e-5, "n={n}");
            }
        }
    }

    /// Reference: mirror the image into 2W x 2H, multiply its (naive, f64) DFT by R(f), invert,
    /// and crop. This is the boundary rule the docs promise.
    fn mirrored_reference(x: &[f32], w: usize, h: usize, params: WhiteningParams) -> Vec<f64> {
        let (w2, h2) = (2 * w, 2 * h);
        let mirror = |i: usize, n: usize| if i < n { i } else { 2 * n - 1 - i };
        let ext: Vec<f64> = (0..h2 * w2)
            .map(|i| f64::from(x[mirror(i / w2, h) * w + mirror(i % w2, w)]))
            .collect();
        let freq = |k: usize, n: usize| {
            let k = k as f64;
            let n = n as f64;
            if k < n / 2.0 { k / n } else { k / n - 1.0 }
        };
        // Separable naive DFT, rows then columns.
        let mut re = vec![0.0; h2 * w2];
        let mut im = vec![0.0; h2 * w2];
        for ky in 0..h2 {
            for kx in 0..w2 {
                let (mut sr, mut si) = (0.0, 0.0);
                for y in 0..h2 {
                    for xx in 0..w2 {
                        let a = -2.0 * PI * (kx * xx) as f64 / w2 as f64
                            - 2.0 * PI * (ky * y) as f64 / h2 as f64;
                        sr += ext[y * w2 + xx] * a.cos();
                        si += ext[y * w2 + xx] * a.sin();
                    }
                }
                let g = params.response(freq(kx, w2).hypot(freq(ky, h2)));
                re[ky * w2 + kx] = sr * g;
                im[ky * w2 + kx] = si * g;
            }
        }
        let mut out = vec![0.0; w * h];
        for y in 0..h {
            for xx in 0..w {
                let mut s = 0.0;
                for ky in 0..h2 {
                    for kx in 0..w2 {
                        let a = 2.0 * PI * (kx * xx) as f64 / w2 as f64
                            + 2.0 * PI * (ky * y) as f64 / h2 as f64;
                        s += re[ky * w2 + kx] * a.cos() - im[ky * w2 + kx] * a.sin();
                    }
                }
                out[y * w + xx] = s / (w2 * h2) as f64;
            }
        }
        out
    }

    #[test]
    fn filter_equals_circular_filtering_of_the_mirrored_image() {
        for (w, h) in [(6, 5), (7, 4), (1, 3), (8, 8), (5, 7), (3, 1)] {
            let x = random_image(w, h, (w * 31 + h) as u64);
            let params = WhiteningParams::paper();
            let mut filter = params.plan(w, h).unwrap();
            let mut out = vec![0.0; w * h];
            filter.apply(&x, &mut out).unwrap();
            let reference = mirrored_reference(&x, w, h, params);
            for (i, (&o, &r)) in out.iter().zip(&reference).enumerate() {
                assert!(
                    (f64::from(o) - r).abs() < 1e-5,
                    "{w}x{h} pixel {i}: {o} vs {r}"
                );
            }
        }
    }

    #[test]
    fn constant_image_whitens_to_zero() {
        let mut filter = WhiteningParams::paper().plan(20, 12).unwrap();
        let mut out = vec![1.0; 240];
        filter.apply(&[3.5; 240], &mut out).unwrap();
        assert!(out.iter().all(|v| v.abs() < 1e-5), "{out:?}");
    }

    #[test]
    fn wrong_buffer_lengths_are_errors() {
        let mut filter = WhiteningParams::paper().plan(4, 3).unwrap();
        let mut out = vec![0.0; 12];
        assert!(matches!(
            filter.apply(&[0.0; 11], &mut out),
            Err(crate::Error::BufferLength {
                expected: 12,
                actual: 11,
                ..
            })
        ));
        assert!(matches!(
            filter.apply(&[0.0; 12], &mut [0.0; 13]),
            Err(crate::Error::BufferLength {
                expected: 12,
                actual: 13,
                ..
            })
        ));
    }

    #[test]
    fn bad_params_are_errors_naming_the_value() {
        let p = WhiteningParams::paper();
        assert_eq!(
            p.with_cutoff(0.0).check(),
            Err(WhiteningParamsError::Cutoff(0.0))
        );
        assert!(matches!(
            p.with_cutoff(f32::NAN).check(),
            Err(WhiteningParamsError::Cutoff(_))
        ));
        assert_eq!(
            p.with_cutoff(0.6).check(),
            Err(WhiteningParamsError::CutoffAboveNyquist(0.6))
        );
        assert_eq!(
            p.with_steepness(-1.0).check(),
            Err(WhiteningParamsError::Steepness(-1.0))
        );
        assert_eq!(
            p.with_steepness(f32::INFINITY).check(),
            Err(WhiteningParamsError::Steepness(f32::INFINITY))
        );
        assert!(matches!(
            p.plan(0, 5),
            Err(crate::Error::WhiteningParams(
                WhiteningParamsError::EmptyImage {
                    width: 0,
                    height: 5
                }
            ))
        ));
        assert_eq!(
            p.with_cutoff(0.5).check().map(|v| v.params()),
            Ok(p.with_cutoff(0.5))
        );
    }
}
