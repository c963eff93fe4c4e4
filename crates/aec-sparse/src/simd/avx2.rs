//! The AVX2 + FMA kernels (8 `f32` lanes, `vmaskmovps` tails). Every function needs avx2 and
//! fma at run time: the dispatch in [`super::Kernels`] calls them only for `Level::Avx2`.

use std::arch::x86_64::*;

/// The first `lanes` (`1..=8`) lanes of a vector: a full vector uses plain loads and stores,
/// a partial one `vmaskmovps` (masked-out lanes read as zero and are never written, so they
/// may lie outside the slice).
#[derive(Clone, Copy)]
struct Tail {
    mask: __m256i,
    full: bool,
}

impl Tail {
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn new(lanes: usize) -> Self {
        debug_assert!((1..=8).contains(&lanes));
        Self {
            mask: _mm256_cmpgt_epi32(
                _mm256_set1_epi32(lanes as i32),
                _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
            ),
            full: lanes == 8,
        }
    }

    /// # Safety
    /// avx2; the tail's lanes at `p` are readable.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn load(self, p: *const f32) -> __m256 {
        // SAFETY: the caller's.
        unsafe {
            if self.full {
                _mm256_loadu_ps(p)
            } else {
                _mm256_maskload_ps(p, self.mask)
            }
        }
    }

    /// # Safety
    /// avx2; the tail's lanes at `p` are writable.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn store(self, p: *mut f32, v: __m256) {
        // SAFETY: the caller's.
        unsafe {
            if self.full {
                _mm256_storeu_ps(p, v)
            } else {
                _mm256_maskstore_ps(p, self.mask, v)
            }
        }
    }
}

/// Sum of the 8 lanes.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn hsum(v: __m256) -> f32 {
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    _mm_cvtss_f32(_mm_add_ss(s, _mm_movehdup_ps(s)))
}

/// One 8-lane step of the fused update + running argmax; `valid` selects the lanes that may
/// win (all ones except in a tail).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn step<const UPDATE: bool>(
    (vc, vg, va): (__m256, __m256, __m256),
    best: &mut __m256,
    best_idx: &mut __m256i,
    idx: __m256i,
    valid: __m256,
) -> __m256 {
    let r = if UPDATE {
        _mm256_fnmadd_ps(va, vg, vc)
    } else {
        vc
    };
    let ab = _mm256_andnot_ps(_mm256_set1_ps(-0.0), r);
    let gt = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(ab, *best), valid);
    *best = _mm256_blendv_ps(*best, ab, gt);
    *best_idx = _mm256_castps_si256(_mm256_blendv_ps(
        _mm256_castsi256_ps(*best_idx),
        _mm256_castsi256_ps(idx),
        gt,
    ));
    r
}

/// Running argmax |.| state of one column: two accumulators (even/odd 8-lane blocks).
#[derive(Clone, Copy)]
struct Argmax {
    best: [__m256; 2],
    idx_best: [__m256i; 2],
}

impl Argmax {
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn new() -> Self {
        Self {
            best: [_mm256_set1_ps(-1.0); 2],
            idx_best: [_mm256_setzero_si256(); 2],
        }
    }

