//! The AVX-512F kernels (16 `f32` lanes, masked tails). Every function needs avx512f at run
//! time: the dispatch in [`super::Kernels`] calls them only for `Level::Avx512`.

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

/// Running argmax |.| state of one column: two accumulators (even/odd 16-lane blocks).
#[derive(Clone, Copy)]
struct Argmax {
    best: [__m512; 2],
    idx_best: [__m512i; 2],
}

impl Argmax {
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn new() -> Self {
        Self {
            best: [_mm512_set1_ps(-1.0); 2],
            idx_best: [_mm512_setzero_si512(); 2],
        }
    }

    /// The index of the largest value, the smallest index on ties.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn finish(self) -> usize {
        let [best0, best1] = self.best;
        let [idx0_best, idx1_best] = self.idx_best;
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
}

/// [`axpy_argmax_abs`] with `UPDATE` on two columns at once.
///
/// # Safety
/// avx512f must be available; `c[s]` and `g[s]` valid for `n > 0` values, `c[s]` writable
/// and aliasing neither the other column nor any `g`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn axpy_argmax_abs2(
    c: [*mut f32; 2],
    a: [f32; 2],
    g: [*const f32; 2],
    n: usize,
) -> (usize, usize) {
    let va = [_mm512_set1_ps(a[0]), _mm512_set1_ps(a[1])];
    let mut acc = [Argmax::new(); 2];
    let mut idx0 = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut idx1 = _mm512_add_epi32(idx0, _mm512_set1_epi32(16));
    let step32 = _mm512_set1_epi32(32);
    let full = 0xffffu16;
    let mut p = 0usize;
    while p + 32 <= n {
        for s in 0..2 {
            let st = &mut acc[s];
            // SAFETY: p + 32 <= n.
            unsafe {
                let c0 = _mm512_loadu_ps(c[s].add(p));
                let c1 = _mm512_loadu_ps(c[s].add(p + 16));
                let g0 = _mm512_loadu_ps(g[s].add(p));
                let g1 = _mm512_loadu_ps(g[s].add(p + 16));
                let [b0, b1] = &mut st.best;
                let [i0, i1] = &mut st.idx_best;
                let r0 = step::<true>(c0, g0, va[s], b0, i0, idx0, full);
                let r1 = step::<true>(c1, g1, va[s], b1, i1, idx1, full);
                _mm512_storeu_ps(c[s].add(p), r0);
                _mm512_storeu_ps(c[s].add(p + 16), r1);
            }
        }
        idx0 = _mm512_add_epi32(idx0, step32);
        idx1 = _mm512_add_epi32(idx1, step32);
        p += 32;
    }
    while p < n {
        let rem = (n - p).min(16);
        let mask = tail_mask_or_full(rem);
        for s in 0..2 {
            let st = &mut acc[s];
            // SAFETY: masked loads/stores touch only the `rem` valid lanes.
            unsafe {
                let vc = _mm512_maskz_loadu_ps(mask, c[s].add(p));
                let vg = _mm512_maskz_loadu_ps(mask, g[s].add(p));
                let r = step::<true>(
                    vc,
                    vg,
                    va[s],
                    &mut st.best[0],
                    &mut st.idx_best[0],
                    idx0,
                    mask,
                );
                _mm512_mask_storeu_ps(c[s].add(p), mask, r);
            }
        }
        idx0 = _mm512_add_epi32(idx0, _mm512_set1_epi32(16));
        p += rem;
    }
    (acc[0].finish(), acc[1].finish())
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

/// Vectors per register block of the sparse combinations (256 values: one AEC patch).
const BLOCK_VECS: usize = 16;

/// `acc[v] = base_scale * base[p + 16 v..]` for `v < NV` (the last vector masked by `last`;
/// `base_scale` 1 or a power of two, so exact; 0 starts from zero without reading `base`),
/// then for each term `acc[v] += coef * src[p + 16 v..]` (`(coef, src)` from `term`); the
/// block stays in registers across all terms. Stores `acc` at `out + p` and returns the
/// lane-wise sum of squares.
///
/// # Safety
/// avx512f; `base` (unless `base_scale == 0`), `out` and every `term(t).1` valid for
/// `p + 16 (NV - 1) + lanes(last)` values.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn combine_store_n<const NV: usize>(
    out: *mut f32,
    base: *const f32,
    base_scale: f32,
    p: usize,
    last: __mmask16,
    terms: usize,
    term: &impl Fn(usize) -> (f32, *const f32),
) -> __m512 {
    let mut acc = [_mm512_setzero_ps(); NV];
    let mask = |v: usize| if v + 1 == NV { last } else { 0xffff };
    // SAFETY (all accesses): offsets p + 16 v with v < NV, masked in the last vector.
    unsafe {
        if base_scale != 0.0 {
            let vs = _mm512_set1_ps(base_scale);
            for (v, a) in acc.iter_mut().enumerate() {
                *a = _mm512_mul_ps(vs, _mm512_maskz_loadu_ps(mask(v), base.add(p + 16 * v)));
            }
        }
        for t in 0..terms {
            let (c, src) = term(t);
            let vc = _mm512_set1_ps(c);
            for (v, a) in acc.iter_mut().enumerate() {
                let x = _mm512_maskz_loadu_ps(mask(v), src.add(p + 16 * v));
                *a = _mm512_fmadd_ps(vc, x, *a);
            }
        }
        let mut sq = _mm512_setzero_ps();
        for (v, a) in acc.iter().enumerate() {
            _mm512_mask_storeu_ps(out.add(p + 16 * v), mask(v), *a);
            sq = _mm512_fmadd_ps(*a, *a, sq);
        }
        sq
    }
}

