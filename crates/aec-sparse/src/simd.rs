//! Explicit SIMD kernels of the pursuit and the sparse updates: AVX-512F (detected at run time)
//! with a portable scalar fallback. Both paths compute the same thing; the AVX-512 path uses
//! fused multiply-add, so results differ from the scalar path only by rounding (tested below).
//!
//! Argmax semantics (both paths): the index of the largest `|c_i|`, the first one on ties.

/// Instruction set used by the kernels, detected once per coder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) enum Isa {
    /// Portable Rust (auto-vectorised by the compiler for the baseline target).
    #[default]
    Scalar,
    /// AVX-512F, 16 f32 lanes, masked tails.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

/// A sparse code transposed to by-atom order (CSR): the entries `(patch, kappa)` of atom `a` are
/// `entries[starts[a]..starts[a + 1]]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ByAtom<'a> {
    pub(crate) starts: &'a [usize],
    pub(crate) entries: &'a [(usize, f32)],
}

impl ByAtom<'_> {
    /// Entries of atom `a`.
    #[inline]
    pub(crate) fn atom(&self, a: usize) -> &[(usize, f32)] {
        &self.entries[self.starts[a]..self.starts[a + 1]]
    }
}

impl Isa {
    /// The best instruction set this CPU supports.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
        }
        Isa::Scalar
    }

    /// Index of the largest `|c_i|` (first on ties). `c` must be non-empty.
    #[inline]
    pub(crate) fn argmax_abs(self, c: &[f32]) -> usize {
        match self {
            Isa::Scalar => scalar::argmax_abs(c),
            // SAFETY: `Avx512` is only constructed after run-time detection of avx512f.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe {
                avx512::axpy_argmax_abs::<false>(c.as_ptr().cast_mut(), 0.0, c.as_ptr(), c.len())
            },
        }
    }

    /// `c -= a * g`, then return the index of the largest `|c_i|` (first on ties).
    /// `c` and `g` must have the same non-zero length.
    #[inline]
    pub(crate) fn sub_scaled_argmax_abs(self, c: &mut [f32], a: f32, g: &[f32]) -> usize {
        assert_eq!(c.len(), g.len());
        match self {
            Isa::Scalar => scalar::sub_scaled_argmax_abs(c, a, g),
            // SAFETY: avx512f detected; lengths checked above; `c` and `g` do not alias
            // (`&mut` and `&`).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe {
                avx512::axpy_argmax_abs::<true>(c.as_mut_ptr(), a, g.as_ptr(), c.len())
            },
        }
    }

    /// `y += a * x`. `y` and `x` must have the same length.
    #[inline]
    pub(crate) fn axpy(self, y: &mut [f32], a: f32, x: &[f32]) {
        assert_eq!(y.len(), x.len());
        match self {
            Isa::Scalar => scalar::axpy(y, a, x),
            // SAFETY: avx512f detected; lengths checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::axpy(y, a, x) },
        }
    }

    /// `out[i] = alpha * a[i] + beta * b[i * stride]` (a strided read: one row of a column-major
    /// matrix with `stride` rows, i.e. a transposed column). `b` must hold index
    /// `(out.len() - 1) * stride`, `a.len() == out.len()`.
    #[inline]
    pub(crate) fn combine_strided(
        self,
        out: &mut [f32],
        alpha: f32,
        a: &[f32],
        beta: f32,
        b: &[f32],
        stride: usize,
    ) {
        assert_eq!(out.len(), a.len());
        assert!(out.is_empty() || (out.len() - 1) * stride < b.len());
        assert!(b.len() <= i32::MAX as usize);
        match self {
            Isa::Scalar => scalar::combine_strided(out, alpha, a, beta, b, stride),
            // SAFETY: avx512f detected; bounds checked above (gather indices < b.len() <= i32::MAX).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::combine_strided(out, alpha, a, beta, b, stride) },
        }
    }

    /// Symmetric scaled Gram update of a `k x k` column-major matrix with `H = E Coef^T` formed
    /// on the fly (never stored): `g[r, c] = scale[r] * scale[c] * ((g[r, c] + h(r, c)) + h(c, r))`
    /// with `h(r, c) = sum_{(j, kappa) in code.atom(c)} kappa * e[j * k + r]` (`e` is `k x P`
    /// column-major). Computed on the 16 x 16 tiles of the upper block triangle (tile row block
    /// `<=` tile column block), each result tile mirrored into the lower triangle, so only the
    /// upper block triangle of the input `g` is read and the result is exactly symmetric outside
    /// the diagonal tiles.
    #[inline]
    pub(crate) fn gram_update(
        self,
        g: &mut [f32],
        k: usize,
        scale: &[f32],
        e: &[f32],
        code: ByAtom<'_>,
    ) {
        assert_eq!(g.len(), k * k);
        assert_eq!(scale.len(), k);
        assert_eq!(code.starts.len(), k + 1);
        match self {
            Isa::Scalar => scalar::gram_update(g, k, scale, e, code),
            // SAFETY: avx512f detected; shapes checked above (E columns are sliced with bounds
            // checks inside).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::gram_update(g, k, scale, e, code) },
        }
    }

    /// `sum_i x_i^2`.
    #[inline]
    pub(crate) fn norm_sq(self, x: &[f32]) -> f32 {
        match self {
            Isa::Scalar => scalar::norm_sq(x),
            // SAFETY: avx512f detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::norm_sq(x) },
        }
    }
}