    /// The index of the largest value, the smallest index on ties (branch-free: the
    /// accumulators merged, then a max and a min-index butterfly over the lanes).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn finish(self) -> usize {
        let [b0, b1] = self.best;
        let [i0, i1] = self.idx_best;
        let take1 = _mm256_or_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(b1, b0),
            _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_EQ_OQ>(b1, b0),
                _mm256_castsi256_ps(_mm256_cmpgt_epi32(i0, i1)),
            ),
        );
        let best = _mm256_blendv_ps(b0, b1, take1);
        let idx = _mm256_castps_si256(_mm256_blendv_ps(
            _mm256_castsi256_ps(i0),
            _mm256_castsi256_ps(i1),
            take1,
        ));
        let m = _mm256_max_ps(best, _mm256_permute2f128_ps::<1>(best, best));
        let m = _mm256_max_ps(m, _mm256_permute_ps::<0b0100_1110>(m));
        let m = _mm256_max_ps(m, _mm256_permute_ps::<0b1011_0001>(m));
        let is_max = _mm256_cmp_ps::<_CMP_EQ_OQ>(best, m);
        let cand = _mm256_castps_si256(_mm256_blendv_ps(
            _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX)),
            _mm256_castsi256_ps(idx),
            is_max,
        ));
        let c = _mm256_min_epi32(cand, _mm256_permute2x128_si256::<1>(cand, cand));
        let c = _mm256_min_epi32(c, _mm256_shuffle_epi32::<0b0100_1110>(c));
        let c = _mm256_min_epi32(c, _mm256_shuffle_epi32::<0b1011_0001>(c));
        _mm256_cvtsi256_si32(c) as usize
    }
}

/// With `UPDATE`: `c -= a * g` over `s` columns of `n` values each, then argmax |c| of
/// each; without: argmax |c| only (`g` and `a` unused, `c` not written). Blocks of 16
/// values (two accumulators), then up to two tails of <= 8 through accumulator 0 (indices
/// grow, so first-on-ties is kept).
///
/// # Safety
/// avx2 and fma; `c[s]` (and `g[s]` if `UPDATE`) valid for `n > 0` values; when `UPDATE`,
/// `c[s]` writable, aliasing neither the other column nor any `g`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn axpy_argmax_abs<const UPDATE: bool, const S: usize>(
    c: [*mut f32; S],
    a: [f32; S],
    g: [*const f32; S],
    n: usize,
) -> [usize; S] {
    let va = a.map(|a| _mm256_set1_ps(a));
    let mut acc = [Argmax::new(); S];
    let mut idx0 = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mut idx1 = _mm256_add_epi32(idx0, _mm256_set1_epi32(8));
    let step16 = _mm256_set1_epi32(16);
    let all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    let mut p = 0usize;
    while p + 16 <= n {
        for s in 0..S {
            let st = &mut acc[s];
            // SAFETY: p + 16 <= n.
            unsafe {
                let c0 = _mm256_loadu_ps(c[s].add(p));
                let c1 = _mm256_loadu_ps(c[s].add(p + 8));
                let (g0, g1) = if UPDATE {
                    (
                        _mm256_loadu_ps(g[s].add(p)),
                        _mm256_loadu_ps(g[s].add(p + 8)),
                    )
                } else {
                    (c0, c1)
                };
                let [b0, b1] = &mut st.best;
                let [i0, i1] = &mut st.idx_best;
                let r0 = step::<UPDATE>((c0, g0, va[s]), b0, i0, idx0, all);
                let r1 = step::<UPDATE>((c1, g1, va[s]), b1, i1, idx1, all);
                if UPDATE {
                    _mm256_storeu_ps(c[s].add(p), r0);
                    _mm256_storeu_ps(c[s].add(p + 8), r1);
                }
            }
        }
        idx0 = _mm256_add_epi32(idx0, step16);
        idx1 = _mm256_add_epi32(idx1, step16);
        p += 16;
    }
    while p < n {
        let tail = Tail::new((n - p).min(8));
        let valid = _mm256_castsi256_ps(tail.mask);
        for s in 0..S {
            let st = &mut acc[s];
            // SAFETY: the tail's lanes p + lane < n.
            unsafe {
                let vc = tail.load(c[s].add(p));
                let vg = if UPDATE { tail.load(g[s].add(p)) } else { vc };
                let r = step::<UPDATE>(
                    (vc, vg, va[s]),
                    &mut st.best[0],
                    &mut st.idx_best[0],
                    idx0,
                    valid,
                );
                if UPDATE {
                    tail.store(c[s].add(p), r);
                }
            }
        }
        idx0 = _mm256_add_epi32(idx0, _mm256_set1_epi32(8));
        p += 8;
    }
    acc.map(|st| st.finish())
}

