//! Shared helpers of the integration tests: seeded textures and image-shift estimation.
#![allow(dead_code)]

use std::sync::{Arc, OnceLock};

use aec_icub::{World, WorldValidParams};
use aec_render::Texture;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A `size` x `size` texture of white noise blurred by a separable box of `2 * radius + 1`
/// texels (twice), rescaled to [0.05, 0.95]: broadband, no dominant orientation, a good target
/// for cross-correlation.
pub fn noise_texture(seed: u64, size: usize, radius: usize) -> Arc<Texture> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img: Vec<f64> = (0..size * size).map(|_| rng.random::<f64>()).collect();
    for _ in 0..2 {
        img = box_blur(&img, size, radius);
    }
    let (lo, hi) = img
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let px = img
        .iter()
        .map(|&v| (0.05 + 0.9 * (v - lo) / (hi - lo)) as f32)
        .collect();
    Arc::new(Texture::from_pixels(size, size, px).unwrap())
}

fn box_blur(img: &[f64], n: usize, r: usize) -> Vec<f64> {
    let pass = |src: &[f64], horizontal: bool| {
        let mut dst = vec![0.0; n * n];
        for y in 0..n {
            for x in 0..n {
                let mut sum = 0.0;
                let mut count = 0.0;
                for k in x.saturating_sub(r)..(x + r + 1).min(n) {
                    sum += if horizontal {
                        src[y * n + k]
                    } else {
                        src[k * n + y]
                    };
                    count += 1.0;
                }
                if horizontal {
                    dst[y * n + x] = sum / count;
                } else {
                    dst[x * n + y] = sum / count;
                }
            }
        }
        dst
    };
    pass(&pass(img, true), false)
}

/// The paper's world with a noise stimulus and a different noise background (the textures
/// are made once per test binary).
pub fn world(seed: u64) -> World {
    static TEXTURES: OnceLock<(Arc<Texture>, Arc<Texture>)> = OnceLock::new();
    let (stimulus, background) =
        TEXTURES.get_or_init(|| (noise_texture(1, 600, 2), noise_texture(2, 600, 2)));
    World::new(
        WorldValidParams::default(),
        Arc::clone(stimulus),
        Arc::clone(background),
        ChaCha8Rng::seed_from_u64(seed),
    )
    .unwrap()
}

/// Sub-pixel `(dx, dy)` such that `b(x + dx, y + dy)` best matches `a(x, y)` over the central
/// `window` x `window` region of two `w` x `h` images: the peak of the normalised
/// cross-correlation over integer shifts up to `max_shift`, refined by a parabola through the
/// peak and its neighbours along each axis.
pub fn shift(
    a: &[f32],
    b: &[f32],
    w: usize,
    h: usize,
    window: usize,
    max_shift: i64,
) -> (f64, f64) {
    let x0 = (w - window) / 2;
    let y0 = (h - window) / 2;
    let ncc = |dx: i64, dy: i64| -> f64 {
        let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for y in y0..y0 + window {
            for x in x0..x0 + window {
                let va = f64::from(a[y * w + x]);
                let xb = (x as i64 + dx) as usize;
                let yb = (y as i64 + dy) as usize;
                let vb = f64::from(b[yb * w + xb]);
                sa += va;
                sb += vb;
                saa += va * va;
                sbb += vb * vb;
                sab += va * vb;
            }
        }
        let n = (window * window) as f64;
        let cov = sab - sa * sb / n;
        cov / ((saa - sa * sa / n) * (sbb - sb * sb / n)).sqrt()
    };
    let mut best = (f64::MIN, 0, 0);
    for dy in -max_shift..=max_shift {
        for dx in -max_shift..=max_shift {
            let c = ncc(dx, dy);
            if c > best.0 {
                best = (c, dx, dy);
            }
        }
    }
    let (c0, bx, by) = best;
    let refine = |m: f64, p: f64| {
        let denom = m - 2.0 * c0 + p;
        if denom < 0.0 {
            0.5 * (m - p) / denom
        } else {
            0.0
        }
    };
    let fx = refine(ncc(bx - 1, by), ncc(bx + 1, by));
    let fy = refine(ncc(bx, by - 1), ncc(bx, by + 1));
    (bx as f64 + fx, by as f64 + fy)
}
