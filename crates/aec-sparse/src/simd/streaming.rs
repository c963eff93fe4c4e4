//! The streaming element-wise kernels of the AVX2 level, written once with pulp (whose `V3`
//! type runs them; see aec-simd). Each output element is one fused multiply-add or one
//! multiply of its own inputs, so the bits do not depend on the vector width: they are those of
//! the hand-written AVX2 kernels they replace. The AVX-512 level keeps its hand-written ones:
//! pulp's 16-lane type is not enabled (aec-simd's crate docs).

use pulp::{Simd, WithSimd};

/// `y += a * x` (fused), `y.len() == x.len()`.
pub(super) struct Axpy<'a> {
    pub(super) y: &'a mut [f32],
    pub(super) a: f32,
    pub(super) x: &'a [f32],
}

impl WithSimd for Axpy<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let va = simd.splat_f32s(self.a);
        let (y, y_tail) = S::as_mut_simd_f32s(self.y);
        let (x, x_tail) = S::as_simd_f32s(self.x);
        for (y, &x) in y.iter_mut().zip(x) {
            *y = simd.mul_add_f32s(va, x, *y);
        }
        if !y_tail.is_empty() {
            let (xv, yv) = (
                simd.partial_load_f32s(x_tail),
                simd.partial_load_f32s(y_tail),
            );
            simd.partial_store_f32s(y_tail, simd.mul_add_f32s(va, xv, yv));
        }
    }
}

/// `x *= a`.
pub(super) struct Scale<'a> {
    pub(super) x: &'a mut [f32],
    pub(super) a: f32,
}

impl WithSimd for Scale<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let va = simd.splat_f32s(self.a);
        let (x, tail) = S::as_mut_simd_f32s(self.x);
        for x in x.iter_mut() {
            *x = simd.mul_f32s(va, *x);
        }
        if !tail.is_empty() {
            let v = simd.mul_f32s(va, simd.partial_load_f32s(tail));
            simd.partial_store_f32s(tail, v);
        }
    }
}

/// Whether every value is finite: a value is not if its exponent bits are all set. The tests of
/// four vectors are or-ed and checked once.
pub(super) struct AllFinite<'a>(pub(super) &'a [f32]);

impl WithSimd for AllFinite<'_> {
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> bool {
        let exp = simd.splat_u32s(0x7f80_0000);
        let bad =
            |v: S::f32s| simd.equal_u32s(simd.and_u32s(simd.transmute_u32s_f32s(v), exp), exp);
        let any = |m: S::m32s| simd.first_true_m32s(m) < S::F32_LANES;
        let (x, tail) = S::as_simd_f32s(self.0);
        let (blocks, rest) = x.as_chunks::<4>();
        for &[a, b, c, d] in blocks {
            if any(simd.or_m32s(simd.or_m32s(bad(a), bad(b)), simd.or_m32s(bad(c), bad(d)))) {
                return false;
            }
        }
        // The missing lanes of a partial load read as 0 (finite).
        !(rest.iter().any(|&v| any(bad(v))) || any(bad(simd.partial_load_f32s(tail))))
    }
}
