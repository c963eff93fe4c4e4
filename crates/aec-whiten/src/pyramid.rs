//! Gaussian pyramid reduction with MATLAB `impyramid(A, 'reduce')` semantics (section 2.3:
//! the coarse window is "down-sampled by a factor of 4 via a Gaussian pyramid").
//!
//! One reduction filters with the separable 5-tap kernel `[1, 4, 6, 4, 1] / 16` (Burt and
//! Adelson's `a = 0.375`) and keeps every second pixel, starting with the first:
//!
//! ```text
//! out[i] = sum_{d=-2..=2} w[d] in[mirror(2 i + d)],   i = 0 .. ceil(N / 2)
//! ```
//!
//! in both directions, so a `W x H` image becomes `ceil(W/2) x ceil(H/2)`.
//!
//! # Border rule
//!
//! Half-sample symmetric, as MATLAB's `imresize` (which `impyramid` calls): `in[-1] = in[0]`,
//! `in[-2] = in[1]`, `in[N] = in[N-1]`, `in[N+1] = in[N-2]`.
//!
//! # Geometry
//!
//! Output pixel `i` is centred on input pixel `2i`, i.e. at input coordinate `2i + 0.5`, not at
//! the centre `2i + 1` of the pair it replaces. After two reductions reduced pixel `j` sits at
//! input coordinate `4j + 0.5`: the reduced grid is shifted by 1.5 input pixels towards the
//! top-left with respect to the block centres. This is what MATLAB does and what the paper's
//! code inherits; we keep it.

use crate::error::{Result, check_len};

const W0: f32 = 1.0 / 16.0;
const W1: f32 = 4.0 / 16.0;
const W2: f32 = 6.0 / 16.0;

/// Side of a reduced image: `ceil(n / 2)`.
pub const fn reduced_len(n: usize) -> usize {
    n.div_ceil(2)
}

/// Half-sample symmetric index into `0..n` (`n >= 1`).
fn mirror(i: isize, n: usize) -> usize {
    let n = n as isize;
    let m = i.rem_euclid(2 * n);
    (if m < n { m } else { 2 * n - 1 - m }) as usize
}

/// Reduces the row-major `width x height` image `input` once into `output`
/// (`ceil(width/2) x ceil(height/2)`), allocation-free.
///
/// `scratch` is one filtered row: exactly `width` elements.
///
/// # Errors
/// [`Error::BufferLength`](crate::Error::BufferLength) if a buffer has the wrong length.
pub fn reduce_into(
    input: &[f32],
    width: usize,
    height: usize,
    output: &mut [f32],
    scratch: &mut [f32],
) -> Result<()> {
    check_len("reduce input", width * height, input.len())?;
    check_len(
        "reduce output",
        reduced_len(width) * reduced_len(height),
        output.len(),
    )?;
    check_len("reduce scratch", width, scratch.len())?;
    reduce_strided(input, 0, width, width, height, output, scratch);
    Ok(())
}

/// Reduces the row-major `width x height` image `input` once, returning the reduced image and
/// its size. Allocates the result; see [`reduce_into`] for the allocation-free variant.
///
/// # Errors
/// [`Error::BufferLength`](crate::Error::BufferLength) if `input` does not have
/// `width * height` elements.
pub fn reduce(input: &[f32], width: usize, height: usize) -> Result<(Vec<f32>, usize, usize)> {
    let (rw, rh) = (reduced_len(width), reduced_len(height));
    let mut output = vec![0.0; rw * rh];
    let mut scratch = vec![0.0; width];
    reduce_into(input, width, height, &mut output, &mut scratch)?;
    Ok((output, rw, rh))
}