/// [`combine_store_n`] for `nv` (`1..=BLOCK_VECS`) vectors, so the block is a fixed-size
/// register array for every length.
///
/// # Safety
/// As [`combine_store_n`] with `NV = nv`.
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn combine_store(
    out: *mut f32,
    base: *const f32,
    base_scale: f32,
    p: usize,
    nv: usize,
    last: __mmask16,
    terms: usize,
    term: impl Fn(usize) -> (f32, *const f32),
) -> __m512 {
    macro_rules! dispatch {
        ($($v:literal)*) => {
            match nv {
                // SAFETY: as the caller's, with NV = nv.
                $($v => unsafe {
                    combine_store_n::<$v>(out, base, base_scale, p, last, terms, &term)
                },)*
                _ => unreachable!("blocks have 1..=BLOCK_VECS vectors"),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

/// Blocks of up to `BLOCK_VECS` vectors over `0..n`: `(start, vectors, last-vector mask)`.
fn blocks(n: usize) -> impl Iterator<Item = (usize, usize, __mmask16)> {
    (0..n).step_by(16 * BLOCK_VECS).map(move |p| {
        let len = (n - p).min(16 * BLOCK_VECS);
        let nv = len.div_ceil(16);
        (p, nv, tail_mask_or_full(len - 16 * (nv - 1)))
    })
}

/// # Safety
/// avx512f must be available; `out.len() == x.len()`; every `atoms[t]` is an atom of `dict`
/// (`(atoms[t] + 1) * n <= dict.len()`); `atoms.len() == coefs.len()`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn residual(
    out: &mut [f32],
    x: &[f32],
    dict: &[f32],
    atoms: &[usize],
    coefs: &[f32],
) -> (f32, f32) {
    let n = x.len();
    let (mut rr, mut xx) = (_mm512_setzero_ps(), _mm512_setzero_ps());
    for (p, nv, last) in blocks(n) {
        // SAFETY: x, out and every atom hold p + 16 (nv - 1) + lanes(last) <= n values.
        unsafe {
            let sq = combine_store(
                out.as_mut_ptr(),
                x.as_ptr(),
                1.0,
                p,
                nv,
                last,
                atoms.len(),
                |t| (-coefs[t], dict.as_ptr().add(atoms[t] * n)),
            );
            rr = _mm512_add_ps(rr, sq);
            for v in 0..nv {
                let m = if v + 1 == nv { last } else { 0xffff };
                let xv = _mm512_maskz_loadu_ps(m, x.as_ptr().add(p + 16 * v));
                xx = _mm512_fmadd_ps(xv, xv, xx);
            }
        }
    }
    (_mm512_reduce_add_ps(rr), _mm512_reduce_add_ps(xx))
}

/// # Safety
/// avx512f must be available; every entry's column `j` is in `cols`
/// (`(j + 1) * out.len() <= cols.len()`).
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn sparse_sum(out: &mut [f32], entries: &[(usize, f32)], cols: &[f32]) {
    let n = out.len();
    for (p, nv, last) in blocks(n) {
        // SAFETY: every column holds the block's lanes; `out` is not read (scale 0).
        unsafe {
            let o = out.as_mut_ptr();
            combine_store(o, o, 0.0, p, nv, last, entries.len(), |t| {
                let (j, kap) = entries[t];
                (kap, cols.as_ptr().add(j * n))
            });
        }
    }
}

/// # Safety
/// avx512f must be available; every entry's column `j` is in `residual`
/// (`(j + 1) * atom.len() <= residual.len()`).
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn update_atom(
    atom: &mut [f32],
    s: f32,
    entries: &[(usize, f32)],
    residual: &[f32],
) -> f32 {
    let n = atom.len();
    let mut sq = _mm512_setzero_ps();
    for (p, nv, last) in blocks(n) {
        // SAFETY: the atom and every residual column hold the block's lanes.
        unsafe {
            let a = atom.as_mut_ptr();
            let q = combine_store(a, a, 1.0, p, nv, last, entries.len(), |t| {
                let (j, kap) = entries[t];
                (s * kap, residual.as_ptr().add(j * n))
            });
            sq = _mm512_add_ps(sq, q);
        }
    }
    _mm512_reduce_add_ps(sq)
}

/// A value is finite unless its exponent bits are all set; the test of each vector is or-ed
/// into one mask, checked once per 64 values.
///
/// # Safety
/// avx512f must be available.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn all_finite(x: &[f32]) -> bool {
    let exp = _mm512_set1_epi32(0x7f80_0000);
    let (n, xp) = (x.len(), x.as_ptr());
    let mut p = 0;
    // SAFETY (all loads): below n, or masked.
    while p + 64 <= n {
        let mut bad: __mmask16 = 0;
        for v in 0..4 {
            let b = unsafe { _mm512_loadu_si512(xp.add(p + 16 * v).cast()) };
            bad |= _mm512_cmpeq_epi32_mask(_mm512_and_si512(b, exp), exp);
        }
        if bad != 0 {
            return false;
        }
        p += 64;
    }
    while p < n {
        let m = tail_mask_or_full(n - p);
        let b = unsafe { _mm512_maskz_loadu_epi32(m, xp.add(p).cast()) };
        if _mm512_mask_cmpeq_epi32_mask(m, _mm512_and_si512(b, exp), exp) != 0 {
            return false;
        }
        p += 16;
    }
    true
}

/// # Safety
/// avx512f must be available.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn scale(x: &mut [f32], a: f32) {
    let va = _mm512_set1_ps(a);
    let n = x.len();
    let mut p = 0;
    while p < n {
        let m = tail_mask_or_full(n - p);
        // SAFETY: masked lanes p + lane < n.
        unsafe {
            let ptr = x.as_mut_ptr().add(p);
            _mm512_mask_storeu_ps(ptr, m, _mm512_mul_ps(va, _mm512_maskz_loadu_ps(m, ptr)));
        }
        p += 16;
    }
}

/// 16 x 16 tiles: each lower tile transposed onto its upper mirror; on the diagonal tiles
/// the lanes above the diagonal come from the transpose.
///
/// # Safety
/// avx512f must be available; `w.len() == p * p`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn mirror_lower(w: &mut [f32], p: usize) {
    let wp = w.as_mut_ptr();
    let mut cb = 0;
    while cb < p {
        let nc = (p - cb).min(16);
        let mc = tail_mask_or_full(nc);
        let mut rb = 0;
        while rb <= cb {
            let mut t = [_mm512_setzero_ps(); 16];
            // SAFETY: lower tile: columns rb + l < p (l < 16 when rb < cb, l < nc on the
            // diagonal), rows cb + lane < p (masked); upper stores: columns cb + i < p, rows
            // rb + lane < p (masked). All offsets < p * p.
            unsafe {
                let nl = if rb == cb { nc } else { 16 };
                for (l, v) in t.iter_mut().enumerate().take(nl) {
                    *v = _mm512_maskz_loadu_ps(mc, wp.add((rb + l) * p + cb));
                }
                transpose16(&mut t);
                for (i, v) in t.iter().enumerate().take(nc) {
                    let ptr = wp.add((cb + i) * p + rb);
                    // Off the diagonal the whole tile; on it the lanes l < i only.
                    let m = if rb == cb {
                        ((1u32 << i) - 1) as __mmask16
                    } else {
                        0xffff
                    };
                    _mm512_mask_storeu_ps(ptr, m, *v);
                }
            }
            rb += 16;
        }
        cb += 16;
    }
}