/// Vectors per register block of the sparse combinations (96 values: 12 accumulators, the
/// broadcast coefficient and a load in the 16 ymm registers).
const BLOCK_VECS: usize = 12;

/// `acc[v] = base_scale * base[p + 8 v..]` for `v < NV` (the last vector `last`;
/// `base_scale` 1 or a power of two, so exact; 0 starts from zero without reading `base`),
/// then for each term `acc[v] += coef * src[p + 8 v..]`; the block stays in registers across
/// all terms. Stores `acc` at `out + p` and returns the lane-wise sum of squares.
///
/// # Safety
/// avx2 and fma; `base` (unless `base_scale == 0`), `out` and every `term(t).1` valid for
/// `p + 8 (NV - 1) + lanes(last)` values.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn combine_store_n<const NV: usize>(
    out: *mut f32,
    (base, base_scale): (*const f32, f32),
    p: usize,
    last: Tail,
    terms: usize,
    term: &impl Fn(usize) -> (f32, *const f32),
) -> __m256 {
    let mut acc = [_mm256_setzero_ps(); NV];
    let full = Tail::new(8);
    let tail = |v: usize| if v + 1 == NV { last } else { full };
    // SAFETY (all accesses): offsets p + 8 v with v < NV, the last vector by its tail.
    unsafe {
        if base_scale != 0.0 {
            let vs = _mm256_set1_ps(base_scale);
            for (v, a) in acc.iter_mut().enumerate() {
                *a = _mm256_mul_ps(vs, tail(v).load(base.add(p + 8 * v)));
            }
        }
        for t in 0..terms {
            let (c, src) = term(t);
            let vc = _mm256_set1_ps(c);
            for (v, a) in acc.iter_mut().enumerate() {
                *a = _mm256_fmadd_ps(vc, tail(v).load(src.add(p + 8 * v)), *a);
            }
        }
        let mut sq = _mm256_setzero_ps();
        for (v, a) in acc.iter().enumerate() {
            tail(v).store(out.add(p + 8 * v), *a);
            sq = _mm256_fmadd_ps(*a, *a, sq);
        }
        sq
    }
}

