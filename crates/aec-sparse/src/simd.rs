//! Explicit SIMD kernels of the pursuit and the sparse updates: AVX-512F or AVX2 + FMA (the
//! best one detected at run time) with a portable scalar fallback. All paths compute the same
//! thing; the SIMD paths use fused multiply-add, so results differ from the scalar path only by
//! rounding (tested below).
//!
//! Argmax semantics (both paths): the index of the largest `|c_i|`, the first one on ties.

use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, MatMut, MatRef, Par};

/// Instruction set used by the kernels, detected once per coder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) enum Isa {
    /// Portable Rust (auto-vectorised by the compiler for the baseline target).
    #[default]
    Scalar,
    /// AVX2 + FMA, 8 f32 lanes, `vmaskmovps` tails.
    #[cfg(target_arch = "x86_64")]
    Avx2,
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

/// Atoms per panel of the packed dictionary of [`Isa::packed_corr`] (two AVX-512 vectors).
pub(crate) const PANEL: usize = 32;

impl Isa {
    /// The best instruction set this CPU supports.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx2;
            }
        }
        Isa::Scalar
    }

    /// Index of the largest `|c_i|` (first on ties). `c` must be non-empty.
    #[inline]
    pub(crate) fn argmax_abs(self, c: &[f32]) -> usize {
        match self {
            Isa::Scalar => scalar::argmax_abs(c),
            // SAFETY: `Avx2` is only constructed after run-time detection of avx2 and fma; `c`
            // is only read.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe {
                avx2::axpy_argmax_abs::<false, 1>(
                    [c.as_ptr().cast_mut()],
                    [0.0],
                    [c.as_ptr()],
                    c.len(),
                )[0]
            },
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
            // SAFETY: avx2 and fma detected; lengths checked above; `c` and `g` do not alias.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe {
                avx2::axpy_argmax_abs::<true, 1>([c.as_mut_ptr()], [a], [g.as_ptr()], c.len())[0]
            },
            // SAFETY: avx512f detected; lengths checked above; `c` and `g` do not alias
            // (`&mut` and `&`).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe {
                avx512::axpy_argmax_abs::<true>(c.as_mut_ptr(), a, g.as_ptr(), c.len())
            },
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
        match self {
            Isa::Scalar => (
                scalar::sub_scaled_argmax_abs(c0, a0, g0),
                scalar::sub_scaled_argmax_abs(c1, a1, g1),
            ),
            // SAFETY: avx2 and fma detected; lengths checked above; the `&mut` columns alias
            // nothing.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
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
            Isa::Avx512 => unsafe {
                avx512::axpy_argmax_abs2(
                    [c0.as_mut_ptr(), c1.as_mut_ptr()],
                    [a0, a1],
                    [g0.as_ptr(), g1.as_ptr()],
                    n,
                )
            },
        }
    }

    /// `y += a * x`. `y` and `x` must have the same length.
    #[inline]
    pub(crate) fn axpy(self, y: &mut [f32], a: f32, x: &[f32]) {
        assert_eq!(y.len(), x.len());
        match self {
            Isa::Scalar => scalar::axpy(y, a, x),
            // SAFETY: avx2 and fma detected; lengths checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::axpy(y, a, x) },
            // SAFETY: avx512f detected; lengths checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::axpy(y, a, x) },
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
        match self {
            Isa::Scalar => scalar::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk),
            // SAFETY: avx2 and fma detected; bounds checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk) },
            // SAFETY: avx512f detected; bounds checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe {
                avx512::combine_transposed(e, (k, ld, p), ab, alpha, beta, vblk)
            },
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
        match self {
            Isa::Scalar => scalar::gram_update((g, ldg), k, scale, weight, (e, ld), code),
            // SAFETY: avx2 and fma detected; shapes and every E column checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::gram_update((g, ldg), k, scale, weight, (e, ld), code) },
            // SAFETY: avx512f detected; shapes and every E column checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe {
                avx512::gram_update((g, ldg), k, scale, weight, (e, ld), code)
            },
        }
    }

    /// Whether [`Self::corr`] has its own kernel here (else the caller uses faer's GEMM).
    #[inline]
    pub(crate) fn has_corr(self) -> bool {
        !matches!(self, Isa::Scalar)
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
        match self {
            Isa::Scalar => scalar::pack_panel(dst, d, (n, k), panel),
            // SAFETY: avx2 and fma detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::pack_panel(dst, d, (n, k), panel) },
            // SAFETY: avx512f detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::pack_panel(dst, d, (n, k), panel) },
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
            match self {
                Isa::Scalar => scalar::panel_corr((c, ldc), panel, x, (n, k, p), pi),
                // SAFETY: avx2 and fma detected; shapes checked above.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 => unsafe { avx2::panel_corr((c, ldc), panel, x, (n, k, p), pi) },
                // SAFETY: avx512f detected; shapes checked above.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 => unsafe { avx512::panel_corr((c, ldc), panel, x, (n, k, p), pi) },
            }
        }
    }

    /// Whether every value of `x` is finite (no NaN, no infinity).
    #[inline]
    pub(crate) fn all_finite(self, x: &[f32]) -> bool {
        match self {
            Isa::Scalar => scalar::all_finite(x),
            // SAFETY: avx2 and fma detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::all_finite(x) },
            // SAFETY: avx512f detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::all_finite(x) },
        }
    }

    /// `x *= a`.
    #[inline]
    pub(crate) fn scale(self, x: &mut [f32], a: f32) {
        match self {
            Isa::Scalar => x.iter_mut().for_each(|v| *v *= a),
            // SAFETY: avx2 and fma detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::scale(x, a) },
            // SAFETY: avx512f detected.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::scale(x, a) },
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
        match self {
            // SAFETY: avx512f detected; shapes checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 if matches!(par, Par::Seq) => unsafe { avx512::rtr(w, r, n, p) },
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
        match self {
            Isa::Scalar => scalar::mirror_lower(w, p),
            // SAFETY: avx2 and fma detected; shape checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::mirror_lower(w, p) },
            // SAFETY: avx512f detected; shape checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::mirror_lower(w, p) },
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
        match self {
            Isa::Scalar => scalar::residual(out, x, dict, atoms, coefs),
            // SAFETY: avx2 and fma detected; every atom slice is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::residual(out, x, dict, atoms, coefs) },
            // SAFETY: avx512f detected; every atom slice is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::residual(out, x, dict, atoms, coefs) },
        }
    }

    /// `out = sum_{(j, kappa)} kappa * cols[j * n..(j + 1) * n]` over `entries`, in order
    /// (`n = out.len()`).
    #[inline]
    pub(crate) fn sparse_sum(self, out: &mut [f32], entries: &[(usize, f32)], cols: &[f32]) {
        let n = out.len();
        assert!(entries.iter().all(|&(j, _)| (j + 1) * n <= cols.len()));
        match self {
            Isa::Scalar => {
                out.fill(0.0);
                for &(j, kap) in entries {
                    scalar::axpy(out, kap, &cols[j * n..(j + 1) * n]);
                }
            }
            // SAFETY: avx2 and fma detected; every column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::sparse_sum(out, entries, cols) },
            // SAFETY: avx512f detected; every column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::sparse_sum(out, entries, cols) },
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
        match self {
            Isa::Scalar => scalar::update_atom(atom, s, entries, residual),
            // SAFETY: avx2 and fma detected; every residual column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2::update_atom(atom, s, entries, residual) },
            // SAFETY: avx512f detected; every residual column is in bounds (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512::update_atom(atom, s, entries, residual) },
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

    pub(super) fn residual(
        out: &mut [f32],
        x: &[f32],
        dict: &[f32],
        atoms: &[usize],
        coefs: &[f32],
    ) -> (f32, f32) {
        let n = x.len();
        out.copy_from_slice(x);
        for (&a, &c) in atoms.iter().zip(coefs) {
            axpy(out, -c, &dict[a * n..(a + 1) * n]);
        }
        (norm_sq(out), norm_sq(x))
    }

    pub(super) fn update_atom(
        atom: &mut [f32],
        s: f32,
        entries: &[(usize, f32)],
        residual: &[f32],
    ) -> f32 {
        let n = atom.len();
        for &(j, kap) in entries {
            axpy(atom, s * kap, &residual[j * n..(j + 1) * n]);
        }
        norm_sq(atom)
    }

    pub(super) fn mirror_lower(w: &mut [f32], p: usize) {
        for c in 1..p {
            for r in 0..c {
                w[c * p + r] = w[r * p + c];
            }
        }
    }

    pub(super) fn combine_transposed(
        e: &mut [f32],
        (k, ld, p): (usize, usize, usize),
        ab: usize,
        alpha: f32,
        beta: f32,
        vblk: &[f32],
    ) {
        for i in 0..(k - ab).min(16) {
            for j in 0..p {
                let x = &mut e[j * ld + ab + i];
                *x = alpha * *x + beta * vblk[i * p + j];
            }
        }
    }

    pub(super) fn gram_update(
        (g, ldg): (&mut [f32], usize),
        k: usize,
        scale: &[f32],
        weight: &[f32],
        (e, ld): (&[f32], usize),
        code: super::ByAtom<'_>,
    ) {
        for c in 0..k {
            if code.atom(c).is_empty() {
                continue;
            }
            let col = &mut g[c * ldg..c * ldg + k];
            col.iter_mut().for_each(|v| *v *= 0.5);
            for &(j, kap) in code.atom(c) {
                axpy(col, kap, &e[j * ld..j * ld + k]);
            }
        }
        for c in 0..k {
            for r in 0..=c {
                let m = g[c * ldg + r] * weight[c] + g[r * ldg + c] * weight[r];
                let v = scale[c] * scale[r] * m;
                g[c * ldg + r] = v;
                g[r * ldg + c] = v;
            }
        }
    }

    pub(super) fn pack_panel(dst: &mut [f32], d: &[f32], (n, k): (usize, usize), panel: usize) {
        for l in 0..super::PANEL {
            let a = panel * super::PANEL + l;
            for i in 0..n {
                dst[i * super::PANEL + l] = if a < k { d[a * n + i] } else { 0.0 };
            }
        }
    }

    pub(super) fn panel_corr(
        (c, ldc): (&mut [f32], usize),
        panel: &[f32],
        x: &[f32],
        (n, k, p): (usize, usize, usize),
        pi: usize,
    ) {
        let a0 = pi * super::PANEL;
        for j in 0..p {
            for l in 0..(k - a0).min(super::PANEL) {
                c[j * ldc + a0 + l] = (0..n)
                    .map(|i| panel[i * super::PANEL + l] * x[j * n + i])
                    .sum();
            }
        }
    }

    pub(super) fn all_finite(x: &[f32]) -> bool {
        // Chunks folded without branches (the compiler vectorises the fold).
        x.chunks(64)
            .all(|ch| ch.iter().fold(true, |ok, v| ok & v.is_finite()))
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
mod avx2 {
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

    /// # Safety
    /// avx2 and fma; `y.len() == x.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
        let n = y.len();
        let va = _mm256_set1_ps(a);
        let (yp, xp) = (y.as_mut_ptr(), x.as_ptr());
        let mut p = 0;
        while p < n {
            let t = Tail::new((n - p).min(8));
            // SAFETY: the tail's lanes p + lane < n.
            unsafe {
                let r = _mm256_fmadd_ps(va, t.load(xp.add(p)), t.load(yp.add(p)));
                t.store(yp.add(p), r);
            }
            p += 8;
        }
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

    /// A value is finite unless its exponent bits are all set; the tests of four vectors are
    /// or-ed and checked once per 32 values.
    ///
    /// # Safety
    /// avx2 and fma.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn all_finite(x: &[f32]) -> bool {
        let exp = _mm256_set1_epi32(0x7f80_0000);
        let (n, xp) = (x.len(), x.as_ptr());
        let bad = |b: __m256i| _mm256_cmpeq_epi32(_mm256_and_si256(b, exp), exp);
        let mut p = 0;
        // SAFETY (all loads): below n, or by a tail.
        while p + 32 <= n {
            let mut any = _mm256_setzero_si256();
            for v in 0..4 {
                let b = unsafe { _mm256_loadu_si256(xp.add(p + 8 * v).cast()) };
                any = _mm256_or_si256(any, bad(b));
            }
            if _mm256_testz_si256(any, any) == 0 {
                return false;
            }
            p += 32;
        }
        while p < n {
            let t = Tail::new((n - p).min(8));
            let b = _mm256_castps_si256(unsafe { t.load(xp.add(p)) });
            // Masked-out lanes read as 0 (finite).
            if _mm256_testz_si256(bad(b), bad(b)) == 0 {
                return false;
            }
            p += 8;
        }
        true
    }

    /// # Safety
    /// avx2 and fma.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn scale(x: &mut [f32], a: f32) {
        let va = _mm256_set1_ps(a);
        let n = x.len();
        let mut p = 0;
        while p < n {
            let t = Tail::new((n - p).min(8));
            // SAFETY: the tail's lanes p + lane < n.
            unsafe {
                let ptr = x.as_mut_ptr().add(p);
                t.store(ptr, _mm256_mul_ps(va, t.load(ptr)));
            }
            p += 8;
        }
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
    /// avx2 and fma; as [`super::Isa::pack_panel`]'s checks.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn pack_panel(
        dst: &mut [f32],
        d: &[f32],
        (n, k): (usize, usize),
        panel: usize,
    ) {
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
    /// avx2 and fma; as [`super::Isa::corr`]'s checks, `panel` packed from panel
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

    /// Pass 1 and 2 of [`super::Isa::gram_update`] (8 x 8 tiles in pass 2).
    ///
    /// # Safety
    /// avx2 and fma; as the checks of [`super::Isa::gram_update`].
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
    /// avx512f; as [`super::Isa::pack_panel`]'s checks.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn pack_panel(
        dst: &mut [f32],
        d: &[f32],
        (n, k): (usize, usize),
        panel: usize,
    ) {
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
    /// avx512f; as [`super::Isa::corr`]'s checks, `panel` packed from panel `pi < k / PANEL`.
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

    /// `W = R^T R` (see [`super::Isa::rtr`]): 4 x 4 blocks of column pairs `(i, j)`, `i >= j` by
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
                    let ci: [*const f32; 4] =
                        std::array::from_fn(|x| rp.add((ib + x).min(p - 1) * n));
                    let cj: [*const f32; 4] =
                        std::array::from_fn(|y| rp.add((jb + y).min(p - 1) * n));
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

    /// Pass 1 and 2 of [`super::Isa::gram_update`].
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// Every SIMD level this CPU runs; the tests below compare each with the portable path.
    fn simd_levels() -> Vec<Isa> {
        #[allow(unused_mut)]
        let mut levels = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                levels.push(Isa::Avx2);
            }
            if has!("avx512f") {
                levels.push(Isa::Avx512);
            }
        }
        levels
    }

    /// The AVX2 kernels are tested (and used by the coder) wherever AVX2 + FMA is detected, and
    /// the coder takes the best level.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn every_detected_level_is_tested() {
        use std::arch::is_x86_feature_detected as has;
        let avx2 = has!("avx2") && has!("fma");
        assert_eq!(simd_levels().contains(&Isa::Avx2), avx2);
        let best = if has!("avx512f") {
            Isa::Avx512
        } else if avx2 {
            Isa::Avx2
        } else {
            Isa::Scalar
        };
        assert_eq!(Isa::detect(), best);
    }

    /// The SIMD and scalar paths (argmax, fused update + argmax, axpy, scaling) agree on every
    /// length around the block sizes (masked tails, the two-accumulator merge) and on ties
    /// (first index wins in both).
    #[test]
    fn simd_matches_scalar() {
        for simd in simd_levels() {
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

                    // One rounded product per value on every path: the same bits.
                    let (mut s1, mut s2) = (c.clone(), c.clone());
                    simd.scale(&mut s1, a);
                    Isa::Scalar.scale(&mut s2, a);
                    assert_eq!(s1, s2, "scale n={n}");
                }
            }
        }
    }

    /// The pair pursuit kernel gives the bits and indices of two single calls (so pairing patches
    /// cannot change the code); lengths around the block sizes.
    #[test]
    fn paired_pursuit_matches_single() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in (1..70).chain([255, 256, 257, 600, 601]) {
            for _ in 0..10 {
                let (c0, c1) = (random_vec(&mut rng, n), random_vec(&mut rng, n));
                let (g0, g1) = (random_vec(&mut rng, n), random_vec(&mut rng, n));
                let (a0, a1) = (
                    rng.random_range(-2.0f32..2.0),
                    rng.random_range(-2.0f32..2.0),
                );
                for isa in simd_levels().into_iter().chain([Isa::Scalar]) {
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
        for simd in simd_levels() {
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
                    let (rr2, xx2) = Isa::Scalar.residual(&mut r2, &x, &dict, &atoms, &coefs);
                    for (a, b) in r1.iter().zip(&r2) {
                        assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "residual n={n}");
                    }
                    assert!((rr1 - rr2).abs() <= 1e-5 * rr2.max(1.0), "|r|^2 n={n}");
                    assert!((xx1 - xx2).abs() <= 1e-5 * xx2.max(1.0), "|x|^2 n={n}");

                    let entries: Vec<(usize, f32)> =
                        atoms.iter().copied().zip(coefs.clone()).collect();
                    let (mut d1, mut d2) = (x.clone(), x.clone());
                    let q1 = simd.update_atom(&mut d1, 0.7, &entries, &dict);
                    let q2 = Isa::Scalar.update_atom(&mut d2, 0.7, &entries, &dict);
                    for (a, b) in d1.iter().zip(&d2) {
                        assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "update n={n}");
                    }
                    assert!((q1 - q2).abs() <= 1e-5 * q2.max(1.0), "|d|^2 n={n}");

                    // Garbage in `out` must not leak in (the sum starts from zero).
                    let (mut o1, mut o2) = (vec![f32::NAN; n], vec![f32::NAN; n]);
                    simd.sparse_sum(&mut o1, &entries, &dict);
                    Isa::Scalar.sparse_sum(&mut o2, &entries, &dict);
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
        for simd in simd_levels() {
            let mut rng = ChaCha8Rng::seed_from_u64(14);
            for p in [1usize, 2, 15, 16, 17, 33, 49, 225] {
                let w = random_vec(&mut rng, p * p);
                let (mut w1, mut w2) = (w.clone(), w.clone());
                simd.mirror_lower(&mut w1, p);
                Isa::Scalar.mirror_lower(&mut w2, p);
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
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        for n in [1usize, 5, 16, 17, 64, 256, 300] {
            for p in [1usize, 2, 3, 4, 5, 7, 16, 17, 49, 70] {
                let r = random_vec(&mut rng, n * p);
                for isa in simd_levels().into_iter().chain([Isa::Scalar]) {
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
                Isa::Scalar.pack_panel(&mut p2, &d, (n, k), pi);
                for simd in simd_levels() {
                    simd.pack_panel(&mut p1, &d, (n, k), pi);
                    assert_eq!(p1, p2, "{simd:?} pack n={n} k={k}");
                }
            }
            for p in [1usize, 2, 11, 12, 13, 25, 49] {
                let x = random_vec(&mut rng, n * p);
                let ldc = k.next_multiple_of(16) + 16;
                for isa in simd_levels().into_iter().chain([Isa::Scalar]) {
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
        for simd in simd_levels() {
            for n in [0usize, 1, 15, 16, 17, 63, 64, 65, 200] {
                let x: Vec<f32> = (0..n).map(|i| (i as f32 - 50.0) * 1e36).collect();
                assert!(x.iter().all(|v| v.is_finite()));
                assert!(simd.all_finite(&x) && Isa::Scalar.all_finite(&x));
                for at in 0..n {
                    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                        let mut y = x.clone();
                        y[at] = bad;
                        assert!(!simd.all_finite(&y), "n={n} at={at}");
                        assert!(!Isa::Scalar.all_finite(&y), "n={n} at={at}");
                    }
                }
            }
        }
    }

    /// The tree reduction puts the sum of vector `t` in lane `t`.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn reduce16_sums_each_vector() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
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
        for simd in simd_levels() {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            for k in [1usize, 7, 16, 17, 40, 600] {
                for ld in [k, k.next_multiple_of(16) + 16] {
                    for p in [1usize, 5, 16, 17, 49, 225] {
                        for ab in (0..k).step_by(16) {
                            let e = random_vec(&mut rng, ld * p);
                            let vblk = random_vec(&mut rng, (k - ab).min(16) * p);
                            let (mut e1, mut e2) = (e.clone(), e.clone());
                            simd.combine_transposed(&mut e1, (k, ld, p), ab, 0.3, -1.7, &vblk);
                            Isa::Scalar.combine_transposed(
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
        for simd in simd_levels() {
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
                    Isa::Scalar.gram_update((&mut g2, ldg), k, &sc, &mut w, (&e, ld), code);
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn transpose8_transposes() {
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            return;
        }
        use std::arch::x86_64::*;
        let m: Vec<f32> = (0..64).map(|v| v as f32).collect();
        let mut out = [0.0f32; 64];
        // SAFETY: avx2 and fma detected above; every load/store covers 8 values inside the arrays.
        unsafe {
            let mut r: [__m256; 8] =
                std::array::from_fn(|i| _mm256_loadu_ps(m.as_ptr().add(8 * i)));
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
        for simd in simd_levels() {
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
}
