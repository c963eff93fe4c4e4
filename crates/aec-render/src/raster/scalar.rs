//! The portable passes: plain Rust on any CPU, the per-pixel arithmetic whose bits the SIMD
//! passes reproduce.

use super::{Chunk, FastPlanes, NONE};
use crate::texture::{Address, Texture};

/// The portable geometry pass: `PlaneFrame::hit` per pixel and plane, the nearest wins.
/// The planes' `t_lower` is unused (the occlusion bound only saves work in the SIMD passes).
pub(super) fn geometry(planes: &FastPlanes<'_>, chunk: &mut Chunk) {
    let (x_start, py, n) = (chunk.x_start, chunk.py, chunk.len);
    let planes = planes.planes();
    let (which, ts, us, vs, lods) = (
        &mut chunk.which[..n],
        &mut chunk.ts[..n],
        &mut chunk.us[..n],
        &mut chunk.vs[..n],
        &mut chunk.lods[..n],
    );
    for (k, w) in which.iter_mut().enumerate() {
        let px = (x_start + k) as f64 + 0.5;
        ts[k] = f64::INFINITY;
        *w = NONE;
        for (idx, p) in planes.iter().enumerate() {
            if let Some((t, u, v, lod)) = p.as_ref().and_then(|p| p.hit(px, py, ts[k])) {
                ts[k] = t;
                *w = idx as u8;
                us[k] = u;
                vs[k] = v;
                lods[k] = lod;
            }
        }
    }
}

/// The portable texture pass ([`Texture::sample_lod`] per pixel of plane `id`).
pub(super) fn sample(texture: &Texture, address: Address, id: u8, chunk: &mut Chunk) {
    let n = chunk.len;
    let (which, us, vs, lods, vals) = (
        &chunk.which[..n],
        &chunk.us[..n],
        &chunk.vs[..n],
        &chunk.lods[..n],
        &mut chunk.vals[..n],
    );
    for (k, &w) in which.iter().enumerate() {
        if w == id {
            vals[k] = texture.sample_lod(us[k], vs[k], lods[k], address);
        }
    }
}