/// [`combine_store_n`] for `nv` (`1..=BLOCK_VECS`) vectors, the last with `last` lanes.
///
/// # Safety
/// As [`combine_store_n`] with `NV = nv`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn combine_store(
    out: *mut f32,
    base: (*const f32, f32),
    (p, nv, last): (usize, usize, usize),
    terms: usize,
    term: impl Fn(usize) -> (f32, *const f32),
) -> __m256 {
    let last = Tail::new(last);
    macro_rules! dispatch {
        ($($v:literal)*) => {
            match nv {
                // SAFETY: as the caller's, with NV = nv.
                $($v => unsafe { combine_store_n::<$v>(out, base, p, last, terms, &term) },)*
                _ => unreachable!("blocks have 1..=BLOCK_VECS vectors"),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9 10 11 12)
}

/// Blocks of up to `BLOCK_VECS` vectors over `0..n`: `(start, vectors, lanes of the last)`.
fn blocks(n: usize) -> impl Iterator<Item = (usize, usize, usize)> {
    (0..n).step_by(8 * BLOCK_VECS).map(move |p| {
        let len = (n - p).min(8 * BLOCK_VECS);
        let nv = len.div_ceil(8);
        (p, nv, len - 8 * (nv - 1))
    })
}

/// # Safety
/// avx2 and fma; `out.len() == x.len()`; every `atoms[t]` is an atom of `dict`
/// (`(atoms[t] + 1) * n <= dict.len()`); `atoms.len() == coefs.len()`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn residual(
    out: &mut [f32],
    x: &[f32],
    dict: &[f32],
    atoms: &[usize],
    coefs: &[f32],
) -> (f32, f32) {
    let n = x.len();
    let (mut rr, mut xx) = (_mm256_setzero_ps(), _mm256_setzero_ps());
    for (p, nv, last) in blocks(n) {
        // SAFETY: x, out and every atom hold p + 8 (nv - 1) + lanes(last) <= n values.
        unsafe {
            let sq = combine_store(
                out.as_mut_ptr(),
                (x.as_ptr(), 1.0),
                (p, nv, last),
                atoms.len(),
                |t| (-coefs[t], dict.as_ptr().add(atoms[t] * n)),
            );
            rr = _mm256_add_ps(rr, sq);
            for v in 0..nv {
                let t = Tail::new(if v + 1 == nv { last } else { 8 });
                let xv = t.load(x.as_ptr().add(p + 8 * v));
                xx = _mm256_fmadd_ps(xv, xv, xx);
            }
        }
    }
    (hsum(rr), hsum(xx))
}

/// # Safety
/// avx2 and fma; every entry's column `j` is in `cols` (`(j + 1) * out.len() <= cols.len()`).
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn sparse_sum(out: &mut [f32], entries: &[(usize, f32)], cols: &[f32]) {
    let n = out.len();
    for blk in blocks(n) {
        // SAFETY: every column holds the block's lanes; `out` is not read (scale 0).
        unsafe {
            let o = out.as_mut_ptr();
            combine_store(o, (o, 0.0), blk, entries.len(), |t| {
                let (j, kap) = entries[t];
                (kap, cols.as_ptr().add(j * n))
            });
        }
    }
}

/// # Safety
/// avx2 and fma; every entry's column `j` is in `residual`
/// (`(j + 1) * atom.len() <= residual.len()`).
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn update_atom(
    atom: &mut [f32],
    s: f32,
    entries: &[(usize, f32)],
    residual: &[f32],
) -> f32 {
    let n = atom.len();
    let mut sq = _mm256_setzero_ps();
    for blk in blocks(n) {
        // SAFETY: the atom and every residual column hold the block's lanes.
        unsafe {
            let a = atom.as_mut_ptr();
            let q = combine_store(a, (a, 1.0), blk, entries.len(), |t| {
                let (j, kap) = entries[t];
                (s * kap, residual.as_ptr().add(j * n))
            });
            sq = _mm256_add_ps(sq, q);
        }
    }
    hsum(sq)
}

/// In-register transpose of an 8 x 8 tile (`r[i]` lane `l` becomes `r[l]` lane `i`).
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) fn transpose8(r: &mut [__m256; 8]) {
    let t: [__m256; 8] = std::array::from_fn(|i| {
        let (a, b) = (r[2 * (i / 2)], r[2 * (i / 2) + 1]);
        if i % 2 == 0 {
            _mm256_unpacklo_ps(a, b)
        } else {
            _mm256_unpackhi_ps(a, b)
        }
    });
    // s[4 h + q]: from t[4 h..4 h + 4].
    let s: [__m256; 8] = std::array::from_fn(|i| {
        let (h, q) = (i / 4, i % 4);
        let (a, b) = (t[4 * h + q / 2], t[4 * h + q / 2 + 2]);
        if q % 2 == 0 {
            _mm256_shuffle_ps::<0x44>(a, b)
        } else {
            _mm256_shuffle_ps::<0xEE>(a, b)
        }
    });
    for q in 0..4 {
        r[q] = _mm256_permute2f128_ps::<0x20>(s[q], s[4 + q]);
        r[4 + q] = _mm256_permute2f128_ps::<0x31>(s[q], s[4 + q]);
    }
}

