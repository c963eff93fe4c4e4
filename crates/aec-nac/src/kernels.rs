//! The f32 inner loops of a step, written so that the compiler vectorises them on any target
//! (independent lanes, fixed reduction order, no fused multiply-add) and so that the result is the
//! same bit pattern on every machine and build.
//!
//! The two reductions also have an AVX2-width version, run at the [`Level`] detected once per
//! process (see aec-simd): the dot product a pulp kernel, the fused actor row hand-written
//! intrinsics (its pulp version ran more instructions). Each lane does the same IEEE operations
//! in the same order whatever the vector width (16 independent accumulators, a fixed final tree,
//! separate multiply and add), so every path gives the same bits; a test checks it on every
//! level this CPU runs.

use aec_simd::Level;
use pulp::{Simd, WithSimd};

/// Number of independent accumulators (lanes) of the reductions.
const LANES: usize = 16;

/// Sums the lanes in a fixed tree order.
#[inline(always)]
fn reduce(acc: [f32; LANES]) -> f32 {
    let mut half = [0.0f32; LANES / 2];
    for i in 0..LANES / 2 {
        half[i] = acc[i] + acc[i + LANES / 2];
    }
    let mut quarter = [0.0f32; LANES / 4];
    for i in 0..LANES / 4 {
        quarter[i] = half[i] + half[i + LANES / 4];
    }
    (quarter[0] + quarter[2]) + (quarter[1] + quarter[3])
}

/// `<a, b>` over the common length.
#[inline]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    dot_at(Level::detected(), a, b)
}

/// [`dot`] at `level`.
#[inline]
fn dot_at(level: Level, a: &[f32], b: &[f32]) -> f32 {
    match level {
        Level::Portable => dot_portable(a, b),
        _ => level.vectorize(Dot { a, b }),
    }
}

/// The portable body of [`dot`].
#[inline(always)]
fn dot_portable(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a_chunks, a_tail) = a[..n].as_chunks::<LANES>();
    let (b_chunks, b_tail) = b[..n].as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (x, y) in a_chunks.iter().zip(b_chunks) {
        for i in 0..LANES {
            acc[i] += x[i] * y[i];
        }
    }
    let tail: f32 = a_tail.iter().zip(b_tail).map(|(x, y)| x * y).sum();
    reduce(acc) + tail
}

/// `y += alpha x` over the common length.
#[inline]
pub(crate) fn axpy(y: &mut [f32], alpha: f32, x: &[f32]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// One row of the fused actor update and the next logit: `w += g s_old` (eq. 13, with the
/// scalar `g` already holding `beta (delta - zeta^T w) (onehot - pi) / T` for this row), then
/// `theta = keep theta + eta w` (eq. 14; `keep = 1 - eta lambda` with the actor weight decay
/// `lambda`, so `keep = 1` is eq. 14 exactly), and returns `<theta, s_new>` (eq. 11's `z` for the next action).
#[inline]
pub(crate) fn advantage_actor_row(
    w: &mut [f32],
    theta: &mut [f32],
    s_old: &[f32],
    s_new: &[f32],
    g: f32,
    eta: f32,
    keep: f32,
) -> f32 {
    advantage_actor_row_at(Level::detected(), w, theta, s_old, s_new, g, eta, keep)
}

/// The portable body of [`advantage_actor_row`].
#[inline(always)]
fn advantage_actor_row_portable(
    w: &mut [f32],
    theta: &mut [f32],
    s_old: &[f32],
    s_new: &[f32],
    g: f32,
    eta: f32,
    keep: f32,
) -> f32 {
    let n = w.len().min(theta.len()).min(s_old.len()).min(s_new.len());
    let (w_chunks, w_tail) = w[..n].as_chunks_mut::<LANES>();
    let (theta_chunks, theta_tail) = theta[..n].as_chunks_mut::<LANES>();
    let (old_chunks, old_tail) = s_old[..n].as_chunks::<LANES>();
    let (new_chunks, new_tail) = s_new[..n].as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (((wb, tb), ob), nb) in w_chunks
        .iter_mut()
        .zip(theta_chunks.iter_mut())
        .zip(old_chunks)
        .zip(new_chunks)
    {
        let (mut wv, mut tv) = (*wb, *tb);
        for i in 0..LANES {
            wv[i] += g * ob[i];
            tv[i] = tv[i] * keep + eta * wv[i];
            acc[i] += tv[i] * nb[i];
        }
        (*wb, *tb) = (wv, tv);
    }
    reduce(acc) + advantage_actor_row_scalar(w_tail, theta_tail, old_tail, new_tail, g, eta, keep)
}

/// [`advantage_actor_row`] one element at a time: the tail after the vector chunks of every
/// level, its sum in element order.
#[inline(always)]
fn advantage_actor_row_scalar(
    w: &mut [f32],
    theta: &mut [f32],
    s_old: &[f32],
    s_new: &[f32],
    g: f32,
    eta: f32,
    keep: f32,
) -> f32 {
    let mut sum = 0.0f32;
    for (((wi, ti), oi), ni) in w.iter_mut().zip(theta.iter_mut()).zip(s_old).zip(s_new) {
        *wi += g * oi;
        *ti = *ti * keep + eta * *wi;
        sum += *ti * ni;
    }
    sum
}

/// The pulp kernel of [`dot`]: the portable code's 16 accumulators are `16 / lanes` vectors,
/// with the same separate multiply and add per lane, the same final tree and the same scalar
/// tail, hence the same bits.
struct Dot<'a> {
    a: &'a [f32],
    b: &'a [f32],
}

