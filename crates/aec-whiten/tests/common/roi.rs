//! Whitening a region of interest against whitening the whole frame, on dead-leaves images:
//! shared by the test `whitening_the_roi_equals_whitening_the_frame_in_the_window` and the
//! example `whitening_margins` (the margin table of docs/preprocessing.md).

use aec_whiten::{ScaleParams, WhiteningParams};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A dead-leaves image (occluding rectangles with power-law sizes and random grey levels) with
/// a smooth illumination gradient: natural-image-like statistics, edges, and low frequencies.
fn dead_leaves(width: usize, height: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut image = vec![0.5f32; width * height];
    for _ in 0..3000 {
        // Sizes ~ r^-3 between 2 and 120 px (inverse-transform sampling).
        let u: f64 = rng.random();
        let (lo, hi) = (2.0f64, 120.0f64);
        let size = 1.0 / (1.0 / (lo * lo) - u * (1.0 / (lo * lo) - 1.0 / (hi * hi))).sqrt();
        let aspect: f64 = rng.random_range(0.3..3.0);
        let (w, h) = (
            (size * aspect.sqrt()) as usize + 1,
            (size / aspect.sqrt()) as usize + 1,
        );
        let x0 = rng.random_range(0..width + w) as isize - w as isize;
        let y0 = rng.random_range(0..height + h) as isize - h as isize;
        let grey: f32 = rng.random();
        for y in y0.max(0)..(y0 + h as isize).min(height as isize) {
            for x in x0.max(0)..(x0 + w as isize).min(width as isize) {
                image[y as usize * width + x as usize] = grey;
            }
        }
    }
    for (i, v) in image.iter_mut().enumerate() {
        let (x, y) = ((i % width) as f32, (i / width) as f32);
        *v += 0.3 * (x / width as f32) - 0.2 * (y / height as f32);
    }
    image
}

fn crop(image: &[f32], width: usize, x0: usize, y0: usize, w: usize, h: usize) -> Vec<f32> {
    (0..h)
        .flat_map(|y| {
            image[(y0 + y) * width + x0..(y0 + y) * width + x0 + w]
                .iter()
                .copied()
        })
        .collect()
}

/// Differences between whitening the whole 320 x 240 frame and whitening the centred ROI of
/// the coarse window plus `margin`.
pub struct RoiError {
    /// Relative RMS difference over the 128 x 128 window.
    pub window_rms: f64,
    /// Worst L2 distance between corresponding normalised patches: [coarse, fine].
    pub worst_patch: [f64; 2],
    /// Mean L2 distance between corresponding normalised patches: [coarse, fine].
    pub mean_patch: [f64; 2],
}

pub fn roi_vs_full_frame(margin: usize, seed: u64) -> RoiError {
    let (fw, fh) = (320, 240);
    let frame = dead_leaves(fw, fh, seed);
    let params = WhiteningParams::paper();
    let mut full_white = vec![0.0; fw * fh];
    params
        .plan(fw, fh)
        .unwrap()
        .apply(&frame, &mut full_white)
        .unwrap();
    let side = 128 + 2 * margin;
    let (rx, ry) = ((fw - side) / 2, (fh - side) / 2);
    let roi = crop(&frame, fw, rx, ry, side, side);
    let mut roi_white = vec![0.0; side * side];
    params
        .plan(side, side)
        .unwrap()
        .apply(&roi, &mut roi_white)
        .unwrap();
    let a = crop(&full_white, fw, (fw - 128) / 2, (fh - 128) / 2, 128, 128);
    let b = crop(&roi_white, side, margin, margin, 128, 128);
    let diff: f64 = a
        .iter()
        .zip(&b)
        .map(|(p, q)| f64::from(p - q).powi(2))
        .sum();
    let energy: f64 = a.iter().map(|p| f64::from(*p).powi(2)).sum();
    let mut worst = [0.0f64; 2];
    let mut mean = [0.0f64; 2];
    for (k, params) in [ScaleParams::coarse(), ScaleParams::fine()]
        .into_iter()
        .enumerate()
    {
        let mut full_scale = params.check(fw, fh).unwrap();
        let mut roi_scale = params.check(side, side).unwrap();
        let (mut pa, mut pb) = (full_scale.new_patches(), roi_scale.new_patches());
        full_scale.extract(&full_white, &mut pa).unwrap();
        roi_scale.extract(&roi_white, &mut pb).unwrap();
        for (p, q) in pa.iter().zip(pb.iter()) {
            let d: f64 = p.iter().zip(q).map(|(u, v)| f64::from(u - v).powi(2)).sum();
            worst[k] = worst[k].max(d.sqrt());
            mean[k] += d.sqrt() / pa.count() as f64;
        }
    }
    RoiError {
        window_rms: (diff / energy).sqrt(),
        worst_patch: worst,
        mean_patch: mean,
    }
}