/// 8 x 8 tiles: each lower tile transposed onto its upper mirror; on the diagonal tiles the
/// lanes above the diagonal come from the transpose.
///
/// # Safety
/// avx2 and fma; `w.len() == p * p`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn mirror_lower(w: &mut [f32], p: usize) {
    let wp = w.as_mut_ptr();
    for cb in (0..p).step_by(8) {
        let nc = (p - cb).min(8);
        let tc = Tail::new(nc);
        for rb in (0..=cb).step_by(8) {
            let mut t = [_mm256_setzero_ps(); 8];
            // SAFETY: lower tile: columns rb + l < p, rows cb + lane < p (by the tail);
            // upper stores: columns cb + i < p, rows rb + lane < p (lanes l < i on the
            // diagonal). All offsets < p * p.
            unsafe {
                let nl = if rb == cb { nc } else { 8 };
                for (l, v) in t.iter_mut().enumerate().take(nl) {
                    *v = tc.load(wp.add((rb + l) * p + cb));
                }
                transpose8(&mut t);
                for (i, v) in t.iter().enumerate().take(nc) {
                    let ptr = wp.add((cb + i) * p + rb);
                    if rb == cb {
                        if i > 0 {
                            Tail::new(i).store(ptr, *v);
                        }
                    } else {
                        _mm256_storeu_ps(ptr, *v);
                    }
                }
            }
        }
    }
}

/// # Safety
/// avx2 and fma; `ab < k <= ld`, `e.len() >= ld * (p - 1) + k`,
/// `vblk.len() >= min(16, k - ab) * p`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn combine_transposed(
    e: &mut [f32],
    (k, ld, p): (usize, usize, usize),
    ab: usize,
    alpha: f32,
    beta: f32,
    vblk: &[f32],
) {
    let (va, vb) = (_mm256_set1_ps(alpha), _mm256_set1_ps(beta));
    let na_all = (k - ab).min(16);
    // Two halves of up to 8 rows of the 16-row block.
    for h in 0..na_all.div_ceil(8) {
        let na = (na_all - 8 * h).min(8);
        let trow = Tail::new(na);
        for jb in (0..p).step_by(8) {
            let nj = (p - jb).min(8);
            let tj = Tail::new(nj);
            let mut t = [_mm256_setzero_ps(); 8];
            // SAFETY: vblk rows 8 h + i < na_all, lanes jb + lane < p (by the tail); e
            // offsets (jb + l) * ld + ab + 8 h + lane with l < nj, lane < na are inside
            // the k rows of column jb + l < p.
            unsafe {
                for (i, v) in t.iter_mut().enumerate().take(na) {
                    *v = tj.load(vblk.as_ptr().add((8 * h + i) * p + jb));
                }
                transpose8(&mut t);
                for (l, v) in t.iter().enumerate().take(nj) {
                    let ptr = e.as_mut_ptr().add((jb + l) * ld + ab + 8 * h);
                    let x = trow.load(ptr);
                    trow.store(ptr, _mm256_fmadd_ps(va, x, _mm256_mul_ps(vb, *v)));
                }
            }
        }
    }
}

/// # Safety
/// avx2 and fma; as [`super::Kernels::pack_panel`]'s checks.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn pack_panel(dst: &mut [f32], d: &[f32], (n, k): (usize, usize), panel: usize) {
    const P: usize = super::PANEL;
    for h in 0..P / 8 {
        let a0 = panel * P + 8 * h;
        let na = k.saturating_sub(a0).min(8);
        for ib in (0..n).step_by(8) {
            let ni = (n - ib).min(8);
            let tail = Tail::new(ni);
            let mut t = [_mm256_setzero_ps(); 8];
            // SAFETY: atoms a0 + l < k, dimensions ib + lane < n (by the tail): inside d;
            // stores at (ib + i) P + 8 h + lane with i < ni, lane < 8: inside dst (P n
            // values).
            unsafe {
                for (l, v) in t.iter_mut().enumerate().take(na) {
                    *v = tail.load(d.as_ptr().add((a0 + l) * n + ib));
                }
                transpose8(&mut t);
                for (i, v) in t.iter().enumerate().take(ni) {
                    _mm256_storeu_ps(dst.as_mut_ptr().add((ib + i) * P + 8 * h), *v);
                }
            }
        }
    }
}

