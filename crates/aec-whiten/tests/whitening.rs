//! The whitening filter against its definition: gratings get the gain `R(f)`, and whitening a
//! region of interest with the recommended margin reproduces whitening the whole frame.

use std::f64::consts::PI;

use aec_whiten::{RECOMMENDED_MARGIN, ScaleParams, WhiteningFilter, WhiteningParams};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest relative deviation of the filtered grating from `R(f)` times the grating, over the
/// pixels at least `border` px from the image border.
fn grating_error(size: usize, f: f64, angle_deg: f64, phase: f64, border: usize) -> f64 {
    let params = WhiteningParams::paper();
    let (fx, fy) = (
        f * angle_deg.to_radians().cos(),
        f * angle_deg.to_radians().sin(),
    );
    let grating = |x: usize, y: usize| {
        (2.0 * PI * (fx * (x as f64 + 0.5) + fy * (y as f64 + 0.5)) + phase).cos()
    };
    let input: Vec<f32> = (0..size * size)
        .map(|i| grating(i % size, i / size) as f32)
        .collect();
    let mut filter = WhiteningFilter::new(params, size, size).unwrap();
    let mut output = vec![0.0; size * size];
    filter.apply(&input, &mut output).unwrap();
    let gain = params.response(f);
    let mut worst: f64 = 0.0;
    for y in border..size - border {
        for x in border..size - border {
            let expected = gain * grating(x, y);
            worst = worst.max((f64::from(output[y * size + x]) - expected).abs());
        }
    }
    worst / gain
}

#[test]
fn gratings_are_scaled_by_the_frequency_response() {
    // Frequencies from well below to above the cutoff, several orientations and phases.
    // The mirror boundary perturbs a grating near the border, and the perturbation decays
    // slowly (the kernel of R(f) ~ f falls off as r^-3): at 112 px from the border it is below
    // 3e-4 of the response at f = 0.05 and below 1e-4 from f = 0.1 on.
    for &f in &[0.05, 0.1, 0.2, 0.3, 0.4, 0.45] {
        for &angle in &[0.0, 30.0, 45.0, 90.0, 117.0, 160.0] {
            for &phase in &[0.0, 1.0] {
                let err = grating_error(320, f, angle, phase, 112);
                assert!(
                    err < 1e-3,
                    "f = {f} cycles/px, {angle} deg, phase {phase}: relative error {err:.2e}"
                );
            }
        }
    }
}

#[test]
fn the_gain_is_r_of_f_not_a_rescaled_or_periodic_variant() {
    // Pins the units (cycles/pixel) and the cutoff: at f0 the gain is f0 / e.
    let params = WhiteningParams::paper();
    assert!((params.response(0.4) - 0.4 / std::f64::consts::E).abs() < 1e-7);
    assert_eq!(params.response(0.0), 0.0);
    // A grating at f0 through the planned filter.
    assert!(grating_error(320, 0.4, 0.0, 0.3, 112) < 1e-3);
}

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
struct RoiError {
    /// Relative RMS difference over the 128 x 128 window.
    window_rms: f64,
    /// Worst L2 distance between corresponding normalised patches: [coarse, fine].
    worst_patch: [f64; 2],
    /// Mean L2 distance between corresponding normalised patches: [coarse, fine].
    mean_patch: [f64; 2],
}

fn roi_vs_full_frame(margin: usize, seed: u64) -> RoiError {
    let (fw, fh) = (320, 240);
    let frame = dead_leaves(fw, fh, seed);
    let params = WhiteningParams::paper();
    let mut full_white = vec![0.0; fw * fh];
    WhiteningFilter::new(params, fw, fh)
        .unwrap()
        .apply(&frame, &mut full_white)
        .unwrap();
    let side = 128 + 2 * margin;
    let (rx, ry) = ((fw - side) / 2, (fh - side) / 2);
    let roi = crop(&frame, fw, rx, ry, side, side);
    let mut roi_white = vec![0.0; side * side];
    WhiteningFilter::new(params, side, side)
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

#[test]
fn whitening_the_roi_equals_whitening_the_frame_in_the_window() {
    // Tolerances stated at RECOMMENDED_MARGIN and in docs/preprocessing.md (worst of 10
    // dead-leaves frames at 16 px: 0.0067, 0.021 / 0.045, mean patch distance < 0.005).
    for seed in 0..10 {
        let e = roi_vs_full_frame(RECOMMENDED_MARGIN, seed);
        assert!(
            e.window_rms < 0.01,
            "seed {seed}: relative RMS {:.4}",
            e.window_rms
        );
        assert!(
            e.worst_patch[0] < 0.03,
            "seed {seed}: coarse {:?}",
            e.worst_patch
        );
        assert!(
            e.worst_patch[1] < 0.06,
            "seed {seed}: fine {:?}",
            e.worst_patch
        );
        assert!(
            e.mean_patch.iter().all(|&m| m < 0.01),
            "seed {seed}: {:?}",
            e.mean_patch
        );
    }
}

#[test]
#[ignore = "prints the margin table of docs/preprocessing.md"]
fn margin_table() {
    println!(
        "margin | ROI | window rel. RMS | worst coarse | worst fine | mean coarse | mean fine"
    );
    for margin in [4, 8, 16, 24, 32, 48] {
        let mut w = [0.0f64; 5];
        for seed in 0..10 {
            let e = roi_vs_full_frame(margin, seed);
            let v = [
                e.window_rms,
                e.worst_patch[0],
                e.worst_patch[1],
                e.mean_patch[0],
                e.mean_patch[1],
            ];
            for (a, b) in w.iter_mut().zip(v) {
                *a = a.max(b);
            }
        }
        println!(
            "{margin} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4}",
            128 + 2 * margin,
            w[0],
            w[1],
            w[2],
            w[3],
            w[4]
        );
    }
}