/// Reduces the `width x height` sub-image of `input` that starts at `offset` with row stride
/// `stride` into the contiguous `output`. Lengths are the caller's invariant.
pub(crate) fn reduce_strided(
    input: &[f32],
    offset: usize,
    stride: usize,
    width: usize,
    height: usize,
    output: &mut [f32],
    line: &mut [f32],
) {
    if width == 0 || height == 0 {
        return;
    }
    let out_width = reduced_len(width);
    let row = |y: usize| &input[offset + y * stride..offset + y * stride + width];
    for (i, out_row) in output.chunks_exact_mut(out_width).enumerate() {
        let c = 2 * i as isize;
        let r = [-2, -1, 0, 1, 2].map(|d| row(mirror(c + d, height)));
        let taps = r[0].iter().zip(r[1]).zip(r[2]).zip(r[3]).zip(r[4]);
        for (l, ((((&a, &b), &c), &d), &e)) in line.iter_mut().zip(taps) {
            *l = W0 * (a + e) + W1 * (b + d) + W2 * c;
        }
        let tap = |c: usize| {
            let c = c as isize;
            let at = |d: isize| line[mirror(c + d, width)];
            W0 * (at(-2) + at(2)) + W1 * (at(-1) + at(1)) + W2 * at(0)
        };
        // Outputs 1..end have all five taps inside the row and need no mirroring.
        let end = out_width.min(width.saturating_sub(1) / 2).max(1);
        out_row[0] = tap(0);
        for (o, t) in out_row[1..end].iter_mut().zip(line.windows(5).step_by(2)) {
            *o = W0 * (t[0] + t[4]) + W1 * (t[1] + t[3]) + W2 * t[2];
        }
        for (j, o) in out_row.iter_mut().enumerate().skip(end) {
            *o = tap(2 * j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Direct 5 x 5 reference with explicit mirroring.
    fn naive(input: &[f32], w: usize, h: usize) -> Vec<f32> {
        let k = [W0, W1, W2, W1, W0];
        let (rw, rh) = (reduced_len(w), reduced_len(h));
        let mut out = vec![0.0; rw * rh];
        for i in 0..rh {
            for j in 0..rw {
                let mut s = 0.0;
                for (dy, ky) in k.iter().enumerate() {
                    for (dx, kx) in k.iter().enumerate() {
                        let y = mirror(2 * i as isize + dy as isize - 2, h);
                        let x = mirror(2 * j as isize + dx as isize - 2, w);
                        s += ky * kx * input[y * w + x];
                    }
                }
                out[i * rw + j] = s;
            }
        }
        out
    }

    #[test]
    fn mirror_is_half_sample_symmetric() {
        let got: Vec<usize> = (-4..8).map(|i| mirror(i, 4)).collect();
        assert_eq!(got, [3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0]);
        assert_eq!(mirror(-2, 1), 0);
        assert_eq!(mirror(5, 1), 0);
    }

    #[test]
    fn hand_checked_ramp() {
        // [0, 1, 2, 3]: out[0] = (x1 + 4 x0 + 6 x0 + 4 x1 + x2) / 16 = 7/16,
        // out[1] = (x0 + 4 x1 + 6 x2 + 4 x3 + x3) / 16 = 31/16.
        let (out, w, h) = reduce(&[0.0, 1.0, 2.0, 3.0], 4, 1).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(out, [7.0 / 16.0, 31.0 / 16.0]);
    }

    #[test]
    fn halves_the_size() {
        for (w, h, rw, rh) in [
            (128, 128, 64, 64),
            (64, 64, 32, 32),
            (5, 3, 3, 2),
            (1, 1, 1, 1),
        ] {
            let (out, ow, oh) = reduce(&vec![0.0; w * h], w, h).unwrap();
            assert_eq!((ow, oh, out.len()), (rw, rh, rw * rh));
        }
    }

    #[test]
    fn wrong_lengths_are_errors() {
        let mut out = [0.0; 4];
        let mut line = [0.0; 4];
        assert!(reduce_into(&[0.0; 15], 4, 4, &mut out, &mut line).is_err());
        assert!(reduce_into(&[0.0; 16], 4, 4, &mut [0.0; 3], &mut line).is_err());
        assert!(reduce_into(&[0.0; 16], 4, 4, &mut out, &mut [0.0; 3]).is_err());
        assert!(reduce_into(&[0.0; 16], 4, 4, &mut out, &mut line).is_ok());
    }

    proptest! {
        #[test]
        fn keeps_a_constant_image_constant(w in 1usize..40, h in 1usize..40, c in -1e3f32..1e3) {
            let (out, _, _) = reduce(&vec![c; w * h], w, h).unwrap();
            for v in out {
                prop_assert!((v - c).abs() <= 1e-6 * c.abs().max(1.0));
            }
        }

        #[test]
        fn fast_path_matches_the_direct_5x5_reference(
            (w, h, img) in (1usize..24, 1usize..24).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(-1.0f32..1.0, w * h))
            })
        ) {
            let (out, _, _) = reduce(&img, w, h).unwrap();
            for (a, b) in out.iter().zip(naive(&img, w, h)) {
                prop_assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }
}
