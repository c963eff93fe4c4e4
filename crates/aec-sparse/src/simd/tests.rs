//! Every kernel of every SIMD level this CPU runs against the portable one (or an `f64`
//! reference).

use super::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
}

/// The kernels of every SIMD level this CPU runs; the tests below compare each with the
/// portable ones. The levels it cannot run are reported on stderr under the test's name.
fn simd_levels(test: &str) -> Vec<Kernels> {
    aec_simd::levels_in_test(test)
        .into_iter()
        .filter(|&l| l != Level::Portable)
        .filter_map(Kernels::new)
        .collect()
}

/// Every level up to the detected one is tested here (the detection itself is tested in
/// aec-simd), and the coder takes the detected one.
#[test]
fn every_detected_level_is_tested() {
    let levels: Vec<Level> = simd_levels("every_detected_level_is_tested")
        .into_iter()
        .map(Kernels::level)
        .collect();
    let expected: Vec<Level> = Level::ALL[1..]
        .iter()
        .copied()
        .filter(|&l| l <= Level::detected())
        .collect();
    assert_eq!(levels, expected);
    assert_eq!(Kernels::detected().level(), Level::detected());
}

/// The SIMD and scalar paths (argmax, fused update + argmax, axpy, scaling) agree on every
/// length around the block sizes (masked tails, the two-accumulator merge) and on ties
/// (first index wins in both).
#[test]
fn simd_matches_scalar() {
    for simd in simd_levels("simd_matches_scalar") {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in (1..100).chain([255, 256, 257, 600, 601, 800]) {
            for _ in 0..20 {
                let c = random_vec(&mut rng, n);
                let g = random_vec(&mut rng, n);
                let a = rng.random_range(-2.0f32..2.0);
                assert_eq!(
                    simd.argmax_abs(&c),
                    Kernels::PORTABLE.argmax_abs(&c),
                    "argmax n={n}"
                );

                let (mut c1, mut c2) = (c.clone(), c.clone());
                let i1 = simd.sub_scaled_argmax_abs(&mut c1, a, &g);
                let i2 = Kernels::PORTABLE.sub_scaled_argmax_abs(&mut c2, a, &g);
                for (x, y) in c1.iter().zip(&c2) {
                    assert!((x - y).abs() <= 1e-6 * (1.0 + y.abs()), "update n={n}");
                }
                // FMA vs separate rounding may reorder a genuine near-tie only.
                if i1 != i2 {
                    assert!((c2[i1].abs() - c2[i2].abs()).abs() <= 1e-6, "argmax n={n}");
                }

                // One fused multiply-add per value on every SIMD path: the bits of `mul_add`.
                let mut y1 = c.clone();
                simd.axpy(&mut y1, a, &g);
                let fused: Vec<f32> = c.iter().zip(&g).map(|(&y, &x)| a.mul_add(x, y)).collect();
                assert_eq!(y1, fused, "axpy n={n}");

                // One rounded product per value on every path: the same bits.
                let (mut s1, mut s2) = (c.clone(), c.clone());
                simd.scale(&mut s1, a);
                Kernels::PORTABLE.scale(&mut s2, a);
                assert_eq!(s1, s2, "scale n={n}");
            }
        }
    }
}

/// The pair pursuit kernel gives the bits and indices of two single calls (so pairing patches
/// cannot change the code); lengths around the block sizes.
#[test]
fn paired_pursuit_matches_single() {
    let levels = simd_levels("paired_pursuit_matches_single");
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for n in (1..70).chain([255, 256, 257, 600, 601]) {
        for _ in 0..10 {
            let (c0, c1) = (random_vec(&mut rng, n), random_vec(&mut rng, n));
            let (g0, g1) = (random_vec(&mut rng, n), random_vec(&mut rng, n));
            let (a0, a1) = (
                rng.random_range(-2.0f32..2.0),
                rng.random_range(-2.0f32..2.0),
            );
            for isa in levels.iter().copied().chain([Kernels::PORTABLE]) {
                let (mut p0, mut p1) = (c0.clone(), c1.clone());
                let (i0, i1) = isa.sub_scaled_argmax_abs2(&mut p0, a0, &g0, &mut p1, a1, &g1);
                let (mut s0, mut s1) = (c0.clone(), c1.clone());
                assert_eq!(i0, isa.sub_scaled_argmax_abs(&mut s0, a0, &g0), "n={n}");
                assert_eq!(i1, isa.sub_scaled_argmax_abs(&mut s1, a1, &g1), "n={n}");
                assert_eq!(p0, s0);
                assert_eq!(p1, s1);
            }
        }
    }
}