impl WithSimd for Dot<'_> {
    type Output = f32;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> f32 {
        let n = self.a.len().min(self.b.len());
        let (a_chunks, a_tail) = self.a[..n].as_chunks::<LANES>();
        let (b_chunks, b_tail) = self.b[..n].as_chunks::<LANES>();
        let mut acc = [simd.splat_f32s(0.0); LANES];
        let acc = &mut acc[..LANES / S::F32_LANES];
        for (x, y) in a_chunks.iter().zip(b_chunks) {
            let (x, _) = S::as_simd_f32s(x);
            let (y, _) = S::as_simd_f32s(y);
            for ((acc, &x), &y) in acc.iter_mut().zip(x).zip(y) {
                *acc = simd.add_f32s(*acc, simd.mul_f32s(x, y));
            }
        }
        let tail: f32 = a_tail.iter().zip(b_tail).map(|(x, y)| x * y).sum();
        reduce(spill::<S>(acc)) + tail
    }
}

/// The vector accumulators of a pulp kernel in the portable layout (vector `j` holds lanes
/// `j * lanes..`).
#[inline(always)]
fn spill<S: Simd>(acc: &[S::f32s]) -> [f32; LANES] {
    let mut lanes = [0.0f32; LANES];
    S::as_mut_simd_f32s(&mut lanes).0.copy_from_slice(acc);
    lanes
}

/// [`advantage_actor_row`] with the kernels of `level` (the portable ones for a level this CPU
/// does not run).
#[inline]
#[allow(clippy::too_many_arguments)]
fn advantage_actor_row_at(
    level: Level,
    w: &mut [f32],
    theta: &mut [f32],
    s_old: &[f32],
    s_new: &[f32],
    g: f32,
    eta: f32,
    keep: f32,
) -> f32 {
    match level {
        // SAFETY: the level, hence AVX2, runs on this CPU (checked in the guard).
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 | Level::Avx512 if level.runs_here() => unsafe {
            x86::advantage_actor_row_avx2(w, theta, s_old, s_new, g, eta, keep)
        },
        _ => advantage_actor_row_portable(w, theta, s_old, s_new, g, eta, keep),
    }
}

