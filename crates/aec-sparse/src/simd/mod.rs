//! Explicit SIMD kernels of the pursuit and the sparse updates: AVX-512F or AVX2 + FMA (the
//! best one detected at run time) with a portable scalar fallback. All paths compute the same
//! thing; the SIMD paths use fused multiply-add, so results differ from the scalar path only by
//! rounding (tested in `tests.rs`, per kernel, and in `coder.rs`, for a whole coder).
//!
//! Argmax semantics (all paths): the index of the largest `|c_i|`, the first one on ties.
//!
//! # Layout
//!
//! This file holds the kernels of the level detected at run time ([`Kernels`]), the shared types
//! ([`ByAtom`], [`PANEL`]) and the crate's interface to the kernels: one method of [`Kernels`] per
//! operation, which checks the shapes and dispatches. Each instruction set's kernels are in
//! their own file: `scalar.rs` (portable, the reference), `avx2.rs` (AVX2 + FMA) and
//! `avx512.rs` (AVX-512F), all called only from here.

use aec_simd::Level;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};

mod scalar;
mod streaming;

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(target_arch = "x86_64")]
mod avx512;

#[cfg(test)]
mod tests;

/// The kernels of one [`Level`] that this CPU runs: constructed only by [`Kernels::new`] (and
/// [`Kernels::detected`]), which check the CPU, so that the dispatch below may call that level's
/// `#[target_feature]` functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Kernels(Level);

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

/// Atoms per panel of the packed dictionary of [`Self::corr`] (two AVX-512 vectors).
pub(crate) const PANEL: usize = 32;

impl Default for Kernels {
    fn default() -> Self {
        Self::PORTABLE
    }
}

impl Kernels {
    /// The portable kernels (any CPU).
    pub(crate) const PORTABLE: Kernels = Kernels(Level::Portable);

    /// The kernels of `level`, if this CPU runs it (tests only: the coder uses the detected
    /// level).
    #[cfg(test)]
    pub(crate) fn new(level: Level) -> Option<Self> {
        level.runs_here().then_some(Self(level))
    }

    /// The kernels of the widest level this CPU runs.
    pub(crate) fn detected() -> Self {
        Self(Level::detected())
    }

    /// The level.
    #[cfg(test)]
    pub(crate) fn level(self) -> Level {
        self.0
    }

