//! Gabor fit (eqs. 3-6) and tuning (eqs. 16-17) on synthetic atoms with known parameters.

use std::f64::consts::PI;

use aec_analysis::{
    AnalysisError, AtomFit, BinocularLayout, GaborFitParams, GaborParams, SubField, atom_tuning,
    disparity_px, fit_atom, fit_dictionary, fit_gabor, orientation_histogram, summarize,
    velocity_px,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The paper's layout: 8 x 8 sub-fields, 256 values per atom.
const PAPER: BinocularLayout = BinocularLayout::new(8);

#[path = "common/atoms.rs"]
mod atoms;
use atoms::{atom_from, init_gabor};

fn render_f32(g: &GaborParams) -> Vec<f32> {
    g.render(8).iter().map(|&v| v as f32).collect()
}

fn angle_close(a: f64, b: f64, tol: f64) -> bool {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d) <= tol
}

fn assert_recovers(truth: &GaborParams, fit: &GaborParams, what: &str) {
    let t = truth.canonical();
    let ok = (fit.amplitude / t.amplitude - 1.0).abs() < 2e-3
        && (fit.lambda / t.lambda - 1.0).abs() < 2e-3
        && angle_close(fit.theta, t.theta, 2e-3)
        && angle_close(fit.psi, t.psi, 5e-3)
        && (fit.sigma / t.sigma - 1.0).abs() < 2e-3
        && (fit.beta / t.beta - 1.0).abs() < 5e-3
        && (fit.x_c - t.x_c).abs() < 5e-3
        && (fit.y_c - t.y_c).abs() < 5e-3;
    assert!(ok, "{what}: truth {t:?}\nfit   {fit:?}");
}

#[test]
fn canonical_form_is_the_same_function() {
    let g = GaborParams {
        amplitude: -0.7,
        lambda: 5.0,
        theta: 4.0,
        psi: 2.5,
        sigma: 2.0,
        beta: 0.8,
        x_c: 4.0,
        y_c: 5.0,
    };
    let c = g.canonical();
    assert!(c.amplitude > 0.0 && (0.0..PI).contains(&c.theta) && c.psi > -PI && c.psi <= PI);
    for (a, b) in g.render(8).iter().zip(c.render(8)) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn recovers_the_parameters_of_well_posed_gabors_from_any_number_of_starts() {
    // Well-posed: at least one and a half periods across the envelope and the centre well
    // inside the patch, so the parameters are identifiable from 64 pixels.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..40 {
        let lambda = rng.random_range(8.0 / 3.0..6.0);
        let truth = GaborParams {
            amplitude: rng.random_range(0.1..0.6),
            lambda,
            theta: rng.random_range(0.0..2.0 * PI),
            psi: rng.random_range(-PI..PI),
            sigma: rng.random_range(2.0..3.0),
            beta: lambda / (0.8 * 8.0),
            x_c: rng.random_range(3.5..5.5),
            y_c: rng.random_range(3.5..5.5),
        };
        let s = render_f32(&truth);
        for starts in [1, 2, 4, 8] {
            let opts = GaborFitParams {
                starts,
                ..Default::default()
            }
            .check()
            .unwrap();
            let fit = fit_gabor(&s, 8, &opts).unwrap();
            assert!(
                fit.residual < 1e-9 * fit.energy,
                "case {case}, {starts} starts: {fit:?}"
            );
            assert_recovers(
                &truth,
                &fit.params,
                &format!("case {case}, {starts} starts"),
            );
        }
    }
}