/// # Safety
/// avx512f must be available; `ab < k <= ld`, `e.len() >= ld * (p - 1) + k`,
/// `vblk.len() >= min(16, k - ab) * p`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn combine_transposed(
    e: &mut [f32],
    (k, ld, p): (usize, usize, usize),
    ab: usize,
    alpha: f32,
    beta: f32,
    vblk: &[f32],
) {
    let na = (k - ab).min(16);
    let mrow = tail_mask_or_full(na);
    let (va, vb) = (_mm512_set1_ps(alpha), _mm512_set1_ps(beta));
    let mut jb = 0;
    while jb < p {
        let nj = (p - jb).min(16);
        let mj = tail_mask_or_full(nj);
        let mut t = [_mm512_setzero_ps(); 16];
        // SAFETY: lanes in mj are j = jb + lane < p, rows i < na: inside vblk; e offsets
        // (jb + l) * ld + ab + lane with l < nj, lane < na are < ld * (p - 1) + k.
        unsafe {
            for (i, v) in t.iter_mut().enumerate().take(na) {
                *v = _mm512_maskz_loadu_ps(mj, vblk.as_ptr().add(i * p + jb));
            }
            transpose16(&mut t);
            for (l, v) in t.iter().enumerate().take(nj) {
                let ptr = e.as_mut_ptr().add((jb + l) * ld + ab);
                let x = _mm512_maskz_loadu_ps(mrow, ptr);
                let r = _mm512_fmadd_ps(va, x, _mm512_mul_ps(vb, *v));
                _mm512_mask_storeu_ps(ptr, mrow, r);
            }
        }
        jb += 16;
    }
}