mod scalar {
    pub(super) fn argmax_abs(c: &[f32]) -> usize {
        let mut best = -1.0f32;
        let mut best_i = 0;
        for (i, &v) in c.iter().enumerate() {
            if v.abs() > best {
                best = v.abs();
                best_i = i;
            }
        }
        best_i
    }

    pub(super) fn sub_scaled_argmax_abs(c: &mut [f32], a: f32, g: &[f32]) -> usize {
        for (ci, &gi) in c.iter_mut().zip(g) {
            *ci -= a * gi;
        }
        argmax_abs(c)
    }

    pub(super) fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
        for (yi, &xi) in y.iter_mut().zip(x) {
            *yi += a * xi;
        }
    }

    pub(super) fn combine_strided(
        out: &mut [f32],
        alpha: f32,
        a: &[f32],
        beta: f32,
        b: &[f32],
        stride: usize,
    ) {
        for (i, (o, &ai)) in out.iter_mut().zip(a).enumerate() {
            *o = alpha * ai + beta * b[i * stride];
        }
    }

    /// `h(r, c)` of [`super::Isa::gram_update`].
    fn h(e: &[f32], k: usize, r: usize, code: &super::ByAtom<'_>, c: usize) -> f32 {
        let mut acc = 0.0;
        for &(j, kap) in code.atom(c) {
            acc += kap * e[j * k + r];
        }
        acc
    }

    pub(super) fn gram_update(
        g: &mut [f32],
        k: usize,
        scale: &[f32],
        e: &[f32],
        code: super::ByAtom<'_>,
    ) {
        for c in 0..k {
            // Rows of the tile blocks up to and including c's block (the SIMD tiling).
            for r in 0..((c / 16 + 1) * 16).min(k) {
                let v = scale[r]
                    * scale[c]
                    * ((g[c * k + r] + h(e, k, r, &code, c)) + h(e, k, c, &code, r));
                g[c * k + r] = v;
                if r / 16 != c / 16 {
                    g[r * k + c] = v;
                }
            }
        }
    }

    pub(super) fn norm_sq(x: &[f32]) -> f32 {
        // Eight partial sums: lets the compiler vectorise and limits rounding growth.
        let mut acc = [0.0f32; 8];
        let mut chunks = x.chunks_exact(8);
        for ch in &mut chunks {
            for (a, &v) in acc.iter_mut().zip(ch) {
                *a += v * v;
            }
        }
        let tail: f32 = chunks.remainder().iter().map(|v| v * v).sum();
        acc.iter().sum::<f32>() + tail
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    /// Tail mask for the last `rem < 16` lanes.
    #[inline]
    fn tail_mask(rem: usize) -> __mmask16 {
        ((1u32 << rem) - 1) as __mmask16
    }

    /// One 16-lane step of the fused update + running argmax.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn step<const UPDATE: bool>(
        vc: __m512,
        vg: __m512,
        va: __m512,
        best: &mut __m512,
        best_idx: &mut __m512i,
        idx: __m512i,
        mask: __mmask16,
    ) -> __m512 {
        let r = if UPDATE {
            _mm512_fnmadd_ps(va, vg, vc)
        } else {
            vc
        };
        let ab = _mm512_abs_ps(r);
        let m = _mm512_mask_cmp_ps_mask::<_CMP_GT_OQ>(mask, ab, *best);
        *best = _mm512_mask_blend_ps(m, *best, ab);
        *best_idx = _mm512_mask_blend_epi32(m, *best_idx, idx);
        r
    }

    /// With `UPDATE`: `c -= a * g` over `n` values, then argmax |c|; without: argmax |c| only
    /// (`g` and `a` unused, `c` not written).
    ///
    /// # Safety
    /// avx512f must be available; `c` (and `g` if `UPDATE`) valid for `n > 0` values; when
    /// `UPDATE`, `c` must be writable and not alias `g`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn axpy_argmax_abs<const UPDATE: bool>(
        c: *mut f32,
        a: f32,
        g: *const f32,
        n: usize,
    ) -> usize {
        let va = _mm512_set1_ps(a);
        // Two independent accumulators (even/odd blocks) to hide the compare/blend latency.
        let mut best0 = _mm512_set1_ps(-1.0);
        let mut best1 = _mm512_set1_ps(-1.0);
        let mut idx0_best = _mm512_setzero_si512();
        let mut idx1_best = _mm512_setzero_si512();
        let mut idx0 = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let mut idx1 = _mm512_add_epi32(idx0, _mm512_set1_epi32(16));
        let step32 = _mm512_set1_epi32(32);
        let full = 0xffffu16;
        let mut p = 0usize;
        while p + 32 <= n {
            // SAFETY: p + 32 <= n.
            unsafe {
                let c0 = _mm512_loadu_ps(c.add(p));
                let c1 = _mm512_loadu_ps(c.add(p + 16));
                let (g0, g1) = if UPDATE {
                    (_mm512_loadu_ps(g.add(p)), _mm512_loadu_ps(g.add(p + 16)))
                } else {
                    (c0, c1)
                };
                let r0 = step::<UPDATE>(c0, g0, va, &mut best0, &mut idx0_best, idx0, full);
                let r1 = step::<UPDATE>(c1, g1, va, &mut best1, &mut idx1_best, idx1, full);
                if UPDATE {
                    _mm512_storeu_ps(c.add(p), r0);
                    _mm512_storeu_ps(c.add(p + 16), r1);
                }
            }
            idx0 = _mm512_add_epi32(idx0, step32);
            idx1 = _mm512_add_epi32(idx1, step32);
            p += 32;
        }
        // Up to two remaining blocks of <= 16 lanes, both through accumulator 0 (indices grow,
        // so first-on-ties is kept).
        while p < n {
            let rem = (n - p).min(16);
            let mask = tail_mask_or_full(rem);
            // SAFETY: masked loads/stores touch only the `rem` valid lanes.
            unsafe {
                let vc = _mm512_maskz_loadu_ps(mask, c.add(p));
                let vg = if UPDATE {
                    _mm512_maskz_loadu_ps(mask, g.add(p))
                } else {
                    vc
                };
                let r = step::<UPDATE>(vc, vg, va, &mut best0, &mut idx0_best, idx0, mask);
                if UPDATE {
                    _mm512_mask_storeu_ps(c.add(p), mask, r);
                }
            }
            idx0 = _mm512_add_epi32(idx0, _mm512_set1_epi32(16));
            p += rem;
        }
        // Merge the accumulators: larger value wins, the smaller index on equal values.
        let take1 = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(best1, best0)
            | (_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(best1, best0)
                & _mm512_cmplt_epi32_mask(idx1_best, idx0_best));
        let best = _mm512_mask_blend_ps(take1, best0, best1);
        let best_idx = _mm512_mask_blend_epi32(take1, idx0_best, idx1_best);
        let maxv = _mm512_reduce_max_ps(best);
        let is_max = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(best, _mm512_set1_ps(maxv));
        let cand = _mm512_mask_blend_epi32(is_max, _mm512_set1_epi32(i32::MAX), best_idx);
        _mm512_reduce_min_epi32(cand) as usize
    }

    #[inline]
    fn tail_mask_or_full(rem: usize) -> __mmask16 {
        if rem >= 16 { 0xffff } else { tail_mask(rem) }
    }

    /// # Safety
    /// avx512f must be available; `y.len() == x.len()`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
        let n = y.len();
        let va = _mm512_set1_ps(a);
        let (yp, xp) = (y.as_mut_ptr(), x.as_ptr());
        let mut p = 0;
        // SAFETY (all blocks): accesses stay below `n` (full blocks) or are masked.
        while p + 16 <= n {
            unsafe {
                let r = _mm512_fmadd_ps(va, _mm512_loadu_ps(xp.add(p)), _mm512_loadu_ps(yp.add(p)));
                _mm512_storeu_ps(yp.add(p), r);
            }
            p += 16;
        }
        if p < n {
            let m = tail_mask(n - p);
            unsafe {
                let r = _mm512_fmadd_ps(
                    va,
                    _mm512_maskz_loadu_ps(m, xp.add(p)),
                    _mm512_maskz_loadu_ps(m, yp.add(p)),
                );
                _mm512_mask_storeu_ps(yp.add(p), m, r);
            }
        }
    }

    /// Gather indices `(p + lane) * stride` for the block starting at `p`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn strided_index(p: usize, stride: usize) -> __m512i {
        let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        _mm512_add_epi32(
            _mm512_mullo_epi32(lanes, _mm512_set1_epi32(stride as i32)),
            _mm512_set1_epi32((p * stride) as i32),
        )
    }

    /// # Safety
    /// avx512f must be available; `a.len() == out.len()`; `(out.len() - 1) * stride < b.len()`;
    /// `b.len() <= i32::MAX`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn combine_strided(
        out: &mut [f32],
        alpha: f32,
        a: &[f32],
        beta: f32,
        b: &[f32],
        stride: usize,
    ) {
        let n = out.len();
        let (va, vb) = (_mm512_set1_ps(alpha), _mm512_set1_ps(beta));
        let mut p = 0;
        while p < n {
            let m = tail_mask_or_full(n - p);
            let idx = strided_index(p, stride);
            // SAFETY: masked lanes only; every gathered index (p + lane) * stride < b.len().
            unsafe {
                let x = _mm512_maskz_loadu_ps(m, a.as_ptr().add(p));
                let y = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), m, idx, b.as_ptr());
                let r = _mm512_fmadd_ps(va, x, _mm512_mul_ps(vb, y));
                _mm512_mask_storeu_ps(out.as_mut_ptr().add(p), m, r);
            }
            p += 16;
        }
    }

    /// In-register transpose of a 16 x 16 tile (`r[i]` lane `l` becomes `r[l]` lane `i`): three
    /// rounds of shuffles, no memory round trip.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(super) fn transpose16(r: &mut [__m512; 16]) {
        let mut t = [_mm512_setzero_ps(); 16];
        for i in 0..8 {
            t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
            t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
        }
        for i in 0..4 {
            let b = 4 * i;
            r[b] = _mm512_shuffle_ps::<0x44>(t[b], t[b + 2]);
            r[b + 1] = _mm512_shuffle_ps::<0xEE>(t[b], t[b + 2]);
            r[b + 2] = _mm512_shuffle_ps::<0x44>(t[b + 1], t[b + 3]);
            r[b + 3] = _mm512_shuffle_ps::<0xEE>(t[b + 1], t[b + 3]);
        }
        for h in 0..2 {
            let b = 8 * h;
            for i in 0..4 {
                t[b + i] = _mm512_shuffle_f32x4::<0x88>(r[b + i], r[b + 4 + i]);
                t[b + 4 + i] = _mm512_shuffle_f32x4::<0xDD>(r[b + i], r[b + 4 + i]);
            }
        }
        for i in 0..8 {
            r[i] = _mm512_shuffle_f32x4::<0x88>(t[i], t[8 + i]);
            r[8 + i] = _mm512_shuffle_f32x4::<0xDD>(t[i], t[8 + i]);
        }
    }

    /// Rows `rb..rb + 16` (lanes outside `m` zero) of column `c` of `H = E Coef^T`:
    /// `sum kappa * E[rb.., j]` over the entries `(j, kappa)` of atom `c`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn h_block(e: &[f32], k: usize, rb: usize, m: __mmask16, entries: &[(usize, f32)]) -> __m512 {
        let mut acc = _mm512_setzero_ps();
        for &(j, kap) in entries {
            let col = &e[j * k..(j + 1) * k];
            // SAFETY: lanes in `m` are rows rb + lane < k = col.len().
            let v = unsafe { _mm512_maskz_loadu_ps(m, col.as_ptr().add(rb)) };
            acc = _mm512_fmadd_ps(_mm512_set1_ps(kap), v, acc);
        }
        acc
    }

    /// Upper block triangle of 16 x 16 tiles; `H` tiles formed from `E` and the by-atom code,
    /// the transposed `H` tile and the mirrored result tile by [`transpose16`].
    ///
    /// # Safety
    /// avx512f must be available; `g.len() == k * k`, `scale.len() == k`,
    /// `code.starts.len() == k + 1`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gram_update(
        g: &mut [f32],
        k: usize,
        scale: &[f32],
        e: &[f32],
        code: super::ByAtom<'_>,
    ) {
        let zero = _mm512_setzero_ps();
        let gp = g.as_mut_ptr();
        let mut cb = 0;
        while cb < k {
            let nc = (k - cb).min(16);
            let mc = tail_mask_or_full(nc);
            let mut rb = 0;
            while rb <= cb {
                let nr = (k - rb).min(16);
                let mr = tail_mask_or_full(nr);
                // hrc[i] = H[rb.., cb + i]; hcr[i] = H[cb.., rb + i], transposed to H^T[rb.., cb + i].
                let mut hrc = [zero; 16];
                let mut hcr = [zero; 16];
                for (i, v) in hrc.iter_mut().enumerate().take(nc) {
                    *v = h_block(e, k, rb, mr, code.atom(cb + i));
                }
                for (i, v) in hcr.iter_mut().enumerate().take(nr) {
                    *v = h_block(e, k, cb, mc, code.atom(rb + i));
                }
                transpose16(&mut hcr);
                let mut out = [zero; 16];
                // SAFETY: masked lanes are rows rb + lane < k; columns cb + i < k; so every
                // offset c * k + row is < k * k = g.len(). Same for the mirrored stores below
                // (rows cb + lane < k, columns rb + l < k).
                unsafe {
                    let sr = _mm512_maskz_loadu_ps(mr, scale.as_ptr().add(rb));
                    for i in 0..nc {
                        let off = (cb + i) * k + rb;
                        let vg = _mm512_maskz_loadu_ps(mr, gp.add(off));
                        let s = _mm512_mul_ps(_mm512_set1_ps(*scale.get_unchecked(cb + i)), sr);
                        out[i] = _mm512_mul_ps(s, _mm512_add_ps(_mm512_add_ps(vg, hrc[i]), hcr[i]));
                        _mm512_mask_storeu_ps(gp.add(off), mr, out[i]);
                    }
                    if rb != cb {
                        transpose16(&mut out);
                        for (l, v) in out.iter().enumerate().take(nr) {
                            _mm512_mask_storeu_ps(gp.add((rb + l) * k + cb), mc, *v);
                        }
                    }
                }
                rb += 16;
            }
            cb += 16;
        }
    }

    /// # Safety
    /// avx512f must be available.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn norm_sq(x: &[f32]) -> f32 {
        let n = x.len();
        let xp = x.as_ptr();
        let mut acc0 = _mm512_setzero_ps();
        let mut acc1 = _mm512_setzero_ps();
        let mut p = 0;
        // SAFETY (all blocks): accesses stay below `n` or are masked.
        while p + 32 <= n {
            unsafe {
                let v0 = _mm512_loadu_ps(xp.add(p));
                let v1 = _mm512_loadu_ps(xp.add(p + 16));
                acc0 = _mm512_fmadd_ps(v0, v0, acc0);
                acc1 = _mm512_fmadd_ps(v1, v1, acc1);
            }
            p += 32;
        }
        while p < n {
            let m = tail_mask_or_full(n - p);
            unsafe {
                let v = _mm512_maskz_loadu_ps(m, xp.add(p));
                acc0 = _mm512_fmadd_ps(v, v, acc0);
            }
            p += 16;
        }
        _mm512_reduce_add_ps(_mm512_add_ps(acc0, acc1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// The SIMD and scalar paths agree on every length around the block sizes (masked tails,
    /// the two-accumulator merge) and on ties (first index wins in both).
    #[test]
    fn simd_matches_scalar() {
        let simd = Isa::detect();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in (1..100).chain([255, 256, 257, 600, 601, 800]) {
            for _ in 0..20 {
                let c = random_vec(&mut rng, n);
                let g = random_vec(&mut rng, n);
                let a = rng.random_range(-2.0f32..2.0);
                assert_eq!(
                    simd.argmax_abs(&c),
                    Isa::Scalar.argmax_abs(&c),
                    "argmax n={n}"
                );

                let (mut c1, mut c2) = (c.clone(), c.clone());
                let i1 = simd.sub_scaled_argmax_abs(&mut c1, a, &g);
                let i2 = Isa::Scalar.sub_scaled_argmax_abs(&mut c2, a, &g);
                for (x, y) in c1.iter().zip(&c2) {
                    assert!((x - y).abs() <= 1e-6 * (1.0 + y.abs()), "update n={n}");
                }
                // FMA vs separate rounding may reorder a genuine near-tie only.
                if i1 != i2 {
                    assert!((c2[i1].abs() - c2[i2].abs()).abs() <= 1e-6, "argmax n={n}");
                }

                let (mut y1, mut y2) = (c.clone(), c.clone());
                simd.axpy(&mut y1, a, &g);
                Isa::Scalar.axpy(&mut y2, a, &g);
                for (x, y) in y1.iter().zip(&y2) {
                    assert!((x - y).abs() <= 1e-6 * (1.0 + y.abs()), "axpy n={n}");
                }
                let (s1, s2) = (simd.norm_sq(&c), Isa::Scalar.norm_sq(&c));
                assert!((s1 - s2).abs() <= 1e-5 * s2.max(1.0), "norm_sq n={n}");
            }
        }
    }

    /// The gather-based strided kernels agree with the scalar ones (lengths around 16, strides).
    #[test]
    fn strided_kernels_match_scalar() {
        let simd = Isa::detect();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for n in [1usize, 7, 16, 17, 49, 225, 600] {
            for stride in [1usize, 3, n, n + 5] {
                let a = random_vec(&mut rng, n);
                let b = random_vec(&mut rng, (n - 1) * stride + 1);
                let (mut o1, mut o2) = (vec![0.0; n], vec![0.0; n]);
                simd.combine_strided(&mut o1, 0.3, &a, -1.7, &b, stride);
                Isa::Scalar.combine_strided(&mut o2, 0.3, &a, -1.7, &b, stride);
                for (x, y) in o1.iter().zip(&o2) {
                    assert!((x - y).abs() <= 1e-6 * (1.0 + y.abs()));
                }
            }
        }
    }

    /// The tiled, transposing AVX-512 Gram update agrees with the scalar one (partial tiles,
    /// an asymmetric input so reading the wrong triangle shows, atoms with 0..3 entries).
    #[test]
    fn gram_update_matches_scalar() {
        let simd = Isa::detect();
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for k in [1usize, 7, 16, 17, 33, 49, 600] {
            for p in [1usize, 5, 49] {
                let g = random_vec(&mut rng, k * k);
                let e = random_vec(&mut rng, k * p);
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
                simd.gram_update(&mut g1, k, &sc, &e, code);
                Isa::Scalar.gram_update(&mut g2, k, &sc, &e, code);
                for (x, y) in g1.iter().zip(&g2) {
                    assert!((x - y).abs() <= 1e-5 * (1.0 + y.abs()), "k={k} p={p}");
                }
                // Against the definition on the upper block triangle, and mirrored below it.
                let h = |r: usize, c: usize| -> f32 {
                    code.atom(c)
                        .iter()
                        .map(|&(j, kap)| kap * e[j * k + r])
                        .sum()
                };
                for c in 0..k {
                    for r in 0..k {
                        let (rr, cc) = if r / 16 > c / 16 { (c, r) } else { (r, c) };
                        let want = sc[rr] * sc[cc] * (g[cc * k + rr] + h(rr, cc) + h(cc, rr));
                        assert!((g1[c * k + r] - want).abs() <= 1e-5 * (1.0 + want.abs()));
                    }
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn transpose16_transposes() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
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

    #[test]
    fn ties_pick_the_first_index() {
        let simd = Isa::detect();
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
                assert_eq!(Isa::Scalar.argmax_abs(&c), first);
            }
            let zeros = vec![0.0f32; n];
            assert_eq!(simd.argmax_abs(&zeros), 0);
        }
    }
}