#[test]
fn equivalent_parameters_give_the_same_fit() {
    // (theta + pi, -psi) and (-a, psi + pi) are the same function: the fit is canonical.
    let g = GaborParams {
        amplitude: 0.4,
        lambda: 4.0,
        theta: 0.4,
        psi: 0.9,
        sigma: 2.5,
        beta: 0.625,
        x_c: 4.2,
        y_c: 4.8,
    };
    let flipped = GaborParams {
        theta: g.theta + PI,
        psi: -g.psi,
        ..g
    };
    let negated = GaborParams {
        amplitude: -g.amplitude,
        psi: g.psi + PI,
        ..g
    };
    let opts = GaborFitParams::default().check().unwrap();
    for h in [g, flipped, negated] {
        let fit = fit_gabor(&render_f32(&h), 8, &opts).unwrap();
        assert_recovers(&g, &fit.params, "equivalent form");
    }
}

#[test]
fn gabor_initialised_atoms_fit_with_residuals_far_below_the_papers_trained_ones() {
    // The paper: r = 0.003 +- 0.006 at initialisation, 0.038 / 0.011 after training.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let atoms: Vec<f32> = (0..40)
        .flat_map(|_| atom_from([0; 4].map(|_| init_gabor(&mut rng))))
        .collect();
    let fits = fit_dictionary(&atoms, &PAPER, &Default::default()).unwrap();
    let tunings: Vec<_> = fits.iter().map(atom_tuning).collect();
    let summary = summarize(&tunings).unwrap();
    assert!(summary.residual_mean < 0.003, "{summary:?}");
}

#[test]
fn white_noise_atoms_have_residuals_of_the_papers_order() {
    // The paper: r = 0.188 +- 0.022 for white-noise atoms. A unit-norm atom's sub-field has
    // energy ~0.25; a Gabor explains a part of it. (Were the sub-fields renormalised, or the
    // residual summed over an atom, r would be ~0.7.)
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut atoms = Vec::new();
    for _ in 0..60 {
        let mut a: Vec<f64> = (0..256).map(|_| rng.random_range(-1.0..1.0)).collect();
        let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        a.iter_mut().for_each(|x| *x /= n);
        atoms.extend(a.into_iter().map(|x| x as f32));
    }
    let fits = fit_dictionary(&atoms, &PAPER, &Default::default()).unwrap();
    let summary = summarize(&fits.iter().map(atom_tuning).collect::<Vec<_>>()).unwrap();
    assert!((0.12..0.24).contains(&summary.residual_mean), "{summary:?}");
}

#[test]
fn fit_dictionary_equals_atom_by_atom_fits_and_checks_its_input() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let atoms: Vec<f32> = (0..6)
        .flat_map(|_| atom_from([0; 4].map(|_| init_gabor(&mut rng))))
        .collect();
    let opts = GaborFitParams::default().check().unwrap();
    let all = fit_dictionary(&atoms, &PAPER, &opts).unwrap();
    let one: Vec<AtomFit> = atoms
        .chunks(256)
        .map(|a| fit_atom(a, &PAPER, &opts).unwrap())
        .collect();
    assert_eq!(all, one);
    assert!(matches!(
        fit_dictionary(&atoms[..300], &PAPER, &opts),
        Err(AnalysisError::WrongLength {
            expected: 512,
            got: 300
        })
    ));
    let mut bad = atoms.clone();
    bad[700] = f32::NAN;
    assert!(matches!(
        fit_dictionary(&bad, &PAPER, &opts),
        Err(AnalysisError::NonFinite { index: 700 })
    ));
    assert!(matches!(
        fit_gabor(&atoms[..63], 8, &opts),
        Err(AnalysisError::WrongLength { .. })
    ));
    assert!(matches!(
        GaborFitParams {
            starts: 0,
            ..Default::default()
        }
        .check(),
        Err(AnalysisError::InvalidCount { name: "starts", .. })
    ));
    assert!(matches!(
        GaborFitParams {
            lambda_range: (0.0, 4.0),
            ..Default::default()
        }
        .check(),
        Err(AnalysisError::InvalidRange {
            name: "lambda_range",
            ..
        })
    ));
    // An all-zero sub-field is a zero-amplitude fit, not NaN.
    let zero = fit_gabor(&[0.0; 64], 8, &opts).unwrap();
    assert_eq!((zero.residual, zero.params.amplitude), (0.0, 0.0));
    // Sub-fields of side 0 are refused, not divided by.
    let empty = BinocularLayout::new(0);
    for result in [
        fit_dictionary(&[], &empty, &opts).map(|_| ()),
        fit_atom(&[], &empty, &opts).map(|_| ()),
        fit_gabor(&[], 0, &opts).map(|_| ()),
    ] {
        assert!(matches!(
            result,
            Err(AnalysisError::InvalidCount { value: 0, .. })
        ));
    }
}