/// # Safety
/// avx512f; as [`super::Kernels::pack_panel`]'s checks.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn pack_panel(dst: &mut [f32], d: &[f32], (n, k): (usize, usize), panel: usize) {
    const P: usize = super::PANEL;
    for h in 0..P / 16 {
        let a0 = panel * P + 16 * h;
        let na = k.saturating_sub(a0).min(16);
        for ib in (0..n).step_by(16) {
            let ni = (n - ib).min(16);
            let m = tail_mask_or_full(ni);
            let mut t = [_mm512_setzero_ps(); 16];
            // SAFETY: atoms a0 + l < k, dimensions ib + lane < n (masked): inside d; stores
            // at (ib + i) P + 16 h + lane with i < ni, lane < 16: inside dst (P n values).
            unsafe {
                for (l, v) in t.iter_mut().enumerate().take(na) {
                    *v = _mm512_maskz_loadu_ps(m, d.as_ptr().add((a0 + l) * n + ib));
                }
                transpose16(&mut t);
                for (i, v) in t.iter().enumerate().take(ni) {
                    _mm512_storeu_ps(dst.as_mut_ptr().add((ib + i) * P + 16 * h), *v);
                }
            }
        }
    }
}

/// One block of [`panel_corr`]: atoms of one panel (rows masked by `rows`) x `NJ`
/// patches, accumulated over the `n` dimensions in 2 x `NJ` registers.
///
/// # Safety
/// avx512f; `panel` points at a packed panel of `n` dimensions, `x` at `NJ` columns of `n`
/// values, `c` at `NJ` columns (stride `ldc`) whose masked rows are writable.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn corr_block<const NJ: usize>(
    c: *mut f32,
    ldc: usize,
    panel: *const f32,
    x: *const f32,
    n: usize,
    rows: [__mmask16; 2],
) {
    let mut acc = [[_mm512_setzero_ps(); 2]; NJ];
    // SAFETY: offsets i < n within the panel and the columns; masked stores (caller).
    unsafe {
        for i in 0..n {
            let d0 = _mm512_loadu_ps(panel.add(i * super::PANEL));
            let d1 = _mm512_loadu_ps(panel.add(i * super::PANEL + 16));
            for (jj, a) in acc.iter_mut().enumerate() {
                let xv = _mm512_set1_ps(*x.add(jj * n + i));
                a[0] = _mm512_fmadd_ps(d0, xv, a[0]);
                a[1] = _mm512_fmadd_ps(d1, xv, a[1]);
            }
        }
        for (jj, a) in acc.iter().enumerate() {
            _mm512_mask_storeu_ps(c.add(jj * ldc), rows[0], a[0]);
            if rows[1] != 0 {
                _mm512_mask_storeu_ps(c.add(jj * ldc + 16), rows[1], a[1]);
            }
        }
    }
}

