//! The rearing measures (Klimmasch et al. 2021) on synthetic atoms: the binocularity index of
//! eq. 11 and its fit-free form, which atoms they count, and the orientation histogram of the
//! left eye's fits.

use std::f64::consts::PI;

use aec_analysis::{
    AnalysisError, AtomTuning, BinocularLayout, GaborFitParams, GaborParams, LEFT_ORIENTATION_BINS,
    RearingParams, atom_tuning, fit_atom, fit_dictionary, left_orientation_histogram,
    rearing_summary,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PAPER: BinocularLayout = BinocularLayout::new(8);

fn gabor(theta: f64, psi: f64) -> GaborParams {
    GaborParams {
        amplitude: 1.0,
        lambda: 5.0,
        theta,
        psi,
        sigma: 2.2,
        beta: 0.9,
        x_c: 4.4,
        y_c: 4.7,
    }
}

/// An atom of four sub-fields `[left_t, right_t, left_t-1, right_t-1]`, each `scale * g`
/// (a zero scale leaves the sub-field empty).
fn atom(parts: [(f64, GaborParams); 4]) -> Vec<f32> {
    parts
        .iter()
        .flat_map(|(scale, g)| g.render(8).into_iter().map(move |v| (scale * v) as f32))
        .collect()
}

/// The same atom with the eyes swapped.
fn swap_eyes(a: &[f32]) -> Vec<f32> {
    [&a[64..128], &a[..64], &a[192..], &a[128..192]].concat()
}

fn tuning(a: &[f32]) -> AtomTuning {
    atom_tuning(&fit_atom(a, &PAPER, &GaborFitParams::default().check().unwrap()).unwrap())
}

#[test]
fn one_eye_zeroed_reads_monocular_with_the_papers_signs() {
    let g = gabor(0.7, 0.4);
    let left_only = tuning(&atom([(1.0, g), (0.0, g), (1.0, g), (0.0, g)]));
    let right_only = tuning(&atom([(0.0, g), (1.0, g), (0.0, g), (1.0, g)]));
    for b in [left_only.binocularity_t, left_only.binocularity_prev] {
        // -1: left-monocular (the paper's sign).
        assert_eq!((b.index, b.norm_index), (Some(-1.0), Some(-1.0)), "{b:?}");
    }
    for b in [right_only.binocularity_t, right_only.binocularity_prev] {
        assert_eq!((b.index, b.norm_index), (Some(1.0), Some(1.0)), "{b:?}");
    }
    // The empty eye's fit leaves nothing unexplained: the atom counts.
    assert!(left_only.binocularity_t.fitted(0.2));
}

#[test]
fn equal_halves_read_binocular_and_antiphase_ones_too() {
    let g = gabor(1.1, -0.8);
    let same = tuning(&atom([(1.0, g); 4])).binocularity_t;
    assert_eq!((same.index, same.norm_index), (Some(0.0), Some(0.0)));
    // The right eye in antiphase: driven by both eyes alike (absolute responses).
    let anti = gabor(1.1, -0.8 + PI);
    let b = tuning(&atom([(1.0, g), (1.0, anti), (1.0, g), (1.0, anti)])).binocularity_t;
    let (index, norm) = (b.index.unwrap(), b.norm_index.unwrap());
    assert!(index.abs() < 1e-9 && norm.abs() < 1e-9, "{b:?}");
}

#[test]
fn a_right_half_at_half_the_amplitude_reads_minus_a_third() {
    let g = gabor(2.0, 1.3);
    let b = tuning(&atom([(1.0, g), (0.5, g), (1.0, g), (0.5, g)])).binocularity_t;
    let want = (0.5 - 1.0) / (0.5 + 1.0);
    assert!((b.index.unwrap() - want).abs() < 1e-12, "{b:?}");
    assert!((b.norm_index.unwrap() - want).abs() < 1e-12, "{b:?}");
}

#[test]
fn the_dominant_eyes_fit_is_the_stimulus() {
    // Left: one Gabor; right: a weaker Gabor of another orientation. The left fit dominates
    // and responds little through the right sub-field, so eq. 11 reads the atom as far more
    // monocular than the norms do.
    let (a, c) = (gabor(0.3, 0.2), gabor(1.6, -1.0));
    let b = tuning(&atom([(1.0, a), (0.6, c), (1.0, a), (0.6, c)])).binocularity_t;
    let (ra, rc) = (a.render(8), c.render(8));
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    let (l, r) = (dot(&ra, &ra), (0.6 * dot(&ra, &rc)).abs());
    let want = (r - l) / (r + l);
    assert!((b.index.unwrap() - want).abs() < 1e-3, "{b:?} vs {want}");
    let want_norm =
        (0.6 * dot(&rc, &rc).sqrt() - l.sqrt()) / (0.6 * dot(&rc, &rc).sqrt() + l.sqrt());
    assert!((b.norm_index.unwrap() - want_norm).abs() < 1e-6, "{b:?}");
    assert!(b.index.unwrap() < want_norm - 0.2, "{b:?}");
    // Swapping the eyes negates both.
    let s = tuning(&swap_eyes(&atom([(1.0, a), (0.6, c), (1.0, a), (0.6, c)]))).binocularity_t;
    assert_eq!(s.index.map(|x| -x), b.index);
    assert_eq!(s.norm_index.map(|x| -x), b.norm_index);
}

#[test]
fn badly_fitted_atoms_are_left_out_of_eq_11_but_not_of_the_fit_free_form() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let g = gabor(0.5, 0.0);
    let mut data = atom([(1.0, g), (1.0, g), (1.0, g), (1.0, g)]);
    data.extend(atom([(1.0, g), (0.0, g), (1.0, g), (0.0, g)]));
    // Third atom: white noise in the left eye at t, as strong as the right eye's Gabor.
    let mut noisy = atom([(0.0, g), (1.0, g), (1.0, g), (1.0, g)]);
    let energy: f64 = noisy[64..128].iter().map(|&x| f64::from(x * x)).sum();
    let noise: Vec<f64> = (0..64).map(|_| rng.random_range(-1.0..1.0)).collect();
    let scale = (energy / noise.iter().map(|x| x * x).sum::<f64>()).sqrt();
    for (v, n) in noisy[..64].iter_mut().zip(&noise) {
        *v = (n * scale) as f32;
    }
    data.extend(noisy);
    let opts = GaborFitParams::default().check().unwrap();
    let tunings: Vec<AtomTuning> = fit_dictionary(&data, &PAPER, &opts)
        .unwrap()
        .iter()
        .map(atom_tuning)
        .collect();
    let unexplained = tunings[2].binocularity_t.unexplained[0];
    assert!(unexplained > 0.2, "the noise is fitted: {unexplained}");
    let s = rearing_summary(&tunings, &RearingParams::default().check().unwrap()).unwrap();
    assert_eq!(
        (
            s.atoms,
            s.binocularity_t.excluded,
            s.binocularity_t.counted()
        ),
        (3, 1, 2)
    );
    // The binocular atom in the middle bin, the left-monocular one in the first.
    assert_eq!(s.binocularity_t.counts, vec![1, 0, 0, 1, 0, 0, 0]);
    assert_eq!(s.binocularity_t.shares[0], 0.5);
    // t-1 is clean in all three.
    assert_eq!(
        (s.binocularity_prev.excluded, s.binocularity_prev.counted()),
        (0, 3)
    );
    // Every atom counts in the fit-free form.
    assert_eq!(
        (
            s.norm_binocularity_t.excluded,
            s.norm_binocularity_t.counted()
        ),
        (0, 3)
    );
    // The left eye's noise fit is left out of the orientation histogram too.
    assert_eq!(
        (s.orientation_left.total(), s.orientation_left.outside),
        (3, 1)
    );
    // A looser threshold admits it.
    let loose = RearingParams {
        max_unexplained: 1.0,
        ..RearingParams::default()
    };
    let s = rearing_summary(&tunings, &loose.check().unwrap()).unwrap();
    assert_eq!(
        (s.binocularity_t.excluded, s.orientation_left.outside),
        (0, 0)
    );
}

