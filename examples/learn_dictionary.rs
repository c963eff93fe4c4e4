//! Learn a sparse-coding dictionary the way one AEC scale does, on a procedural scene.
//!
//! A "dead leaves" image (occluding axis-aligned rectangles with power-law sizes, generated
//! inline) is seen by two eyes at two time steps: the right eye sees it shifted by a disparity,
//! the previous frame by a motion. Every step samples P = 225 binocular spatio-temporal patches
//! `[left_t, right_t, left_t-1, right_t-1]` (4 x 8 x 8 = 256 values, each 8 x 8 part zero mean
//! and unit norm), encodes them with 10 matching-pursuit atoms from a 600-atom Gabor-initialised
//! dictionary, and applies the learning rule (eq. 7). The table shows the reconstruction error
//! (eq. 2, per patch) falling on held-out patches.
//!
//! `cargo run --release --example learn_dictionary`

use std::time::Instant;

use aec::sparse::{
    Dictionary, DictionaryLearner, Encoder, GaborInit, SparseCoder, SparseCoderParams, SparseError,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIDE: usize = 320;
const PATCHES: usize = 225;
const STEPS: usize = 3000;
const REPORT_EVERY: usize = 300;

/// Dead leaves: rectangles with power-law sizes drawn front to back until the image is covered.
fn dead_leaves(rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut img = vec![f32::NAN; SIDE * SIDE];
    let mut uncovered = SIDE * SIDE;
    while uncovered > SIDE * SIDE / 500 {
        // Size ~ r^-3 between 2 and 100 px (inverse-CDF sampling), random aspect.
        let u: f32 = rng.random();
        let (rmin, rmax) = (2.0f32, 100.0f32);
        let r = (rmin.powf(-2.0) - u * (rmin.powf(-2.0) - rmax.powf(-2.0))).powf(-0.5);
        let aspect = rng.random_range(0.3f32..3.0);
        let w = ((r * aspect.sqrt()) as usize).max(1);
        let h = ((r / aspect.sqrt()) as usize).max(1);
        let x0 = rng.random_range(0..SIDE);
        let y0 = rng.random_range(0..SIDE);
        let v = rng.random_range(0.0f32..1.0);
        for y in y0..(y0 + h).min(SIDE) {
            for px in &mut img[y * SIDE + x0..y * SIDE + (x0 + w).min(SIDE)] {
                if px.is_nan() {
                    *px = v;
                    uncovered -= 1;
                }
            }
        }
    }
    img.iter_mut().filter(|p| p.is_nan()).for_each(|p| *p = 0.5);
    img
}

/// Appends the 8 x 8 patch at (x0, y0), zero mean and unit norm (a flat patch stays zero).
fn push_patch(img: &[f32], x0: usize, y0: usize, out: &mut Vec<f32>) {
    let start = out.len();
    out.extend((0..64).map(|k| img[(y0 + k / 8) * SIDE + x0 + k % 8]));
    let part = &mut out[start..];
    let mean = part.iter().sum::<f32>() / 64.0;
    part.iter_mut().for_each(|v| *v -= mean);
    let norm = part.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 1e-6 {
        part.iter_mut().for_each(|v| *v /= norm);
    }
}

/// P binocular spatio-temporal patches at random places: right eye shifted by `disparity`,
/// the previous frame by `motion` (pixels).
fn batch(rng: &mut ChaCha8Rng, img: &[f32], out: &mut Vec<f32>) {
    out.clear();
    for _ in 0..PATCHES {
        let x = rng.random_range(8..SIDE - 16);
        let y = rng.random_range(8..SIDE - 16);
        let disparity = rng.random_range(0..3usize);
        let motion = rng.random_range(0..3usize);
        push_patch(img, x, y, out);
        push_patch(img, x + disparity, y, out);
        push_patch(img, x + motion, y, out);
        push_patch(img, x + motion + disparity, y, out);
    }
}

fn main() -> Result<(), SparseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(2019);
    let img = dead_leaves(&mut rng);
    let dictionary = Dictionary::gabor(600, &GaborInit::default(), &mut rng)?;
    let mut coder = SparseCoder::new(dictionary, &SparseCoderParams::default().check()?)?;

    let mut held_out = Vec::new();
    batch(&mut rng, &img, &mut held_out);
    let mut x = Vec::new();

    println!(
        "AEC sparse coding: K = 600 Gabor atoms, n = 256, P = {PATCHES} patches, 10 atoms/patch, eta = 0.5"
    );
    println!("dead-leaves scene {SIDE} x {SIDE}, disparity and motion 0-2 px\n");
    println!(
        "{:>6}  {:>12}  {:>12}  {:>9}",
        "step", "train E/P", "held-out E/P", "time [s]"
    );
    let t0 = Instant::now();
    let mut train_sum = 0.0f32;
    for step in 0..=STEPS {
        if step % REPORT_EVERY == 0 {
            let e = coder.encode(&held_out, PATCHES)?.reconstruction_error / PATCHES as f32;
            let train = if step == 0 {
                e
            } else {
                train_sum / (REPORT_EVERY * PATCHES) as f32
            };
            println!(
                "{step:>6}  {train:>12.4}  {e:>12.4}  {:>9.2}",
                t0.elapsed().as_secs_f32()
            );
            train_sum = 0.0;
        }
        if step == STEPS {
            break;
        }
        batch(&mut rng, &img, &mut x);
        train_sum += coder.encode_and_learn(&x, PATCHES)?.reconstruction_error;
    }
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "\n{STEPS} steps in {secs:.2} s ({:.3} ms per step, patch sampling included)",
        1e3 * secs / STEPS as f64
    );
    Ok(())
}