/// Patches per block of [`panel_corr`] (2 x 12 accumulators).
const CORR_NJ: usize = 12;

/// Rows `pi * PANEL..` of `C = D^T X` from the packed panel. (Prefetching the next panel's
/// atoms into L1 or L2 meanwhile was measured slower.)
///
/// # Safety
/// avx512f; as [`super::Kernels::corr`]'s checks, `panel` packed from panel `pi < k / PANEL`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn panel_corr(
    (c, ldc): (&mut [f32], usize),
    panel: &[f32],
    x: &[f32],
    (n, k, p): (usize, usize, usize),
    pi: usize,
) {
    const P: usize = super::PANEL;
    let a0 = pi * P;
    let left = k - a0;
    let rows = [
        tail_mask_or_full(left.min(16)),
        if left > 16 {
            tail_mask_or_full(left - 16)
        } else {
            0
        },
    ];
    for j0 in (0..p).step_by(CORR_NJ) {
        let nj = (p - j0).min(CORR_NJ);
        // SAFETY: columns j0..j0 + nj of x and c exist (j0 + nj <= p); rows a0 + lane < k
        // are masked in; the panel holds n dimensions of P values.
        unsafe {
            let cp = c.as_mut_ptr().add(j0 * ldc + a0);
            let xp = x.as_ptr().add(j0 * n);
            let pp = panel.as_ptr();
            macro_rules! dispatch {
                ($($v:literal)*) => {
                    match nj {
                        $($v => corr_block::<$v>(cp, ldc, pp, xp, n, rows),)*
                        _ => unreachable!("blocks have 1..=CORR_NJ patches"),
                    }
                };
            }
            dispatch!(1 2 3 4 5 6 7 8 9 10 11 12);
        }
    }
}

/// Lane `t` of the result is the sum of the 16 lanes of `v[t]`: a transposing tree (30
/// shuffles, 15 adds) instead of 16 horizontal reductions. Each vector's lanes are added in
/// the same order, so equal inputs give equal sums.
#[inline]
#[target_feature(enable = "avx512f")]
pub(super) fn reduce16(v: &[__m512; 16]) -> __m512 {
    // Per 128-bit lane q: [a_q0 + a_q2, b_q0 + b_q2, a_q1 + a_q3, b_q1 + b_q3].
    let s: [__m512; 8] = std::array::from_fn(|i| {
        let (a, b) = (v[2 * i], v[2 * i + 1]);
        _mm512_add_ps(_mm512_unpacklo_ps(a, b), _mm512_unpackhi_ps(a, b))
    });
    // Per 128-bit lane q: the lane-q sums of four vectors.
    let t: [__m512; 4] = std::array::from_fn(|i| {
        let (x, y) = (s[2 * i], s[2 * i + 1]);
        _mm512_add_ps(
            _mm512_shuffle_ps::<0x44>(x, y),
            _mm512_shuffle_ps::<0xEE>(x, y),
        )
    });
    let pair = |x: __m512, y: __m512| {
        _mm512_add_ps(
            _mm512_shuffle_f32x4::<0x88>(x, y),
            _mm512_shuffle_f32x4::<0xDD>(x, y),
        )
    };
    pair(pair(t[0], t[1]), pair(t[2], t[3]))
}

