//! The f32 inner loops of a step, written so that the compiler vectorises them on any target
//! (independent lanes, fixed reduction order, no fused multiply-add) and so that the result is the
//! same bit pattern on every machine and build.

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
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f32; LANES];
    let ca = a.chunks_exact(LANES);
    let cb = b.chunks_exact(LANES);
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..LANES {
            acc[i] += x[i] * y[i];
        }
    }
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
/// `theta += eta w` (eq. 14), and returns `<theta, s_new>` (eq. 11's `z` for the next action).
#[inline]
pub(crate) fn advantage_actor_row(
    w: &mut [f32],
    theta: &mut [f32],
    s_old: &[f32],
    s_new: &[f32],
    g: f32,
    eta: f32,
) -> f32 {
    let n = w.len().min(theta.len()).min(s_old.len()).min(s_new.len());
    let split = n - n % LANES;
    let (w, w_tail) = w[..n].split_at_mut(split);
    let (theta, theta_tail) = theta[..n].split_at_mut(split);
    let (s_old, s_old_tail) = s_old[..n].split_at(split);
    let (s_new, s_new_tail) = s_new[..n].split_at(split);
    let mut acc = [0.0f32; LANES];
    for (((wb, tb), ob), nb) in w
        .chunks_exact_mut(LANES)
        .zip(theta.chunks_exact_mut(LANES))
        .zip(s_old.chunks_exact(LANES))
        .zip(s_new.chunks_exact(LANES))
    {
        for i in 0..LANES {
            wb[i] += g * ob[i];
            tb[i] += eta * wb[i];
            acc[i] += tb[i] * nb[i];
        }
    }
    let mut tail = 0.0f32;
    for (((wi, ti), oi), ni) in w_tail
        .iter_mut()
        .zip(theta_tail.iter_mut())
        .zip(s_old_tail)
        .zip(s_new_tail)
    {
        *wi += g * oi;
        *ti += eta * *wi;
        tail += *ti * ni;
    }
    reduce(acc) + tail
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

/// Turns logits `z` into the softmax probabilities of eq. 11, in place:
/// `pi_a = exp(z_a / T) / sum_n exp(z_n / T)`, computed as `exp((z_a - max z) / T)` for range
/// safety.
#[inline]
pub(crate) fn softmax_in_place(z: &mut [f32], inv_temperature: f32) {
    let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for v in z.iter_mut() {
        *v = ((*v - max) * inv_temperature).exp();
        sum += *v;
    }
    let inv_sum = 1.0 / sum;
    for v in z.iter_mut() {
        *v *= inv_sum;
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

    #[test]
    fn fused_row_matches_separate_updates() {
        for n in [1usize, 15, 16, 17, 40, 1200] {
            let s_old: Vec<f32> = (0..n).map(|i| (i as f32 * 0.3).sin()).collect();
            let s_new: Vec<f32> = (0..n).map(|i| (i as f32 * 0.7).cos()).collect();
            let mut w: Vec<f32> = (0..n).map(|i| (i as f32 * 0.2).cos() * 0.1).collect();
            let mut theta: Vec<f32> = (0..n).map(|i| (i as f32 * 0.5).sin() * 0.1).collect();
            let (mut w_ref, mut theta_ref) = (w.clone(), theta.clone());
            let (g, eta) = (0.3f32, 0.4f32);
            let z = advantage_actor_row(&mut w, &mut theta, &s_old, &s_new, g, eta);
            axpy(&mut w_ref, g, &s_old);
            axpy(&mut theta_ref, eta, &w_ref);
            assert_eq!(w, w_ref);
            assert_eq!(theta, theta_ref);
            assert!((z as f64 - naive_dot(&theta_ref, &s_new)).abs() < 1e-4);
        }
    }

    #[test]
    fn softmax_sums_to_one_and_survives_huge_logits() {
        let mut z = [1000.0f32, 999.0, -1000.0];
        softmax_in_place(&mut z, 1.0);
        assert!((z.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(z[0] > z[1] && z[2] == 0.0);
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
