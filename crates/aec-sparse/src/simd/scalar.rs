//! The portable kernels: plain Rust, auto-vectorised by the compiler for the baseline target.
//! The reference of the SIMD kernels' tests; no `unsafe`.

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