/// Patches per block of [`panel_corr`] (2 x 6 accumulators, two atom vectors and the
/// broadcast patch value: 15 of the 16 ymm registers).
const CORR_NJ: usize = 6;

/// One block of [`panel_corr`]: `rows` (`1..=16`) atoms of one half panel x `NJ` patches,
/// accumulated over the `n` dimensions in 2 x `NJ` registers.
///
/// # Safety
/// avx2 and fma; `panel` points at a half of a packed panel of `n` dimensions (row stride
/// `PANEL`), `x` at `NJ` columns of `n` values, `c` at `NJ` columns (stride `ldc`) whose
/// first `rows` values are writable.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn corr_block<const NJ: usize>(
    (c, ldc): (*mut f32, usize),
    panel: *const f32,
    x: *const f32,
    n: usize,
    rows: usize,
) {
    let mut acc = [[_mm256_setzero_ps(); 2]; NJ];
    // SAFETY: offsets i < n within the panel and the columns; the stores by tails of the
    // `rows` valid values (caller).
    unsafe {
        for i in 0..n {
            let d0 = _mm256_loadu_ps(panel.add(i * super::PANEL));
            let d1 = _mm256_loadu_ps(panel.add(i * super::PANEL + 8));
            for (jj, a) in acc.iter_mut().enumerate() {
                let xv = _mm256_broadcast_ss(&*x.add(jj * n + i));
                a[0] = _mm256_fmadd_ps(d0, xv, a[0]);
                a[1] = _mm256_fmadd_ps(d1, xv, a[1]);
            }
        }
        for (jj, a) in acc.iter().enumerate() {
            Tail::new(rows.min(8)).store(c.add(jj * ldc), a[0]);
            if rows > 8 {
                Tail::new(rows - 8).store(c.add(jj * ldc + 8), a[1]);
            }
        }
    }
}

/// Rows `pi * PANEL..` of `C = D^T X` from the packed panel, one half (16 atoms, 16 KB of
/// the panel) at a time over all patches.
///
/// # Safety
/// avx2 and fma; as [`super::Kernels::corr`]'s checks, `panel` packed from panel
/// `pi < k / PANEL`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn panel_corr(
    (c, ldc): (&mut [f32], usize),
    panel: &[f32],
    x: &[f32],
    (n, k, p): (usize, usize, usize),
    pi: usize,
) {
    for h in 0..2 {
        let a0 = pi * super::PANEL + 16 * h;
        if a0 >= k {
            break;
        }
        let rows = (k - a0).min(16);
        for j0 in (0..p).step_by(CORR_NJ) {
            // SAFETY: columns j0..j0 + nj of x and c exist (j0 + nj <= p); rows a0 + r < k
            // by `rows`; the panel holds n dimensions of PANEL values.
            unsafe {
                let cp = (c.as_mut_ptr().add(j0 * ldc + a0), ldc);
                let xp = x.as_ptr().add(j0 * n);
                let pp = panel.as_ptr().add(16 * h);
                macro_rules! dispatch {
                    ($($v:literal)*) => {
                        match (p - j0).min(CORR_NJ) {
                            $($v => corr_block::<$v>(cp, pp, xp, n, rows),)*
                            _ => unreachable!("blocks have 1..=CORR_NJ patches"),
                        }
                    };
                }
                dispatch!(1 2 3 4 5 6);
            }
        }
    }
}