#[test]
fn atoms_of_another_patch_size_are_split_by_their_layout() {
    // 6 x 6 sub-fields (a `patch = 6` scale): 144 values per atom. The fits follow the layout,
    // and a dictionary of them is not mistaken for one of 256-value atoms.
    let layout = BinocularLayout::new(6);
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let truths: Vec<[GaborParams; 4]> = (0..3)
        .map(|_| {
            [0; 4].map(|_| {
                let lambda = rng.random_range(3.0..5.0);
                GaborParams {
                    amplitude: rng.random_range(0.2..0.5),
                    lambda,
                    theta: rng.random_range(0.0..PI),
                    psi: rng.random_range(-PI..PI),
                    sigma: rng.random_range(1.8..2.4),
                    beta: lambda / 5.0,
                    x_c: rng.random_range(3.0..4.0),
                    y_c: rng.random_range(3.0..4.0),
                }
            })
        })
        .collect();
    let data: Vec<f32> = truths
        .iter()
        .flat_map(|t| t.iter().flat_map(|g| g.render(6)))
        .map(|v| v as f32)
        .collect();
    assert_eq!(data.len(), 3 * layout.dim());
    let opts = GaborFitParams::default().check().unwrap();
    let fits = fit_dictionary(&data, &layout, &opts).unwrap();
    assert_eq!(fits.len(), 3);
    for (i, (fit, truth)) in fits.iter().zip(&truths).enumerate() {
        let atom = &data[i * layout.dim()..(i + 1) * layout.dim()];
        assert_eq!(fit, &fit_atom(atom, &layout, &opts).unwrap());
        for sub in SubField::ALL {
            assert!(fit.get(sub).residual < 1e-8, "atom {i} {sub:?}: {fit:?}");
            let want = truth[sub.index()].canonical();
            let got = fit.get(sub).params;
            assert!(
                (got.lambda / want.lambda - 1.0).abs() < 1e-3,
                "{want:?} vs {got:?}"
            );
        }
    }
    assert!(matches!(
        fit_dictionary(&data, &PAPER, &opts),
        Err(AnalysisError::WrongLength {
            expected: 512,
            got: 432
        })
    ));
    assert!(matches!(
        fit_atom(&data[..layout.dim()], &PAPER, &opts),
        Err(AnalysisError::WrongLength {
            expected: 256,
            got: 144
        })
    ));
}

fn shifted(g: &GaborParams, dx: f64, dy: f64) -> GaborParams {
    GaborParams {
        x_c: g.x_c + dx,
        y_c: g.y_c + dy,
        ..*g
    }
}

