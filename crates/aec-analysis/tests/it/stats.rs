//! Statistics against reference values.
//!
//! Reference numbers were computed once with SciPy 1.17.1 / NumPy 2.4.6 and pinned here; the
//! exact call is in the comment above each one (`from scipy import stats`, `np` is NumPy).
//! The samples are small hand-made data sets with unequal sizes and spreads.

use aec_analysis::stats::{
    StatsError, brown_forsythe, cohens_d, histogram, histogram_edges, mean, median, pearson,
    quantile, std_dev, student_t_test, welch_t_test,
};

const A: [f64; 10] = [19.8, 20.4, 19.6, 17.8, 18.5, 18.9, 18.3, 18.9, 19.5, 22.0];
const B: [f64; 20] = [
    28.2, 26.6, 20.1, 23.3, 25.2, 22.1, 17.7, 27.6, 20.6, 13.7, 23.2, 17.5, 20.6, 18.0, 23.9, 21.6,
    24.3, 20.4, 23.9, 13.3,
];
const G1: [f64; 10] = [8.88, 9.12, 9.04, 8.98, 9.00, 9.08, 9.01, 8.85, 9.06, 8.99];
const G2: [f64; 10] = [8.88, 8.95, 9.29, 9.44, 9.15, 9.58, 8.36, 9.18, 8.67, 9.05];
const G3: [f64; 10] = [8.95, 9.12, 8.95, 8.85, 9.03, 8.84, 9.07, 8.98, 8.86, 8.98];

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn student_t_test_matches_scipy() {
    // stats.ttest_ind(A, B) -> statistic -1.6544465858664001, pvalue 0.10920550418088569, df 28
    let t = student_t_test(&A, &B).unwrap();
    assert!(close(t.statistic, -1.6544465858664001, 1e-12), "{t:?}");
    assert_eq!(t.df, 28.0);
    assert!(close(t.p_value, 0.10920550418088569, 1e-9), "{t:?}");
}

#[test]
fn welch_t_test_matches_scipy() {
    // stats.ttest_ind(A, B, equal_var=False)
    //   -> statistic -2.225512039969852, pvalue 0.035484530830010394, df 24.524634944257343
    let t = welch_t_test(&A, &B).unwrap();
    assert!(close(t.statistic, -2.225512039969852, 1e-12), "{t:?}");
    assert!(close(t.df, 24.524634944257343, 1e-12), "{t:?}");
    assert!(close(t.p_value, 0.035484530830010394, 1e-9), "{t:?}");
}

#[test]
fn tiny_p_values_keep_their_precision() {
    // c = np.linspace(0, 1, 200); stats.ttest_ind(c, c + 0.3) -> t -10.314589001441437,
    // p 2.89575923265307e-22; stats.ttest_ind(c, c + 0.6) -> t -20.62917800288288,
    // p 7.891271374312443e-65 (the paper reports p < 1e-57: 1 - cdf would give 0 here).
    let c: Vec<f64> = (0..200).map(|i| i as f64 / 199.0).collect();
    for (shift, t_ref, p_ref) in [
        (0.3, -10.314589001441437, 2.89575923265307e-22),
        (0.6, -20.62917800288288, 7.891271374312443e-65),
    ] {
        let d: Vec<f64> = c.iter().map(|v| v + shift).collect();
        let t = student_t_test(&c, &d).unwrap();
        assert!(close(t.statistic, t_ref, 1e-10), "{t:?}");
        assert!(close(t.p_value, p_ref, 1e-6), "{t:?}");
    }
}

#[test]
fn cohens_d_matches_pooled_formula() {
    // (A.mean() - B.mean()) / sqrt(((nA-1) A.var(ddof=1) + (nB-1) B.var(ddof=1)) / (nA+nB-2))
    //   = -0.6407644074250287 (NumPy)
    let d = cohens_d(&A, &B).unwrap();
    assert!(close(d, -0.6407644074250287, 1e-12), "{d}");
    // Antisymmetric and shift invariant.
    let shifted: Vec<f64> = B.iter().map(|v| v + 100.0).collect();
    assert!(close(cohens_d(&B, &A).unwrap(), 0.6407644074250287, 1e-12));
    assert!(cohens_d(&shifted, &B).unwrap() > 0.0);
}

#[test]
fn brown_forsythe_matches_scipy() {
    // stats.levene(G1, G2, G3, center='median') -> 7.584952754501659, p 0.002431505967249677
    let f = brown_forsythe(&[&G1, &G2, &G3]).unwrap();
    assert!(close(f.statistic, 7.584952754501659, 1e-10), "{f:?}");
    assert_eq!((f.df_between, f.df_within), (2.0, 27.0));
    assert!(close(f.p_value, 0.002431505967249677, 1e-8), "{f:?}");
    // stats.levene(A, B, center='median') -> 8.600087319000778, p 0.006632208423296248
    let f = brown_forsythe(&[&A, &B]).unwrap();
    assert!(close(f.statistic, 8.600087319000778, 1e-10), "{f:?}");
    assert!(close(f.p_value, 0.006632208423296248, 1e-8), "{f:?}");
}