/// The register-blocked sparse combinations (residual of a patch, eq. 7 on one atom, a sparse
/// sum of columns) agree with the scalar ones on lengths around the 8- and 16-lane vectors and
/// the 96- and 256-value blocks.
#[test]
fn sparse_combinations_match_scalar() {
    for simd in simd_levels("sparse_combinations_match_scalar") {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for n in [1usize, 5, 16, 17, 64, 255, 256, 257, 300, 512, 600] {
            let k = 12;
            let dict = random_vec(&mut rng, n * k);
            for terms in [0usize, 1, 3, 10] {
                let atoms: Vec<usize> = (0..terms).map(|_| rng.random_range(0..k)).collect();
                let coefs = random_vec(&mut rng, terms);
                let x = random_vec(&mut rng, n);
                let (mut r1, mut r2) = (vec![0.0; n], vec![0.0; n]);
                let (rr1, xx1) = simd.residual(&mut r1, &x, &dict, &atoms, &coefs);
                let (rr2, xx2) = Kernels::PORTABLE.residual(&mut r2, &x, &dict, &atoms, &coefs);
                for (a, b) in r1.iter().zip(&r2) {
                    assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "residual n={n}");
                }
                assert!((rr1 - rr2).abs() <= 1e-5 * rr2.max(1.0), "|r|^2 n={n}");
                assert!((xx1 - xx2).abs() <= 1e-5 * xx2.max(1.0), "|x|^2 n={n}");

                let entries: Vec<(usize, f32)> = atoms.iter().copied().zip(coefs.clone()).collect();
                let (mut d1, mut d2) = (x.clone(), x.clone());
                let q1 = simd.update_atom(&mut d1, 0.7, &entries, &dict);
                let q2 = Kernels::PORTABLE.update_atom(&mut d2, 0.7, &entries, &dict);
                for (a, b) in d1.iter().zip(&d2) {
                    assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "update n={n}");
                }
                assert!((q1 - q2).abs() <= 1e-5 * q2.max(1.0), "|d|^2 n={n}");

                // Garbage in `out` must not leak in (the sum starts from zero).
                let (mut o1, mut o2) = (vec![f32::NAN; n], vec![f32::NAN; n]);
                simd.sparse_sum(&mut o1, &entries, &dict);
                Kernels::PORTABLE.sparse_sum(&mut o2, &entries, &dict);
                for (a, b) in o1.iter().zip(&o2) {
                    assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "sparse_sum n={n}");
                }
            }
        }
    }
}

/// The tiled mirror gives the scalar mirror's bits (partial tiles, diagonal tiles).
#[test]
fn mirror_lower_matches_scalar() {
    for simd in simd_levels("mirror_lower_matches_scalar") {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        for p in [1usize, 2, 15, 16, 17, 33, 49, 225] {
            let w = random_vec(&mut rng, p * p);
            let (mut w1, mut w2) = (w.clone(), w.clone());
            simd.mirror_lower(&mut w1, p);
            Kernels::PORTABLE.mirror_lower(&mut w2, p);
            assert_eq!(w1, w2, "p={p}");
            for c in 0..p {
                for r in 0..p {
                    let want = if r < c { w[r * p + c] } else { w[c * p + r] };
                    assert_eq!(w1[c * p + r], want);
                }
            }
        }
    }
}