/// `W = R^T R` (see [`super::Kernels::rtr`]): 4 x 4 blocks of column pairs `(i, j)`, `i >= j` by
/// blocks; a partial block repeats the last column (its extra results are not stored).
///
/// # Safety
/// avx512f must be available; `n > 0`, `p > 0`, `r.len() == n * p`, `w.len() == p * p`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn rtr(w: &mut [f32], r: &[f32], n: usize, p: usize) {
    let rp = r.as_ptr();
    let nfull = n / 16 * 16;
    let tail = tail_mask(n - nfull);
    let mut out = [0.0f32; 16];
    for jb in (0..p).step_by(4) {
        for ib in (jb..p).step_by(4) {
            // SAFETY: every column index is clamped to p - 1, so each column pointer starts a
            // column of n values; loads stay below n (full vectors) or are masked.
            unsafe {
                let ci: [*const f32; 4] = std::array::from_fn(|x| rp.add((ib + x).min(p - 1) * n));
                let cj: [*const f32; 4] = std::array::from_fn(|y| rp.add((jb + y).min(p - 1) * n));
                let mut acc = [_mm512_setzero_ps(); 16];
                let mut step = |off: usize, m: __mmask16| {
                    let a: [__m512; 4] =
                        std::array::from_fn(|x| _mm512_maskz_loadu_ps(m, ci[x].add(off)));
                    let b: [__m512; 4] =
                        std::array::from_fn(|y| _mm512_maskz_loadu_ps(m, cj[y].add(off)));
                    for x in 0..4 {
                        for y in 0..4 {
                            acc[4 * x + y] = _mm512_fmadd_ps(a[x], b[y], acc[4 * x + y]);
                        }
                    }
                };
                let mut k = 0;
                while k < nfull {
                    step(k, 0xffff);
                    k += 16;
                }
                if k < n {
                    step(k, tail);
                }
                // Lane 4 x + y is W[ib + x, jb + y] (= W[jb + y, ib + x]).
                let sums = reduce16(&acc);
                if ib > jb && ib + 4 <= p {
                    // A whole block off the diagonal: rows ib..ib + 4 of columns jb + y are
                    // lanes y, 4 + y, ...: the 4 x 4 transpose of the lanes; rows jb..jb + 4
                    // of columns ib + x are lanes 4 x..4 x + 4.
                    let t = _mm512_permutexvar_epi32(
                        _mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15),
                        _mm512_castps_si512(sums),
                    );
                    let t = _mm512_castsi512_ps(t);
                    let wp = w.as_mut_ptr();
                    // SAFETY: rows and columns ib..ib + 4 and jb..jb + 4 are < p.
                    let col = |c: usize, r: usize| wp.add(c * p + r);
                    _mm_storeu_ps(col(jb, ib), _mm512_extractf32x4_ps::<0>(t));
                    _mm_storeu_ps(col(jb + 1, ib), _mm512_extractf32x4_ps::<1>(t));
                    _mm_storeu_ps(col(jb + 2, ib), _mm512_extractf32x4_ps::<2>(t));
                    _mm_storeu_ps(col(jb + 3, ib), _mm512_extractf32x4_ps::<3>(t));
                    _mm_storeu_ps(col(ib, jb), _mm512_extractf32x4_ps::<0>(sums));
                    _mm_storeu_ps(col(ib + 1, jb), _mm512_extractf32x4_ps::<1>(sums));
                    _mm_storeu_ps(col(ib + 2, jb), _mm512_extractf32x4_ps::<2>(sums));
                    _mm_storeu_ps(col(ib + 3, jb), _mm512_extractf32x4_ps::<3>(sums));
                    continue;
                }
                _mm512_storeu_ps(out.as_mut_ptr(), sums);
            }
            // A diagonal or partial block: the lower-triangle entries one by one.
            for x in 0..(p - ib).min(4) {
                let i = ib + x;
                for y in 0..(i + 1 - jb).min(4) {
                    let j = jb + y;
                    w[j * p + i] = out[4 * x + y];
                    w[i * p + j] = out[4 * x + y];
                }
            }
        }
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