/// The AVX2 version of [`advantage_actor_row`], hand-written: lanes `0..8` and `8..16` of the
/// portable code's 16 accumulators are two 256-bit registers, with the same separate multiply
/// and add per lane, the same final tree and the same scalar tail, hence the same bits. A pulp
/// version (the same operations through `Level::vectorize`) gave the same bits but ran ~10 %
/// more instructions per row (callgrind, bench profile, 1200 features: 1764 against 1608; one
/// more instruction per 16 values and a longer entry), so this one stays.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };

    use super::{LANES, advantage_actor_row_scalar, reduce};

    /// Spills two 8-lane accumulators into the portable layout.
    #[target_feature(enable = "avx2")]
    fn spill(lo: __m256, hi: __m256) -> [f32; LANES] {
        let mut acc = [0.0f32; LANES];
        let (first, second) = acc.split_at_mut(8);
        // SAFETY: each half holds exactly 8 f32 (unaligned stores are allowed).
        unsafe {
            _mm256_storeu_ps(first.as_mut_ptr(), lo);
            _mm256_storeu_ps(second.as_mut_ptr(), hi);
        }
        acc
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn advantage_actor_row_avx2(
        w: &mut [f32],
        theta: &mut [f32],
        s_old: &[f32],
        s_new: &[f32],
        g: f32,
        eta: f32,
        keep: f32,
    ) -> f32 {
        let n = w.len().min(theta.len()).min(s_old.len()).min(s_new.len());
        let (w_chunks, w_tail) = w[..n].as_chunks_mut::<LANES>();
        let (theta_chunks, theta_tail) = theta[..n].as_chunks_mut::<LANES>();
        let (old_chunks, old_tail) = s_old[..n].as_chunks::<LANES>();
        let (new_chunks, new_tail) = s_new[..n].as_chunks::<LANES>();
        let (gv, etav, keepv) = (_mm256_set1_ps(g), _mm256_set1_ps(eta), _mm256_set1_ps(keep));
        let mut acc = [_mm256_setzero_ps(), _mm256_setzero_ps()];
        for (((wb, tb), ob), nb) in w_chunks
            .iter_mut()
            .zip(theta_chunks.iter_mut())
            .zip(old_chunks)
            .zip(new_chunks)
        {
            for (half, acc) in acc.iter_mut().enumerate() {
                let k = 8 * half;
                // SAFETY: every chunk holds exactly 16 f32; `k + 8 <= 16`. Unaligned loads and
                // stores are allowed, and `wb`, `tb` are distinct `&mut` chunks.
                unsafe {
                    let wp = wb.as_mut_ptr().add(k);
                    let tp = tb.as_mut_ptr().add(k);
                    let wv = _mm256_add_ps(
                        _mm256_loadu_ps(wp),
                        _mm256_mul_ps(gv, _mm256_loadu_ps(ob.as_ptr().add(k))),
                    );
                    _mm256_storeu_ps(wp, wv);
                    let tv = _mm256_add_ps(
                        _mm256_mul_ps(_mm256_loadu_ps(tp), keepv),
                        _mm256_mul_ps(etav, wv),
                    );
                    _mm256_storeu_ps(tp, tv);
                    *acc =
                        _mm256_add_ps(*acc, _mm256_mul_ps(tv, _mm256_loadu_ps(nb.as_ptr().add(k))));
                }
            }
        }
        reduce(spill(acc[0], acc[1]))
            + advantage_actor_row_scalar(w_tail, theta_tail, old_tail, new_tail, g, eta, keep)
    }
}

/// Index of the first largest value (ties go to the lowest index; NaN never wins).
#[inline]
pub(crate) fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    let mut best_value = f32::NEG_INFINITY;
    for (i, &v) in values.iter().enumerate() {
        if v > best_value {
            best = i;
            best_value = v;
        }
    }
    best
}

/// Probabilities below this are set to exactly zero (see [`softmax_in_place`]).
pub(crate) const PROBABILITY_FLOOR: f32 = 1e-20;

/// Turns logits `z` into the softmax probabilities of eq. 11, in place:
/// `pi_a = exp(z_a / T) / sum_n exp(z_n / T)`, computed as `exp((z_a - max z) / T)` for range
/// safety.
///
/// Probabilities below [`PROBABILITY_FLOOR`] (1e-20) become exactly 0. An `f32` uniform draw
/// cannot pick such an action anyway (its resolution is 2^-24), and in eq. 12 they only change
/// `onehot - pi` by less than 1e-20; but left in, a near-deterministic policy fills the
/// natural-gradient update with subnormal products, which are about ten times slower on x86.
#[inline]
pub(crate) fn softmax_in_place(z: &mut [f32], inv_temperature: f32) {
    // exp(-46) < 1e-20: such terms are flushed below whatever the sum is (it is >= 1).
    const SMALLEST_EXPONENT: f32 = -46.0;
    let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for v in z.iter_mut() {
        let x = (*v - max) * inv_temperature;
        *v = if x < SMALLEST_EXPONENT { 0.0 } else { x.exp() };
        sum += *v;
    }
    let inv_sum = 1.0 / sum;
    for v in z.iter_mut() {
        *v *= inv_sum;
        if *v < PROBABILITY_FLOOR {
            *v = 0.0;
        }
    }
}