    /// Index of the largest `|c_i|` (first on ties). `c` must be non-empty.
    #[inline]
    pub(crate) fn argmax_abs(self, c: &[f32]) -> usize {
        match self.0 {
            // SAFETY: `Avx2` is only constructed after run-time detection of avx2 and fma; `c`
            // is only read.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe {
                avx2::axpy_argmax_abs::<false, 1>(
                    [c.as_ptr().cast_mut()],
                    [0.0],
                    [c.as_ptr()],
                    c.len(),
                )[0]
            },
            // SAFETY: `Avx512` is only constructed after run-time detection of avx512f.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe {
                avx512::axpy_argmax_abs::<false>(c.as_ptr().cast_mut(), 0.0, c.as_ptr(), c.len())
            },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::argmax_abs(c),
        }
    }

    /// `c -= a * g`, then return the index of the largest `|c_i|` (first on ties).
    /// `c` and `g` must have the same non-zero length.
    #[inline]
    pub(crate) fn sub_scaled_argmax_abs(self, c: &mut [f32], a: f32, g: &[f32]) -> usize {
        assert_eq!(c.len(), g.len());
        match self.0 {
            // SAFETY: avx2 and fma detected; lengths checked above; `c` and `g` do not alias.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe {
                avx2::axpy_argmax_abs::<true, 1>([c.as_mut_ptr()], [a], [g.as_ptr()], c.len())[0]
            },
            // SAFETY: avx512f detected; lengths checked above; `c` and `g` do not alias
            // (`&mut` and `&`).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe {
                avx512::axpy_argmax_abs::<true>(c.as_mut_ptr(), a, g.as_ptr(), c.len())
            },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::sub_scaled_argmax_abs(c, a, g),
        }
    }

    /// [`Self::sub_scaled_argmax_abs`] on two independent columns in one pass (more memory and
    /// instruction-level parallelism for the pursuit); the same results as two calls.
    #[inline]
    pub(crate) fn sub_scaled_argmax_abs2(
        self,
        c0: &mut [f32],
        a0: f32,
        g0: &[f32],
        c1: &mut [f32],
        a1: f32,
        g1: &[f32],
    ) -> (usize, usize) {
        let n = c0.len();
        assert!(c1.len() == n && g0.len() == n && g1.len() == n);
        match self.0 {
            // SAFETY: avx2 and fma detected; lengths checked above; the `&mut` columns alias
            // nothing.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => {
                let [i0, i1] = unsafe {
                    avx2::axpy_argmax_abs::<true, 2>(
                        [c0.as_mut_ptr(), c1.as_mut_ptr()],
                        [a0, a1],
                        [g0.as_ptr(), g1.as_ptr()],
                        n,
                    )
                };
                (i0, i1)
            }
            // SAFETY: avx512f detected; lengths checked above; the `&mut` columns alias nothing.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe {
                avx512::axpy_argmax_abs2(
                    [c0.as_mut_ptr(), c1.as_mut_ptr()],
                    [a0, a1],
                    [g0.as_ptr(), g1.as_ptr()],
                    n,
                )
            },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => (
                scalar::sub_scaled_argmax_abs(c0, a0, g0),
                scalar::sub_scaled_argmax_abs(c1, a1, g1),
            ),
        }
    }

    /// `y += a * x`. `y` and `x` must have the same length.
    #[inline]
    pub(crate) fn axpy(self, y: &mut [f32], a: f32, x: &[f32]) {
        assert_eq!(y.len(), x.len());
        match self.0 {
            Level::Avx2 => self.0.vectorize(streaming::Axpy { y, a, x }),
            // SAFETY: avx512f detected; lengths checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::axpy(y, a, x) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::axpy(y, a, x),
        }
    }

    /// `e[j * ld + ab + i] = alpha * e[j * ld + ab + i] + beta * vblk[i * p + j]` for `j < p` and
    /// `i < min(16, k - ab)`: adds the transpose of a block of (at most) 16 columns of length `p`
    /// to rows `ab..` of the `k x p` column-major `e` with column stride `ld >= k` (in-register
    /// 16 x 16 transposes).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn combine_transposed(
        self,
        e: &mut [f32],
        (k, ld, p): (usize, usize, usize),
        ab: usize,
        alpha: f32,
        beta: f32,
        vblk: &[f32],
    ) {
        assert!(ab < k && k <= ld && p > 0 && e.len() >= ld * (p - 1) + k);
        assert!(vblk.len() >= (k - ab).min(16) * p);
        match self.0 {
            // SAFETY: avx2 and fma detected; bounds checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe {
                avx2::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk)
            },
            // SAFETY: avx512f detected; bounds checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe {
                avx512::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk)
            },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk),
        }
    }

    /// Symmetric scaled Gram update of a `k x k` column-major matrix `g` (column stride `ldg >= k`;
    /// the padding rows are not touched) with `H = E Coef^T` formed
    /// on the fly (never stored): `g'[r, c] = scale[r] * scale[c] * (m[r, c] + m[c, r])` with
    /// `m[r, c] = g[r, c] / 2 + h(r, c)`, `h(r, c) = sum_{(j, kappa) in code.atom(c)} kappa *
    /// e[j * ld + r]` (`e` is `k x P` column-major with column stride `ld >= k`). For a symmetric `g` this is
    /// `S (G + H + H^T) S`. Two passes: `M = G / 2 + H` column by column (each `H` column a sum
    /// of whole `E` columns, streamed), then `M + M^T` on pairs of 16 x 16 tiles, scaled and
    /// written to both tiles, so the result is exactly symmetric. A column without entries is
    /// not touched by the first pass (it stays `2 M`): `weight` (`k` values, a workspace filled
    /// here) holds the factor 1 or 1/2 that turns the stored column into `M`.
    #[inline]
    pub(crate) fn gram_update(
        self,
        (g, ldg): (&mut [f32], usize),
        k: usize,
        scale: &[f32],
        weight: &mut [f32],
        (e, ld): (&[f32], usize),
        code: ByAtom<'_>,
    ) {
        assert!(k > 0 && ldg >= k && g.len() >= ldg * (k - 1) + k);
        assert!(ld >= k);
        assert_eq!(scale.len(), k);
        assert_eq!(weight.len(), k);
        assert_eq!(code.starts.len(), k + 1);
        for (c, w) in weight.iter_mut().enumerate() {
            *w = if code.atom(c).is_empty() { 0.5 } else { 1.0 };
        }
        let used = &code.entries[..code.starts[k]];
        assert!(used.iter().all(|&(j, _)| j * ld + k <= e.len()));
        match self.0 {
            // SAFETY: avx2 and fma detected; shapes and every E column checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::gram_update((g, ldg), k, scale, weight, (e, ld), code) },
            // SAFETY: avx512f detected; shapes and every E column checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe {
                avx512::gram_update((g, ldg), k, scale, weight, (e, ld), code)
            },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::gram_update((g, ldg), k, scale, weight, (e, ld), code),
        }
    }

    /// Whether [`Self::corr`] has its own kernel here (else the caller uses faer's GEMM).
    #[inline]
    pub(crate) fn has_corr(self) -> bool {
        self.0 != Level::Portable
    }

    /// Packs panel `panel` of the `n x k` column-major dictionary `d` into `dst` (`PANEL * n`
    /// values): the [`PANEL`] atoms `panel * PANEL..` interleaved by dimension,
    /// `dst[i * PANEL + l] = d[(panel * PANEL + l) * n + i]`, zero for atoms `>= k`.
    #[inline]
    pub(crate) fn pack_panel(
        self,
        dst: &mut [f32],
        d: &[f32],
        (n, k): (usize, usize),
        panel: usize,
    ) {
        assert!(n > 0 && d.len() == n * k && panel * PANEL < k);
        assert_eq!(dst.len(), PANEL * n);
        match self.0 {
            // SAFETY: avx2 and fma detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::pack_panel(dst, d, (n, k), panel) },
            // SAFETY: avx512f detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::pack_panel(dst, d, (n, k), panel) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::pack_panel(dst, d, (n, k), panel),
        }
    }

    /// `C = D^T X` for the `n x k` column-major dictionary `d` and the `n x p` column-major `x`,
    /// into the `k x p` column-major `c` with column stride `ldc >= k` (rows `k..ldc` are not
    /// written); `panel` is a workspace of `PANEL * n` values. Panel by panel: [`PANEL`] atoms
    /// are packed into `panel` (in L1), then every block of patches runs over it (faer packs the
    /// whole `D^T` per call instead). AVX-512: 32 atoms x up to 12 patches in 24 registers.
    /// AVX2: each 16-atom half of the panel x up to 6 patches in 12 registers (a 32 x 3 block
    /// spilled; faer's AVX2 GEMM was ~5 % slower).
    /// Portable: the same packing and a plain loop (the reference of the tests).
    #[inline]
    pub(crate) fn corr(
        self,
        (c, ldc): (&mut [f32], usize),
        panel: &mut [f32],
        d: &[f32],
        x: &[f32],
        (n, k, p): (usize, usize, usize),
    ) {
        assert!(n > 0 && k > 0 && p > 0 && k <= ldc);
        assert_eq!(d.len(), n * k);
        assert_eq!(panel.len(), PANEL * n);
        assert_eq!(x.len(), n * p);
        assert!(c.len() >= ldc * (p - 1) + k);
        for pi in 0..k.div_ceil(PANEL) {
            self.pack_panel(panel, d, (n, k), pi);
            match self.0 {
                // SAFETY: avx2 and fma detected; shapes checked above.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { avx2::panel_corr((c, ldc), panel, x, (n, k, p), pi) },
                // SAFETY: avx512f detected; shapes checked above.
                #[cfg(target_arch = "x86_64")]
                Level::Avx512 => unsafe { avx512::panel_corr((c, ldc), panel, x, (n, k, p), pi) },
                // The portable level (off x86-64 the only one in `Kernels`).
                _ => scalar::panel_corr((c, ldc), panel, x, (n, k, p), pi),
            }
        }
    }

    /// Whether every value of `x` is finite (no NaN, no infinity).
    #[inline]
    pub(crate) fn all_finite(self, x: &[f32]) -> bool {
        match self.0 {
            Level::Avx2 => self.0.vectorize(streaming::AllFinite(x)),
            // SAFETY: avx512f detected.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::all_finite(x) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::all_finite(x),
        }
    }

    /// `x *= a`.
    #[inline]
    pub(crate) fn scale(self, x: &mut [f32], a: f32) {
        match self.0 {
            Level::Avx2 => self.0.vectorize(streaming::Scale { x, a }),
            // SAFETY: avx512f detected.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::scale(x, a) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => x.iter_mut().for_each(|v| *v *= a),
        }
    }

    /// `W = R^T R` (`p x p` column-major, both triangles, exactly symmetric) for the `n x p`
    /// column-major `r` (`n > 0`). With AVX-512 and `Par::Seq`: register-blocked dot products of
    /// the lower block triangle (4 x 4 column pairs, 16-lane partial sums, one tree reduction per
    /// block), each result written to both triangles. Otherwise (AVX2, the portable path, or a
    /// parallel setting): faer's lower-triangular product, then [`Self::mirror_lower`] (an own
    /// AVX2 kernel of 4 x 2 column pairs was slower than faer's AVX2 one).
    #[inline]
    pub(crate) fn rtr(self, w: &mut [f32], r: &[f32], n: usize, p: usize, par: Par) {
        assert!(n > 0 && p > 0);
        assert_eq!(w.len(), p * p);
        assert_eq!(r.len(), n * p);
        match self.0 {
            // SAFETY: avx512f detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 if matches!(par, Par::Seq) => unsafe { avx512::rtr(w, r, n, p) },
            _ => {
                let rm = MatRef::from_column_major_slice(r, n, p);
                triangular::matmul(
                    MatMut::from_column_major_slice_mut(w, p, p),
                    BlockStructure::TriangularLower,
                    Accum::Replace,
                    rm.transpose(),
                    BlockStructure::Rectangular,
                    rm,
                    BlockStructure::Rectangular,
                    1.0,
                    par,
                );
                self.mirror_lower(w, p);
            }
        }
    }

    /// Copies the strict lower triangle of the `p x p` column-major `w` onto the upper one
    /// (`w[c * p + r] = w[r * p + c]` for `r < c`), so every column is whole.
    #[inline]
    pub(crate) fn mirror_lower(self, w: &mut [f32], p: usize) {
        assert_eq!(w.len(), p * p);
        match self.0 {
            // SAFETY: avx2 and fma detected; shape checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::mirror_lower(w, p) },
            // SAFETY: avx512f detected; shape checked above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::mirror_lower(w, p) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::mirror_lower(w, p),
        }
    }

    /// Sparse residual of one patch: `out = x - sum_t coefs[t] * d_{atoms[t]}` (atom `a` is
    /// `dict[a * n..(a + 1) * n]`, `n = x.len()`), subtracted in the order given. Returns
    /// `(|out|^2, |x|^2)`.
    #[inline]
    pub(crate) fn residual(
        self,
        out: &mut [f32],
        x: &[f32],
        dict: &[f32],
        atoms: &[usize],
        coefs: &[f32],
    ) -> (f32, f32) {
        let n = x.len();
        assert_eq!(out.len(), n);
        assert_eq!(atoms.len(), coefs.len());
        assert!(atoms.iter().all(|&a| (a + 1) * n <= dict.len()));
        match self.0 {
            // SAFETY: avx2 and fma detected; every atom slice is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::residual(out, x, dict, atoms, coefs) },
            // SAFETY: avx512f detected; every atom slice is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::residual(out, x, dict, atoms, coefs) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::residual(out, x, dict, atoms, coefs),
        }
    }

    /// `out = sum_{(j, kappa)} kappa * cols[j * n..(j + 1) * n]` over `entries`, in order
    /// (`n = out.len()`).
    #[inline]
    pub(crate) fn sparse_sum(self, out: &mut [f32], entries: &[(usize, f32)], cols: &[f32]) {
        let n = out.len();
        assert!(entries.iter().all(|&(j, _)| (j + 1) * n <= cols.len()));
        match self.0 {
            // SAFETY: avx2 and fma detected; every column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::sparse_sum(out, entries, cols) },
            // SAFETY: avx512f detected; every column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::sparse_sum(out, entries, cols) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => {
                out.fill(0.0);
                for &(j, kap) in entries {
                    scalar::axpy(out, kap, &cols[j * n..(j + 1) * n]);
                }
            }
        }
    }

    /// Eq. 7 for one atom: `atom += sum_{(j, kappa)} (s * kappa) * r_j` over `entries`, in order
    /// (`r_j = residual[j * n..(j + 1) * n]`, `n = atom.len()`). Returns `|atom|^2` of the result.
    #[inline]
    pub(crate) fn update_atom(
        self,
        atom: &mut [f32],
        s: f32,
        entries: &[(usize, f32)],
        residual: &[f32],
    ) -> f32 {
        let n = atom.len();
        assert!(entries.iter().all(|&(j, _)| (j + 1) * n <= residual.len()));
        match self.0 {
            // SAFETY: avx2 and fma detected; every residual column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { avx2::update_atom(atom, s, entries, residual) },
            // SAFETY: avx512f detected; every residual column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { avx512::update_atom(atom, s, entries, residual) },
            // The portable level (off x86-64 the only one in `Kernels`).
            _ => scalar::update_atom(atom, s, entries, residual),
        }
    }
}
