//! Property tests of the analysis maths.

use std::f64::consts::PI;

use aec_analysis::stats::{cohens_d, quantile, student_t_test, welch_t_test};
use aec_analysis::{
    BinocularLayout, FrameResponses, GaborFitParams, GaborParams, atom_tuning, binocularity_index,
    disparity_px, eye_contrast, fit_atom, velocity_px, wrap_angle,
};
use proptest::prelude::*;

fn gabor() -> impl Strategy<Value = GaborParams> {
    (
        -1.0f64..1.0,
        2.0f64..16.0,
        -7.0f64..7.0,
        -7.0f64..7.0,
        0.5f64..5.0,
        0.2f64..3.0,
        1.0f64..8.0,
        1.0f64..8.0,
    )
        .prop_map(
            |(amplitude, lambda, theta, psi, sigma, beta, x_c, y_c)| GaborParams {
                amplitude,
                lambda,
                theta,
                psi,
                sigma,
                beta,
                x_c,
                y_c,
            },
        )
}

fn sample() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-100.0f64..100.0, 3..40)
}

proptest! {
    #[test]
    fn canonical_form_renders_the_same_function(g in gabor()) {
        let c = g.canonical();
        prop_assert!(c.amplitude >= 0.0);
        prop_assert!((0.0..PI).contains(&c.theta));
        prop_assert!(c.psi > -PI && c.psi <= PI);
        for (a, b) in g.render(8).iter().zip(c.render(8)) {
            prop_assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn preferences_do_not_depend_on_the_representation(a in gabor(), b in gabor()) {
        // Same functions, different parameter vectors: same disparity and velocity.
        let (d0, d1) = (disparity_px(&a, &b), disparity_px(&a.canonical(), &b.canonical()));
        prop_assume!(d0.is_finite() && d0.abs() < 1e6);
        // Away from the +-pi wrap of the phase difference, where rounding may pick either end.
        prop_assume!((d0.abs() * 2.0 * PI / (0.5 * (a.lambda + b.lambda))) < 0.99 * PI);
        prop_assert!((d0 - d1).abs() < 1e-6 * (1.0 + d0.abs()), "{d0} vs {d1}");
        let lambda = 0.5 * (a.lambda + b.lambda);
        let (v0, v1) = (velocity_px(&a, &b), velocity_px(&a.canonical(), &b.canonical()));
        prop_assert!((v0 - v1).abs() < 1e-6 * (1.0 + v0));
        prop_assert!(v0 >= 0.0 && v0 <= lambda / 2.0 + 1e-9);
    }

    #[test]
    fn wrapped_angles_are_in_range_and_congruent(a in -100.0f64..100.0) {
        let w = wrap_angle(a);
        prop_assert!(w > -PI && w <= PI);
        let k = (a - w) / (2.0 * PI);
        prop_assert!((k - k.round()).abs() < 1e-9);
    }

    #[test]
    fn quantiles_are_monotone_and_bounded(x in sample(), p in 0.0f64..1.0, q in 0.0f64..1.0) {
        let (lo, hi) = if p <= q { (p, q) } else { (q, p) };
        let (a, b) = (quantile(&x, lo).unwrap(), quantile(&x, hi).unwrap());
        let min = x.iter().copied().fold(f64::INFINITY, f64::min);
        let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        prop_assert!(a <= b && a >= min && b <= max);
    }

    #[test]
    fn t_tests_are_antisymmetric_and_shift_invariant(a in sample(), b in sample(), s in -50.0f64..50.0) {
        let (Ok(t), Ok(w), Ok(d)) = (student_t_test(&a, &b), welch_t_test(&a, &b), cohens_d(&a, &b)) else {
            return Ok(());
        };
        let t2 = student_t_test(&b, &a).unwrap();
        prop_assert!((t.statistic + t2.statistic).abs() < 1e-9 * (1.0 + t.statistic.abs()));
        prop_assert!((t.p_value - t2.p_value).abs() < 1e-12);
        prop_assert!((0.0..=1.0).contains(&t.p_value) && (0.0..=1.0).contains(&w.p_value));
        let a2: Vec<f64> = a.iter().map(|v| v + s).collect();
        let b2: Vec<f64> = b.iter().map(|v| v + s).collect();
        let d2 = cohens_d(&a2, &b2).unwrap();
        prop_assert!((d - d2).abs() < 1e-6 * (1.0 + d.abs()));
    }
}

/// A response or norm: zero, tiny, or of any sign and size.
fn response() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), -1e-300f64..1e-300, -10.0f64..10.0]
}

/// The scale of one eye's Gabor in an atom: empty, weak or strong.
fn eye_scale() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), 0.05f64..1.0]
}

proptest! {
    #[test]
    fn binocularity_is_bounded_and_flips_when_the_eyes_swap(
        ll in response(), lr in response(), rl in response(), rr in response()
    ) {
        let r = FrameResponses { left_fit: [ll, lr], right_fit: [rl, rr] };
        let (b, s) = (binocularity_index(&r), binocularity_index(&r.swapped()));
        prop_assert_eq!(s.map(|x| -x), b);
        if let Some(b) = b {
            prop_assert!((-1.0..=1.0).contains(&b), "{}", b);
        }
        let (n, m) = (eye_contrast(ll, rr), eye_contrast(rr, ll));
        prop_assert_eq!(m.map(|x| -x), n);
        if let Some(n) = n {
            prop_assert!((-1.0..=1.0).contains(&n), "{}", n);
        }
    }
}

proptest! {
    // Each case fits eight sub-fields.
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn binocularity_of_fitted_atoms_is_bounded_and_flips_when_the_eyes_swap(
        left in gabor(), right in gabor(), sl in eye_scale(), sr in eye_scale()
    ) {
        prop_assume!(sl > 0.0 || sr > 0.0);
        let render = |g: &GaborParams, s: f64| g.render(8).into_iter().map(move |v| (s * v) as f32);
        let atom: Vec<f32> = render(&left, sl)
            .chain(render(&right, sr))
            .chain(render(&left, sl))
            .chain(render(&right, sr))
            .collect();
        let swapped: Vec<f32> = [&atom[64..128], &atom[..64], &atom[192..], &atom[128..192]].concat();
        let opts = GaborFitParams { joint: false, ..GaborFitParams::default() }.check().unwrap();
        let layout = BinocularLayout::new(8);
        let b = atom_tuning(&fit_atom(&atom, &layout, &opts).unwrap()).binocularity_t;
        let s = atom_tuning(&fit_atom(&swapped, &layout, &opts).unwrap()).binocularity_t;
        for x in [b.index, b.norm_index].into_iter().flatten() {
            prop_assert!((-1.0..=1.0).contains(&x), "{:?}", b);
        }
        prop_assert_eq!(s.index.map(|x| -x), b.index);
        prop_assert_eq!(s.norm_index.map(|x| -x), b.norm_index);
        prop_assert_eq!(s.unexplained, [b.unexplained[1], b.unexplained[0]]);
    }
}