/// Draws an index from the probabilities `p` with one uniform number `u` in `[0, 1)`: the first
/// index whose cumulative probability exceeds `u` (the last index if rounding leaves `u` above
/// the total).
#[inline]
pub(crate) fn sample_index(p: &[f32], u: f32) -> usize {
    let mut cumulative = 0.0f32;
    for (i, &pi) in p.iter().enumerate() {
        cumulative += pi;
        if u < cumulative {
            return i;
        }
    }
    p.len().saturating_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_dot(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
    }

    #[test]
    fn dot_matches_naive_for_all_tail_lengths() {
        for n in 0..70 {
            let a: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos()).collect();
            let got = dot(&a, &b) as f64;
            assert!((got - naive_dot(&a, &b)).abs() < 1e-5, "n = {n}");
        }
    }

    /// Every level this CPU runs gives the same bits as the portable code.
    #[test]
    fn every_level_is_bit_identical_to_the_portable_code() {
        for level in aec_simd::levels_in_test("every_level_is_bit_identical_to_the_portable_code") {
            for n in [1usize, 7, 16, 33, 1200] {
                let a: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 1e-3).collect();
                let b: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos()).collect();
                let d = dot_at(level, &a, &b);
                assert_eq!(d.to_bits(), dot_portable(&a, &b).to_bits(), "{level}");
                let (mut w1, mut t1) = (b.clone(), a.clone());
                let (mut w2, mut t2) = (b.clone(), a.clone());
                let z1 = advantage_actor_row_at(level, &mut w1, &mut t1, &a, &b, 0.3, 0.4, 0.99);
                let z2 = advantage_actor_row_portable(&mut w2, &mut t2, &a, &b, 0.3, 0.4, 0.99);
                assert_eq!(z1.to_bits(), z2.to_bits(), "{level}");
                assert_eq!(w1, w2, "{level}");
                assert_eq!(t1, t2, "{level}");
            }
        }
    }

    #[test]
    fn fused_row_matches_separate_updates() {
        for n in [1usize, 15, 16, 17, 40, 1200] {
            let s_old: Vec<f32> = (0..n).map(|i| (i as f32 * 0.3).sin()).collect();
            let s_new: Vec<f32> = (0..n).map(|i| (i as f32 * 0.7).cos()).collect();
            let mut w: Vec<f32> = (0..n).map(|i| (i as f32 * 0.2).cos() * 0.1).collect();
            let mut theta: Vec<f32> = (0..n).map(|i| (i as f32 * 0.5).sin() * 0.1).collect();
            let (mut w_ref, mut theta_ref) = (w.clone(), theta.clone());
            let (g, eta) = (0.3f32, 0.4f32);
            let z = advantage_actor_row(&mut w, &mut theta, &s_old, &s_new, g, eta, 1.0);
            axpy(&mut w_ref, g, &s_old);
            axpy(&mut theta_ref, eta, &w_ref);
            assert_eq!(w, w_ref);
            assert_eq!(theta, theta_ref);
            assert!((z as f64 - naive_dot(&theta_ref, &s_new)).abs() < 1e-4);
        }
    }

    #[test]
    fn weight_decay_shrinks_theta_before_adding_eta_w() {
        let n = 40;
        let s: Vec<f32> = (0..n).map(|i| (i as f32 * 0.3).sin()).collect();
        let mut w = vec![0.0f32; n];
        let mut theta: Vec<f32> = (0..n).map(|i| (i as f32 * 0.5).cos()).collect();
        let expected: Vec<f32> = theta.iter().map(|t| t * 0.9).collect();
        // g = 0 leaves w at zero, so theta only decays.
        let z = advantage_actor_row(&mut w, &mut theta, &s, &s, 0.0, 0.4, 0.9);
        assert_eq!(theta, expected);
        assert!((z as f64 - naive_dot(&expected, &s)).abs() < 1e-4);
    }

    #[test]
    fn softmax_sums_to_one_and_survives_huge_logits() {
        let mut z = [1000.0f32, 999.0, -1000.0];
        softmax_in_place(&mut z, 1.0);
        assert!((z.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(z[0] > z[1] && z[2] == 0.0);
    }

    #[test]
    fn softmax_never_returns_subnormal_or_tiny_probabilities() {
        for gap in [10.0f32, 40.0, 45.0, 46.5, 50.0, 87.0, 104.0, 200.0] {
            let mut z = [0.0f32, -gap, -gap / 2.0];
            softmax_in_place(&mut z, 1.0);
            assert!(
                z.iter().all(|&p| p == 0.0 || p >= PROBABILITY_FLOOR),
                "{z:?}"
            );
            assert!(z.iter().all(|p| !p.is_subnormal()));
            assert!((z.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn sampling_and_argmax_edges() {
        let p = [0.25f32, 0.0, 0.75];
        assert_eq!(sample_index(&p, 0.0), 0);
        assert_eq!(sample_index(&p, 0.2499), 0);
        assert_eq!(sample_index(&p, 0.25), 2);
        assert_eq!(sample_index(&p, 0.999_999_9), 2);
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
        assert_eq!(argmax(&[f32::NAN, 0.5]), 1);
    }
}