/// A sub-field of bars drawn by hand, without the Gabor model: a carrier that varies along the
/// columns only (`vertical`) or along the rows only, under a round Gaussian.
fn bars(vertical: bool) -> Vec<f32> {
    let mut out = Vec::with_capacity(64);
    for r in 0..8 {
        for c in 0..8 {
            let (x, y) = (c as f64 + 1.0 - 4.5, r as f64 + 1.0 - 4.5);
            let along = if vertical { x } else { y };
            let env = (-(x * x + y * y) / (2.0 * 2.5 * 2.5)).exp();
            out.push((env * (2.0 * PI * along / 5.0).cos()) as f32);
        }
    }
    out
}

#[test]
fn vertical_bars_have_orientation_zero_and_horizontal_ones_ninety() {
    for (vertical, want_deg, bin) in [(true, 0.0, 0), (false, 90.0, 6)] {
        let s = bars(vertical);
        let data: Vec<f32> = [&s[..], &s[..], &s[..], &s[..]].concat();
        let t = tuning(&data);
        let d = (t.orientation_left_deg - want_deg).rem_euclid(180.0);
        assert!(d.min(180.0 - d) < 0.5, "{}", t.orientation_left_deg);
        let h = left_orientation_histogram(&[t], 0.2).unwrap();
        assert_eq!(h.counts.len(), LEFT_ORIENTATION_BINS);
        assert_eq!(h.counts[bin], 1, "vertical {vertical}: {:?}", h.counts);
        assert_eq!(h.bin_centre(bin), want_deg);
    }
}