/// `W = R^T R` by the AVX-512 kernel and by the portable path (faer + mirror) agree with an
/// f64 reference, on shapes around the 4-column blocks and the 16-lane vectors, and both are
/// exactly symmetric.
#[test]
fn rtr_matches_reference() {
    let levels = simd_levels("rtr_matches_reference");
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for n in [1usize, 5, 16, 17, 64, 256, 300] {
        for p in [1usize, 2, 3, 4, 5, 7, 16, 17, 49, 70] {
            let r = random_vec(&mut rng, n * p);
            for isa in levels.iter().copied().chain([Kernels::PORTABLE]) {
                let mut w = vec![f32::NAN; p * p];
                isa.rtr(&mut w, &r, n, p, Par::Seq);
                for i in 0..p {
                    for j in 0..p {
                        let want: f64 = (0..n)
                            .map(|t| f64::from(r[i * n + t]) * f64::from(r[j * n + t]))
                            .sum();
                        let got = w[j * p + i];
                        assert!(
                            (f64::from(got) - want).abs() <= 1e-5 * (1.0 + want.abs()),
                            "{isa:?} n={n} p={p} ({i}, {j}): {got} vs {want}"
                        );
                        assert_eq!(got.to_bits(), w[i * p + j].to_bits());
                    }
                }
            }
        }
    }
}

/// Panel packing and `C = D^T X` of the AVX-512 kernels agree with the portable ones and
/// with a direct f64 product, on shapes around the 32-atom panels, the 16-lane vectors and
/// the 12-patch blocks, with a padded column stride.
#[test]
fn corr_matches_reference() {
    let levels = simd_levels("corr_matches_reference");
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    for (n, k) in [
        (1usize, 1usize),
        (5, 17),
        (16, 32),
        (17, 33),
        (64, 100),
        (256, 600),
    ] {
        let d = random_vec(&mut rng, n * k);
        for pi in 0..k.div_ceil(PANEL) {
            let (mut p1, mut p2) = (vec![f32::NAN; PANEL * n], vec![f32::NAN; PANEL * n]);
            Kernels::PORTABLE.pack_panel(&mut p2, &d, (n, k), pi);
            for &simd in &levels {
                simd.pack_panel(&mut p1, &d, (n, k), pi);
                assert_eq!(p1, p2, "{simd:?} pack n={n} k={k}");
            }
        }
        for p in [1usize, 2, 11, 12, 13, 25, 49] {
            let x = random_vec(&mut rng, n * p);
            let ldc = k.next_multiple_of(16) + 16;
            for isa in levels.iter().copied().chain([Kernels::PORTABLE]) {
                let mut c = vec![f32::NAN; ldc * p];
                let mut panel = vec![0.0; PANEL * n];
                isa.corr((&mut c, ldc), &mut panel, &d, &x, (n, k, p));
                for j in 0..p {
                    for a in 0..k {
                        let want: f64 = (0..n)
                            .map(|i| f64::from(d[a * n + i]) * f64::from(x[j * n + i]))
                            .sum();
                        let got = f64::from(c[j * ldc + a]);
                        assert!(
                            (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                            "{isa:?} n={n} k={k} p={p} ({a}, {j}): {got} vs {want}"
                        );
                    }
                    // Rows k..ldc untouched.
                    assert!(c[j * ldc + k..(j + 1) * ldc].iter().all(|v| v.is_nan()));
                }
            }
        }
    }
}

/// The finiteness test of every path finds a NaN or an infinity at any position (tails
/// around the 8- and 16-lane vectors and the 32- and 64-value chunks) and passes large finite
/// values.
#[test]
fn all_finite_finds_every_bad_value() {
    for simd in simd_levels("all_finite_finds_every_bad_value") {
        for n in [0usize, 1, 15, 16, 17, 63, 64, 65, 200] {
            let x: Vec<f32> = (0..n).map(|i| (i as f32 - 50.0) * 1e36).collect();
            assert!(x.iter().all(|v| v.is_finite()));
            assert!(simd.all_finite(&x) && Kernels::PORTABLE.all_finite(&x));
            for at in 0..n {
                for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                    let mut y = x.clone();
                    y[at] = bad;
                    assert!(!simd.all_finite(&y), "n={n} at={at}");
                    assert!(!Kernels::PORTABLE.all_finite(&y), "n={n} at={at}");
                }
            }
        }
    }
}