/// Pass 1 and 2 of [`super::Kernels::gram_update`].
///
/// # Safety
/// avx512f must be available; `g.len() == k * k`, `scale.len() == k`,
/// `code.starts.len() == k + 1`, every entry's patch `j` has a column in `e`
/// (`j * ld + k <= e.len()`).
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn gram_update(
    (g, ldg): (&mut [f32], usize),
    k: usize,
    scale: &[f32],
    weight: &[f32],
    (e, ld): (&[f32], usize),
    code: super::ByAtom<'_>,
) {
    let gp = g.as_mut_ptr();
    // Pass 1: M[:, c] = G[:, c] / 2 + sum kappa E[:, j], in registers per block of rows. A
    // column without entries is left as G[:, c] = 2 M[:, c] (weight[c] = 1/2 in pass 2).
    for c in 0..k {
        let entries = code.atom(c);
        if entries.is_empty() {
            continue;
        }
        // SAFETY: column c of g and every E column j hold k values (caller).
        unsafe {
            let col = gp.add(c * ldg);
            for (p, nv, last) in blocks(k) {
                combine_store(col, col, 0.5, p, nv, last, entries.len(), |t| {
                    let (j, kap) = entries[t];
                    (kap, e.as_ptr().add(j * ld))
                });
            }
        }
    }
    // Pass 2: G' = S (M + M^T) S on the upper block triangle of 16 x 16 tiles, each result
    // tile and its transpose written.
    let mut cb = 0;
    while cb < k {
        let nc = (k - cb).min(16);
        let mut rb = 0;
        while rb <= cb {
            let nr = (k - rb).min(16);
            // SAFETY: the tile's rows and columns are < k (caller's shapes).
            unsafe {
                if nc == 16 && nr == 16 {
                    sym_tile::<true>(gp, ldg, scale, weight, rb, cb, 16, 16);
                } else {
                    sym_tile::<false>(gp, ldg, scale, weight, rb, cb, nr, nc);
                }
            }
            rb += 16;
        }
        cb += 16;
    }
}

/// One tile pair of pass 2 of [`gram_update`]: upper tile (rows `rb..rb + nr`, columns
/// `cb..cb + nc`) and, off the diagonal, its mirror. `FULL` (a 16 x 16 tile) makes every
/// loop a fixed 16 steps, so the tile stays in registers.
///
/// # Safety
/// avx512f; `rb <= cb`, `rb + nr <= k`, `cb + nc <= k`, `g` is `k x k` at `gp` with column
/// stride `ld`, `scale` and `weight` hold `k` values; `nr == nc == 16` if `FULL`.
#[allow(clippy::too_many_arguments)]
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn sym_tile<const FULL: bool>(
    gp: *mut f32,
    ld: usize,
    scale: &[f32],
    weight: &[f32],
    rb: usize,
    cb: usize,
    nr: usize,
    nc: usize,
) {
    let (nr, nc) = if FULL { (16, 16) } else { (nr, nc) };
    let (mr, mc) = if FULL {
        (0xffff, 0xffff)
    } else {
        (tail_mask_or_full(nr), tail_mask_or_full(nc))
    };
    let mut t = [_mm512_setzero_ps(); 16];
    // SAFETY: masked lanes are rows rb + lane < k (upper tile, columns cb + i < k) and rows
    // cb + lane < k (lower tile, columns rb + l < k): all offsets < ld * (k - 1) + k.
    unsafe {
        // t = the lower tile (the upper one on the diagonal), transposed: t[i] lane l is
        // M[cb + i, rb + l].
        if rb == cb {
            for (i, v) in t.iter_mut().enumerate().take(nc) {
                *v = _mm512_maskz_loadu_ps(mr, gp.add((cb + i) * ld + rb));
            }
        } else {
            for (l, v) in t.iter_mut().enumerate().take(nr) {
                *v = _mm512_maskz_loadu_ps(mc, gp.add((rb + l) * ld + cb));
            }
        }
        transpose16(&mut t);
        let sr = _mm512_maskz_loadu_ps(mr, scale.as_ptr().add(rb));
        let wr = _mm512_maskz_loadu_ps(mr, weight.as_ptr().add(rb));
        for (i, v) in t.iter_mut().enumerate().take(nc) {
            let ptr = gp.add((cb + i) * ld + rb);
            let u = _mm512_maskz_loadu_ps(mr, ptr);
            let s = _mm512_mul_ps(_mm512_set1_ps(*scale.get_unchecked(cb + i)), sr);
            let wc = _mm512_set1_ps(*weight.get_unchecked(cb + i));
            let m = _mm512_add_ps(_mm512_mul_ps(u, wc), _mm512_mul_ps(*v, wr));
            *v = _mm512_mul_ps(s, m);
            _mm512_mask_storeu_ps(ptr, mr, *v);
        }
        if rb != cb {
            transpose16(&mut t);
            for (l, v) in t.iter().enumerate().take(nr) {
                _mm512_mask_storeu_ps(gp.add((rb + l) * ld + cb), mc, *v);
            }
        }
    }
}