#[test]
fn bin_edges_and_thresholds_are_checked_and_used() {
    let bad_edges: [&[f64]; 5] = [
        &[-1.0],
        &[-1.0, 0.0, 0.0, 1.0],
        &[-0.9, 1.0],
        &[-1.0, 0.5],
        &[-1.0, f64::NAN, 1.0],
    ];
    for edges in bad_edges {
        let p = RearingParams {
            binocularity_edges: edges.to_vec(),
            ..RearingParams::default()
        };
        assert!(
            matches!(p.check(), Err(AnalysisError::InvalidBinocularityEdges(_))),
            "{edges:?}"
        );
    }
    for share in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let p = RearingParams {
            max_unexplained: share,
            ..RearingParams::default()
        };
        assert!(matches!(p.check(), Err(AnalysisError::InvalidShare { .. })));
    }
    // Two bins: left-dominated and right-dominated (0 itself is in the right one).
    let g = gabor(0.5, 0.0);
    let data = [
        atom([(1.0, g), (0.2, g), (1.0, g), (1.0, g)]),
        atom([(1.0, g); 4]),
        atom([(0.3, g), (1.0, g), (1.0, g), (1.0, g)]),
    ]
    .concat();
    let opts = GaborFitParams::default().check().unwrap();
    let tunings: Vec<AtomTuning> = fit_dictionary(&data, &PAPER, &opts)
        .unwrap()
        .iter()
        .map(atom_tuning)
        .collect();
    let two = RearingParams {
        binocularity_edges: vec![-1.0, 0.0, 1.0],
        ..RearingParams::default()
    };
    let s = rearing_summary(&tunings, &two.check().unwrap()).unwrap();
    assert_eq!(s.binocularity_t.counts, vec![1, 2]);
    assert_eq!(s.norm_binocularity_t.counts, vec![1, 2]);
    assert!(matches!(
        rearing_summary(&[], &two.check().unwrap()),
        Err(AnalysisError::Stats(_))
    ));
}
