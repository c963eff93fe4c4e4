//! The whitening filter against its definition: gratings get the gain `R(f)`, and whitening a
//! region of interest with the recommended margin reproduces whitening the whole frame.

use std::f64::consts::PI;

use aec_whiten::{RECOMMENDED_MARGIN, WhiteningParams};

#[path = "common/roi.rs"]
mod roi;
use roi::roi_vs_full_frame;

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
    let mut filter = params.plan(size, size).unwrap();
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