#[test]
fn disparity_and_velocity_of_shifted_gabors() {
    // Right = left shifted by d px horizontally: eq. 16 gives d. Left at t-1 = left at t
    // shifted by v along the carrier's normal: eq. 17 gives |v|.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..30 {
        let lambda = rng.random_range(4.0..8.0);
        // |theta| < 60 deg from vertical stripes, so that eq. 16 is well-conditioned.
        let theta = rng.random_range(-PI / 3.0..PI / 3.0);
        let left = GaborParams {
            amplitude: 0.25,
            lambda,
            theta,
            psi: rng.random_range(-PI..PI),
            sigma: 2.5,
            beta: lambda / 6.4,
            x_c: rng.random_range(4.0..5.0),
            y_c: rng.random_range(4.0..5.0),
        };
        // Keep the phase shift within half a period.
        let d = rng.random_range(-0.45..0.45) * lambda * theta.cos();
        let right = shifted(&left, d, 0.0);
        let v = rng.random_range(-0.45..0.45) * lambda;
        let prev = shifted(&left, v * theta.cos(), v * theta.sin());
        // On the generating parameters, canonical or not.
        assert!((disparity_px(&left, &right) - d).abs() < 1e-9);
        assert!((disparity_px(&left.canonical(), &right.canonical()) - d).abs() < 1e-9);
        assert!((velocity_px(&left.canonical(), &prev.canonical()) - v.abs()).abs() < 1e-9);
        // And through the fits of a whole atom.
        let atom = atom_from([
            left,
            right,
            prev,
            shifted(&right, v * theta.cos(), v * theta.sin()),
        ]);
        let fit = fit_atom(&atom, &PAPER, &Default::default()).unwrap();
        let t = atom_tuning(&fit);
        assert!((t.disparity_t_px - d).abs() < 1e-3, "d {d} vs {t:?}");
        assert!((t.disparity_prev_px - d).abs() < 1e-3, "d {d} vs {t:?}");
        assert!(
            (t.velocity_left_px - v.abs()).abs() < 1e-3,
            "v {v} vs {t:?}"
        );
        assert!(
            (t.velocity_right_px - v.abs()).abs() < 1e-3,
            "v {v} vs {t:?}"
        );
        let want = theta.rem_euclid(PI).to_degrees();
        let got = t.orientation_deg;
        assert!(
            (got - want).abs().min(180.0 - (got - want).abs()) < 0.05,
            "{want} vs {got}"
        );
        assert!(fit.get(SubField::RightPrevious).residual < 1e-9);
    }
}

#[test]
fn disparity_across_the_zero_degree_wrap() {
    // Left at theta = +0.02 rad, right at -0.02 rad: canonically the right one is near 180 deg
    // with its phase negated; the alignment must undo that.
    let left = GaborParams {
        amplitude: 0.3,
        lambda: 6.0,
        theta: 0.02,
        psi: 0.5,
        sigma: 2.5,
        beta: 1.0,
        x_c: 4.5,
        y_c: 4.5,
    };
    let right = GaborParams {
        theta: -0.02,
        psi: 0.5 - 2.0 * PI * 1.0 / 6.0,
        ..left
    };
    let d = disparity_px(&left.canonical(), &right.canonical());
    assert!((d - 1.0).abs() < 1e-3, "{d}");
}

#[test]
fn summary_shares_and_orientation_histogram() {
    const FLAT: aec_analysis::Binocularity = aec_analysis::Binocularity {
        index: Some(0.0),
        norm_index: Some(0.0),
        unexplained: [0.0; 2],
    };
    let mk = |o: f64, dt: f64, dp: f64, vl: f64, vr: f64| aec_analysis::AtomTuning {
        orientation_deg: o,
        disparity_t_px: dt,
        disparity_prev_px: dp,
        velocity_left_px: vl,
        velocity_right_px: vr,
        residuals: [0.01, 0.02, 0.03, 0.04],
        orientation_left_deg: o,
        binocularity_t: FLAT,
        binocularity_prev: FLAT,
        joint: None,
    };
    let t = [
        mk(0.0, 0.5, 0.5, 0.1, 0.2),
        mk(179.0, -0.9, 2.0, 0.3, 0.1),
        mk(90.0, 3.0, 0.0, 0.5, 0.6),
        mk(45.0, f64::INFINITY, 0.0, 0.7, 0.9),
    ];
    let s = summarize(&t).unwrap();
    assert_eq!(s.share_disparity_t_within_1px, 0.5);
    assert_eq!(s.share_disparity_both_within_1px, 0.25);
    assert_eq!((s.share_vertical, s.share_horizontal), (0.5, 0.25));
    assert!((s.residual_mean - 0.025).abs() < 1e-12);
    let r = aec_analysis::stats::pearson(&[0.1, 0.3, 0.5, 0.7], &[0.2, 0.1, 0.6, 0.9]).unwrap();
    assert_eq!(s.velocity_correlation, Some(r));
    // 8 bins of 22.5 deg, the first centred on 0 deg: 0 and 179 deg share it.
    let h = orientation_histogram(&t, 8).unwrap();
    assert_eq!(h.counts, vec![2, 0, 1, 0, 1, 0, 0, 0]);
    assert_eq!(
        s.orientation_shares,
        vec![0.5, 0.0, 0.25, 0.0, 0.25, 0.0, 0.0, 0.0]
    );
    // The infinite disparity is left out of the range: 5 % and 95 % of [-0.9, 0.5, 3].
    let [low, high] = s.disparity_t_range_px.unwrap();
    assert!((low - (-0.9 + 0.1 * 1.4)).abs() < 1e-12, "{low}");
    assert!((high - (0.5 + 0.9 * 2.5)).abs() < 1e-12, "{high}");
}