/// Pass 1 and 2 of [`super::Kernels::gram_update`] (8 x 8 tiles in pass 2).
///
/// # Safety
/// avx2 and fma; as the checks of [`super::Kernels::gram_update`].
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn gram_update(
    (g, ldg): (&mut [f32], usize),
    k: usize,
    scale: &[f32],
    weight: &[f32],
    (e, ld): (&[f32], usize),
    code: super::ByAtom<'_>,
) {
    let gp = g.as_mut_ptr();
    // Pass 1: M[:, c] = G[:, c] / 2 + sum kappa E[:, j], in registers per block of rows.
    for c in 0..k {
        let entries = code.atom(c);
        if entries.is_empty() {
            continue;
        }
        // SAFETY: column c of g and every E column j hold k values (caller).
        unsafe {
            let col = gp.add(c * ldg);
            for blk in blocks(k) {
                combine_store(col, (col, 0.5), blk, entries.len(), |t| {
                    let (j, kap) = entries[t];
                    (kap, e.as_ptr().add(j * ld))
                });
            }
        }
    }
    // Pass 2: G' = S (M + M^T) S on the upper block triangle of 8 x 8 tiles, each result
    // tile and its transpose written.
    for cb in (0..k).step_by(8) {
        let nc = (k - cb).min(8);
        for rb in (0..=cb).step_by(8) {
            let nr = (k - rb).min(8);
            // SAFETY: the tile's rows and columns are < k (caller's shapes).
            unsafe {
                if nc == 8 && nr == 8 {
                    sym_tile::<true>((gp, ldg), scale, weight, (rb, cb), (8, 8));
                } else {
                    sym_tile::<false>((gp, ldg), scale, weight, (rb, cb), (nr, nc));
                }
            }
        }
    }
}

/// One tile pair of pass 2 of [`gram_update`]: upper tile (rows `rb..rb + nr`, columns
/// `cb..cb + nc`) and, off the diagonal, its mirror. `FULL`: an 8 x 8 tile.
///
/// # Safety
/// avx2 and fma; `rb <= cb`, `rb + nr <= k`, `cb + nc <= k`, `g` is `k x k` at `gp` with
/// column stride `ld`, `scale` and `weight` hold `k` values; `nr == nc == 8` if `FULL`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn sym_tile<const FULL: bool>(
    (gp, ld): (*mut f32, usize),
    scale: &[f32],
    weight: &[f32],
    (rb, cb): (usize, usize),
    (nr, nc): (usize, usize),
) {
    let (nr, nc) = if FULL { (8, 8) } else { (nr, nc) };
    let (tr, tc) = (Tail::new(nr), Tail::new(nc));
    let mut t = [_mm256_setzero_ps(); 8];
    // SAFETY: the tails keep rows rb + lane < k (upper tile, columns cb + i < k) and rows
    // cb + lane < k (lower tile, columns rb + l < k): all offsets < ld * (k - 1) + k.
    unsafe {
        // t = the lower tile (the upper one on the diagonal), transposed: t[i] lane l is
        // M[cb + i, rb + l].
        if rb == cb {
            for (i, v) in t.iter_mut().enumerate().take(nc) {
                *v = tr.load(gp.add((cb + i) * ld + rb));
            }
        } else {
            for (l, v) in t.iter_mut().enumerate().take(nr) {
                *v = tc.load(gp.add((rb + l) * ld + cb));
            }
        }
        transpose8(&mut t);
        let sr = tr.load(scale.as_ptr().add(rb));
        let wr = tr.load(weight.as_ptr().add(rb));
        for (i, v) in t.iter_mut().enumerate().take(nc) {
            let ptr = gp.add((cb + i) * ld + rb);
            let u = tr.load(ptr);
            let s = _mm256_mul_ps(_mm256_set1_ps(*scale.get_unchecked(cb + i)), sr);
            let wc = _mm256_set1_ps(*weight.get_unchecked(cb + i));
            let m = _mm256_add_ps(_mm256_mul_ps(u, wc), _mm256_mul_ps(*v, wr));
            *v = _mm256_mul_ps(s, m);
            tr.store(ptr, *v);
        }
        if rb != cb {
            transpose8(&mut t);
            for (l, v) in t.iter().enumerate().take(nr) {
                tc.store(gp.add((rb + l) * ld + cb), *v);
            }
        }
    }
}