/// The tree reduction puts the sum of vector `t` in lane `t`.
#[cfg(target_arch = "x86_64")]
#[test]
fn reduce16_sums_each_vector() {
    if !Level::Avx512.runs_in_test("reduce16_sums_each_vector") {
        return;
    }
    use std::arch::x86_64::*;
    let m: Vec<f32> = (0..256).map(|v| ((v * 37) % 101) as f32).collect();
    let mut out = [0.0f32; 16];
    // SAFETY: avx512f detected above; every load/store covers 16 values inside the arrays.
    unsafe {
        let v: [__m512; 16] = std::array::from_fn(|i| _mm512_loadu_ps(m.as_ptr().add(16 * i)));
        _mm512_storeu_ps(out.as_mut_ptr(), avx512::reduce16(&v));
    }
    for (t, &o) in out.iter().enumerate() {
        assert_eq!(o, m[16 * t..16 * t + 16].iter().sum::<f32>());
    }
}

/// The transposing block combination agrees with the scalar one (partial row and column
/// blocks, blocks at the end of `e`).
#[test]
fn combine_transposed_matches_scalar() {
    for simd in simd_levels("combine_transposed_matches_scalar") {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for k in [1usize, 7, 16, 17, 40, 600] {
            for ld in [k, k.next_multiple_of(16) + 16] {
                for p in [1usize, 5, 16, 17, 49, 225] {
                    for ab in (0..k).step_by(16) {
                        let e = random_vec(&mut rng, ld * p);
                        let vblk = random_vec(&mut rng, (k - ab).min(16) * p);
                        let (mut e1, mut e2) = (e.clone(), e.clone());
                        simd.combine_transposed(&mut e1, (k, ld, p), ab, 0.3, -1.7, &vblk);
                        Kernels::PORTABLE.combine_transposed(
                            &mut e2,
                            (k, ld, p),
                            ab,
                            0.3,
                            -1.7,
                            &vblk,
                        );
                        for (x, y) in e1.iter().zip(&e2) {
                            assert!(
                                (x - y).abs() <= 1e-6 * (1.0 + y.abs()),
                                "k={k} ld={ld} p={p} ab={ab}"
                            );
                        }
                        // Rows outside the block (and the padding rows) are untouched.
                        for (idx, (x, y)) in e1.iter().zip(&e).enumerate() {
                            let row = idx % ld;
                            if row < ab || row >= (ab + 16).min(k) {
                                assert_eq!(x, y);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The two-pass SIMD Gram updates agree with the scalar one and with the definition
/// (partial tiles, an asymmetric input so a missed triangle shows, atoms with 0..3 entries).
#[test]
fn gram_update_matches_scalar() {
    for simd in simd_levels("gram_update_matches_scalar") {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for k in [1usize, 7, 16, 17, 33, 49, 600] {
            for p in [1usize, 5, 49] {
                // E with padded columns (stride ld > k) on odd k.
                let ld = if k % 2 == 1 {
                    k.next_multiple_of(16)
                } else {
                    k
                };
                // G with padded columns (stride ldg > k) unless 3 divides k; the padding rows
                // must stay untouched.
                let ldg = if k % 3 == 0 {
                    k
                } else {
                    k.next_multiple_of(16) + 16
                };
                let g = random_vec(&mut rng, ldg * k);
                let e = random_vec(&mut rng, ld * p);
                let sc = random_vec(&mut rng, k);
                let mut starts = vec![0usize; k + 1];
                let mut entries = Vec::new();
                for a in 0..k {
                    for _ in 0..rng.random_range(0..4usize) {
                        entries.push((rng.random_range(0..p), rng.random_range(-1.0f32..1.0)));
                    }
                    starts[a + 1] = entries.len();
                }
                let code = ByAtom {
                    starts: &starts,
                    entries: &entries,
                };
                let (mut g1, mut g2) = (g.clone(), g.clone());
                let mut w = vec![0.0; k];
                simd.gram_update((&mut g1, ldg), k, &sc, &mut w, (&e, ld), code);
                Kernels::PORTABLE.gram_update((&mut g2, ldg), k, &sc, &mut w, (&e, ld), code);
                for (x, y) in g1.iter().zip(&g2) {
                    assert!((x - y).abs() <= 1e-5 * (1.0 + y.abs()), "k={k} p={p}");
                }
                for (idx, ((x, y), z)) in g1.iter().zip(&g2).zip(&g).enumerate() {
                    if idx % ldg >= k {
                        assert!(x.to_bits() == z.to_bits() && y.to_bits() == z.to_bits());
                    }
                }
                // Against the definition (the input's symmetric part: both triangles are read), and
                // exactly symmetric.
                let h = |r: usize, c: usize| -> f32 {
                    code.atom(c)
                        .iter()
                        .map(|&(j, kap)| kap * e[j * ld + r])
                        .sum()
                };
                for c in 0..k {
                    for r in 0..k {
                        let sym = 0.5 * (g[c * ldg + r] + g[r * ldg + c]);
                        let want = sc[r] * sc[c] * (sym + h(r, c) + h(c, r));
                        assert!((g1[c * ldg + r] - want).abs() <= 1e-5 * (1.0 + want.abs()));
                        assert_eq!(g1[c * ldg + r].to_bits(), g1[r * ldg + c].to_bits());
                        assert_eq!(g2[c * ldg + r].to_bits(), g2[r * ldg + c].to_bits());
                    }
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[test]
fn transpose16_transposes() {
    if !Level::Avx512.runs_in_test("transpose16_transposes") {
        return;
    }
    use std::arch::x86_64::*;
    let m: Vec<f32> = (0..256).map(|v| v as f32).collect();
    let mut out = [0.0f32; 256];
    // SAFETY: avx512f detected above; every load/store covers 16 values inside the arrays.
    unsafe {
        let mut r = [_mm512_setzero_ps(); 16];
        for (i, v) in r.iter_mut().enumerate() {
            *v = _mm512_loadu_ps(m.as_ptr().add(16 * i));
        }
        avx512::transpose16(&mut r);
        for (i, v) in r.iter().enumerate() {
            _mm512_storeu_ps(out.as_mut_ptr().add(16 * i), *v);
        }
    }
    for i in 0..16 {
        for l in 0..16 {
            assert_eq!(out[16 * l + i], m[16 * i + l]);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[test]
fn transpose8_transposes() {
    if !Level::Avx2.runs_in_test("transpose8_transposes") {
        return;
    }
    use std::arch::x86_64::*;
    let m: Vec<f32> = (0..64).map(|v| v as f32).collect();
    let mut out = [0.0f32; 64];
    // SAFETY: avx2 and fma detected above; every load/store covers 8 values inside the arrays.
    unsafe {
        let mut r: [__m256; 8] = std::array::from_fn(|i| _mm256_loadu_ps(m.as_ptr().add(8 * i)));
        avx2::transpose8(&mut r);
        for (i, v) in r.iter().enumerate() {
            _mm256_storeu_ps(out.as_mut_ptr().add(8 * i), *v);
        }
    }
    for i in 0..8 {
        for l in 0..8 {
            assert_eq!(out[8 * l + i], m[8 * i + l]);
        }
    }
}

#[test]
fn ties_pick_the_first_index() {
    for simd in simd_levels("ties_pick_the_first_index") {
        for n in [5usize, 16, 17, 33, 64, 600] {
            for first in [0, n / 3, n - 1] {
                let mut c = vec![0.25f32; n];
                c[first] = -1.0;
                // Equal magnitudes later on (every 7th index) must not win.
                c.iter_mut()
                    .enumerate()
                    .skip(first + 1)
                    .filter(|(j, _)| j % 7 == 0)
                    .for_each(|(_, v)| *v = 1.0);
                assert_eq!(simd.argmax_abs(&c), first);
                assert_eq!(Kernels::PORTABLE.argmax_abs(&c), first);
            }
            let zeros = vec![0.0f32; n];
            assert_eq!(simd.argmax_abs(&zeros), 0);
        }
    }
}