#[test]
fn pearson_matches_scipy() {
    // stats.pearsonr([1,2,3,4,5,6], [2,1,4,3,7,5]).statistic -> 0.7917946548886295
    let r = pearson(
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        &[2.0, 1.0, 4.0, 3.0, 7.0, 5.0],
    )
    .unwrap();
    assert!(close(r, 0.7917946548886295, 1e-12), "{r}");
    let x = [1.0, 2.0, 3.0];
    assert!(close(
        pearson(&x, &[-2.0, -4.0, -6.0]).unwrap(),
        -1.0,
        1e-15
    ));
}

#[test]
fn quantiles_match_numpy_linear() {
    // [float(np.quantile(q, p)) for p in (0, 0.1, 0.25, 0.5, 0.75, 0.9, 1)]
    //   -> [1.0, 1.0, 1.75, 3.5, 5.25, 6.8999999999999995, 9.0]
    let q = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
    let levels = [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0];
    let want = [1.0, 1.0, 1.75, 3.5, 5.25, 6.8999999999999995, 9.0];
    for (p, w) in levels.iter().zip(want) {
        assert!((quantile(&q, *p).unwrap() - w).abs() < 1e-12, "q({p})");
    }
    assert_eq!(median(&q).unwrap(), 3.5);
    assert_eq!(quantile(&[7.0], 0.3).unwrap(), 7.0);
}

#[test]
fn mean_and_sd() {
    assert_eq!(mean(&[1.0, 2.0, 6.0]).unwrap(), 3.0);
    // Sample SD of 2, 4, 4, 4, 5, 5, 7, 9 with n - 1: sqrt(32 / 7).
    let sd = std_dev(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
    assert!((sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-14);
}

#[test]
fn degenerate_input_is_an_error_not_nan() {
    assert!(matches!(mean(&[]), Err(StatsError::TooFewValues { .. })));
    assert!(matches!(
        student_t_test(&[1.0], &A),
        Err(StatsError::TooFewValues { .. })
    ));
    assert!(matches!(
        student_t_test(&[1.0, 1.0], &[1.0, 1.0]),
        Err(StatsError::ZeroVariance { .. })
    ));
    assert!(matches!(
        welch_t_test(&[1.0, f64::NAN], &A),
        Err(StatsError::NonFinite { index: 1 })
    ));
    assert!(matches!(
        pearson(&[1.0, 2.0], &[1.0]),
        Err(StatsError::LengthMismatch { .. })
    ));
    assert!(matches!(
        pearson(&[1.0, 2.0], &[3.0, 3.0]),
        Err(StatsError::ZeroVariance { .. })
    ));
    assert!(matches!(
        quantile(&A, 1.5),
        Err(StatsError::InvalidQuantile(_))
    ));
    assert!(matches!(
        brown_forsythe(&[&A]),
        Err(StatsError::TooFewValues { .. })
    ));
    assert!(matches!(
        histogram(&A, 1.0, 1.0, 3),
        Err(StatsError::InvalidBins { .. })
    ));
}

#[test]
fn histogram_counts_numpy_style() {
    // np.histogram([0, 0.5, 1, 1.5, 2, 3], bins=2, range=(0, 2)) -> counts [2, 3]; 3 is outside.
    let h = histogram(&[0.0, 0.5, 1.0, 1.5, 2.0, 3.0], 0.0, 2.0, 2).unwrap();
    assert_eq!(h.counts, vec![2, 3]);
    assert_eq!(h.outside, 1);
    assert_eq!(h.total(), 6);
    assert_eq!(h.bin_centre(1), 1.5);
}

#[test]
fn histogram_with_edges_counts_half_open_bins_and_a_closed_last_one() {
    // The convention of np.histogram(x, bins=edges) and MATLAB's histcounts(x, edges): a value
    // on an inner edge belongs to the bin above it, the upper edge to the last bin.
    let edges = [-1.0, -0.85, -0.5, -0.15, 0.15, 0.5, 0.85, 1.0];
    let x = [
        -1.0,
        -0.9,
        -0.85,
        -0.2,
        -0.15,
        0.0,
        0.15,
        0.49,
        0.5,
        0.85,
        0.99,
        1.0,
        1.2,
        -1.01,
        f64::NAN,
    ];
    let h = histogram_edges(&x, &edges).unwrap();
    assert_eq!(h.counts, vec![2, 1, 1, 2, 2, 1, 3]);
    assert_eq!(h.outside, 3);
    for bad in [&[0.0][..], &[0.0, 0.0], &[1.0, 0.0], &[0.0, f64::INFINITY]] {
        assert!(matches!(
            histogram_edges(&x, bad),
            Err(StatsError::InvalidEdges(_))
        ));
    }
}