#[test]
fn joint_fits_read_phase_disparities_and_speeds_and_leave_out_unrelated_pairs() {
    // Pairs of one shape with two phases: the joint fit explains them (nothing unexplained) and
    // gives d = lambda dpsi / (2 pi cos theta) and v = lambda |dpsi| / (2 pi).
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for _ in 0..20 {
        let lambda = rng.random_range(4.0..8.0);
        let theta = rng.random_range(-PI / 4.0..PI / 4.0);
        let g = GaborParams {
            amplitude: 0.25,
            lambda,
            theta,
            psi: rng.random_range(-PI..PI),
            sigma: 2.5,
            beta: 1.0,
            x_c: rng.random_range(4.0..5.0),
            y_c: rng.random_range(4.0..5.0),
        };
        // Phase shifts small enough that dd + dr - dl (the disparity at t-1) stays within
        // (-pi, pi].
        let (dd, dl, dr) = (
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let with = |dpsi: f64| GaborParams {
            psi: g.psi - dpsi,
            ..g
        };
        // left_t = g; right_t phase-shifted by dd; left_t-1 by dl; right_t-1 by dd + dr.
        let atom = atom_from([g, with(dd), with(dl), with(dd + dr)]);
        let fit = fit_atom(&atom, &PAPER, &Default::default()).unwrap();
        let j = atom_tuning(&fit).joint.expect("joint fits by default");
        let d = lambda * dd / (2.0 * PI * theta.cos());
        assert!((j.disparity_t_px - d).abs() < 1e-3, "d {d} vs {j:?}");
        let d_prev = lambda * (dd + dr - dl) / (2.0 * PI * theta.cos());
        assert!(
            (j.disparity_prev_px - d_prev).abs() < 1e-3,
            "{d_prev} vs {j:?}"
        );
        assert!((j.velocity_left_px - lambda * dl.abs() / (2.0 * PI)).abs() < 1e-3);
        assert!((j.velocity_right_px - lambda * dr.abs() / (2.0 * PI)).abs() < 1e-3);
        assert!(j.unexplained.iter().all(|&u| u < 1e-6), "{j:?}");
    }
    // Independent random sub-fields (the Gabor initialisation) are no binocular shape: most
    // atoms' (left, right) pairs are left out. (Not all: where one sub-field holds most of the
    // pair's energy, fitting it alone leaves less than 20 % unexplained; 10 of these 40.)
    let atoms: Vec<f32> = (0..40)
        .flat_map(|_| atom_from(std::array::from_fn(|_| init_gabor(&mut rng))))
        .collect();
    let fits = aec_analysis::fit_dictionary(&atoms, &PAPER, &Default::default()).unwrap();
    let tunings: Vec<_> = fits.iter().map(atom_tuning).collect();
    let joint = summarize(&tunings).unwrap().joint.expect("joint summary");
    assert!(joint.atoms_binocular < 40 / 2, "{joint:?}");
}

#[test]
fn a_dictionary_of_known_disparities_and_velocities_is_measured_as_built() {
    // 96 atoms with chosen shifts: a known share within 1 px (never near the 1 px edge), and
    // left/right speeds equal for half the atoms and independent for the other half. The
    // summary of the fitted dictionary must give the numbers of the generating values.
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut atoms = Vec::new();
    let (mut d_true, mut vl_true, mut vr_true) = (Vec::new(), Vec::new(), Vec::new());
    let mut d_prev_true = Vec::new();
    for i in 0..96 {
        let lambda = rng.random_range(5.0..8.0);
        let theta = rng.random_range(-PI / 4.0..PI / 4.0);
        let g = GaborParams {
            amplitude: 0.25,
            lambda,
            theta,
            psi: rng.random_range(-PI..PI),
            sigma: 2.5,
            beta: 1.0,
            x_c: rng.random_range(4.0..5.0),
            y_c: rng.random_range(4.0..5.0),
        };
        let near = i % 3 != 0;
        let magnitude = if near {
            rng.random_range(0.0..0.8)
        } else {
            rng.random_range(1.3..0.45 * lambda * theta.cos())
        };
        let d = if rng.random_bool(0.5) {
            magnitude
        } else {
            -magnitude
        };
        let vl = rng.random_range(0.0..0.4) * lambda;
        let vr = if i % 2 == 0 {
            vl
        } else {
            rng.random_range(0.0..0.4) * lambda
        };
        let step = |v: f64| (v * theta.cos(), v * theta.sin());
        let right = shifted(&g, d, 0.0);
        let (lx, ly) = step(vl);
        let (rx, ry) = step(vr);
        atoms.extend(atom_from([
            g,
            right,
            shifted(&g, lx, ly),
            shifted(&right, rx, ry),
        ]));
        // Unequal speeds change the disparity: at t-1 the right sub-field is shifted by
        // (vr - vl) more along the carrier's normal, i.e. (vr - vl) / cos theta px more in x
        // (eq. 16 wraps it into one period, lambda / cos theta).
        let period = lambda / theta.cos();
        let d_prev = d + (vr - vl) / theta.cos();
        d_prev_true.push(d_prev - period * (d_prev / period).round());
        d_true.push(d);
        vl_true.push(vl);
        vr_true.push(vr);
    }
    let fits = aec_analysis::fit_dictionary(&atoms, &PAPER, &Default::default()).unwrap();
    let tunings: Vec<_> = fits.iter().map(atom_tuning).collect();
    for (k, t) in tunings.iter().enumerate() {
        assert!(
            (t.disparity_t_px - d_true[k]).abs() < 1e-3,
            "atom {k}: {t:?}"
        );
        assert!(
            (t.disparity_prev_px - d_prev_true[k]).abs() < 1e-3,
            "atom {k}: {t:?}"
        );
        assert!(
            (t.velocity_left_px - vl_true[k]).abs() < 1e-3,
            "atom {k}: {t:?}"
        );
        assert!(
            (t.velocity_right_px - vr_true[k]).abs() < 1e-3,
            "atom {k}: {t:?}"
        );
    }
    let s = summarize(&tunings).unwrap();
    assert_eq!(s.share_disparity_t_within_1px, 64.0 / 96.0);
    let both = (0..96)
        .filter(|&k| d_true[k].abs() <= 1.0 && d_prev_true[k].abs() <= 1.0)
        .count();
    assert!(both > 10 && both < 64, "{both}");
    assert_eq!(s.share_disparity_both_within_1px, both as f64 / 96.0);
    let rho = aec_analysis::stats::pearson(&vl_true, &vr_true).unwrap();
    let measured = s.velocity_correlation.unwrap();
    assert!((measured - rho).abs() < 1e-3, "rho {measured} vs {rho}");
    assert!(
        rho > 0.3 && rho < 0.8,
        "the sample mixes equal and independent speeds: {rho}"
    );
}
