//! Statistics used in section 3 of the paper: Student's t-test (and Welch's), Cohen's d, the
//! Brown-Forsythe test, quantiles and medians, Pearson's correlation, histograms. (The
//! median-and-quartiles summary of the test errors, `Quartiles`, is part of the test results
//! that checkpoints hold, so it lives with them in `aec_experiment::summary`; it uses the same
//! interpolation as [`quantile_sorted`].)
//!
//! All functions take `f64` samples, reject NaN and infinite values, and return typed errors
//! instead of NaN for degenerate input. p-values come from the regularised incomplete beta
//! function of `statrs`, evaluated directly on the tail so that p-values far below `1e-16`
//! (the paper reports `p < 1e-57`) keep their precision.

use serde::{Deserialize, Serialize};
use statrs::function::beta::beta_reg;

/// Errors of the statistics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StatsError {
    /// A sample is too small for the statistic.
    #[error("{what} needs at least {needed} values, got {got}")]
    TooFewValues {
        /// The statistic or sample.
        what: &'static str,
        /// Minimum number of values.
        needed: usize,
        /// Number given.
        got: usize,
    },
    /// Two paired samples differ in length.
    #[error("paired samples differ in length: {left} vs {right}")]
    LengthMismatch {
        /// Length of the first sample.
        left: usize,
        /// Length of the second sample.
        right: usize,
    },
    /// A value is NaN or infinite.
    #[error("value at index {index} is not finite")]
    NonFinite {
        /// Index of the first non-finite value (within its sample).
        index: usize,
    },
    /// The statistic is undefined because the data have no spread.
    #[error("{what} is undefined: the data have zero variance")]
    ZeroVariance {
        /// The statistic.
        what: &'static str,
    },
    /// A quantile level outside `[0, 1]`.
    #[error("quantile level must be in [0, 1], got {0}")]
    InvalidQuantile(f64),
    /// A histogram with no bins or an empty or non-finite range.
    #[error(
        "histogram needs bins >= 1 and a finite range low < high, got {bins} bins on [{low}, {high}]"
    )]
    InvalidBins {
        /// Bins requested.
        bins: usize,
        /// Lower edge.
        low: f64,
        /// Upper edge.
        high: f64,
    },
    /// Histogram edges that are fewer than 2, not finite or not strictly increasing.
    #[error("histogram edges must be 2 or more finite, strictly increasing values, got {0:?}")]
    InvalidEdges(Vec<f64>),
}

fn check(what: &'static str, x: &[f64], needed: usize) -> Result<(), StatsError> {
    if x.len() < needed {
        return Err(StatsError::TooFewValues {
            what,
            needed,
            got: x.len(),
        });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StatsError::NonFinite { index }),
        None => Ok(()),
    }
}

/// Arithmetic mean.
///
/// # Errors
/// [`StatsError::TooFewValues`] for an empty sample, [`StatsError::NonFinite`].
pub fn mean(x: &[f64]) -> Result<f64, StatsError> {
    check("mean", x, 1)?;
    Ok(x.iter().sum::<f64>() / x.len() as f64)
}

/// Sample variance with Bessel's correction (`n - 1` in the denominator).
///
/// # Errors
/// [`StatsError::TooFewValues`] for fewer than 2 values, [`StatsError::NonFinite`].
pub fn variance(x: &[f64]) -> Result<f64, StatsError> {
    check("variance", x, 2)?;
    let m = x.iter().sum::<f64>() / x.len() as f64;
    Ok(x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64)
}

/// Sample standard deviation (`n - 1` in the denominator).
///
/// # Errors
/// As [`variance`].
pub fn std_dev(x: &[f64]) -> Result<f64, StatsError> {
    variance(x).map(f64::sqrt)
}

/// Quantile of an ascending sorted sample by linear interpolation between order statistics:
/// position `h = q (n - 1)`, value `x[floor h] + (h - floor h) (x[floor h + 1] - x[floor h])`
/// (Hyndman-Fan type 7, NumPy's default `method="linear"`).
///
/// # Errors
/// [`StatsError::TooFewValues`] for an empty sample, [`StatsError::InvalidQuantile`],
/// [`StatsError::NonFinite`]. The order is not checked.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Result<f64, StatsError> {
    if !(0.0..=1.0).contains(&q) {
        return Err(StatsError::InvalidQuantile(q));
    }
    check("quantile", sorted, 1)?;
    let h = q * (sorted.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    Ok(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Quantile of an unsorted sample (see [`quantile_sorted`] for the method).
///
/// # Errors
/// As [`quantile_sorted`].
pub fn quantile(x: &[f64], q: f64) -> Result<f64, StatsError> {
    check("quantile", x, 1)?;
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    quantile_sorted(&s, q)
}

/// Median (the 0.5 quantile, linear interpolation).
///
/// # Errors
/// As [`quantile`].
pub fn median(x: &[f64]) -> Result<f64, StatsError> {
    quantile(x, 0.5)
}

/// Result of a t-test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TTest {
    /// t statistic, `(mean(a) - mean(b)) / standard error`.
    pub statistic: f64,
    /// Degrees of freedom (fractional for Welch's test).
    pub df: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Two-sided p-value of a t statistic with `df` degrees of freedom:
/// `P(|T| >= |t|) = I_{df / (df + t^2)}(df / 2, 1 / 2)`.
fn t_two_sided(t: f64, df: f64) -> f64 {
    beta_reg(df / 2.0, 0.5, df / (df + t * t))
}

fn mean_var(what: &'static str, x: &[f64]) -> Result<(f64, f64), StatsError> {
    check(what, x, 2)?;
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    Ok((m, v))
}

/// Student's two-sample t-test with pooled variance (equal variances assumed), two-sided, as
/// `scipy.stats.ttest_ind(a, b)`.
///
/// # Errors
/// [`StatsError::TooFewValues`] if a sample has fewer than 2 values, [`StatsError::NonFinite`],
/// [`StatsError::ZeroVariance`] if both samples are constant.
pub fn student_t_test(a: &[f64], b: &[f64]) -> Result<TTest, StatsError> {
    let (ma, va) = mean_var("t-test sample a", a)?;
    let (mb, vb) = mean_var("t-test sample b", b)?;
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let df = na + nb - 2.0;
    let pooled = ((na - 1.0) * va + (nb - 1.0) * vb) / df;
    let se = (pooled * (1.0 / na + 1.0 / nb)).sqrt();
    if se == 0.0 {
        return Err(StatsError::ZeroVariance {
            what: "Student's t-test",
        });
    }
    let statistic = (ma - mb) / se;
    Ok(TTest {
        statistic,
        df,
        p_value: t_two_sided(statistic, df),
    })
}

/// Welch's two-sample t-test (unequal variances, Welch-Satterthwaite degrees of freedom),
/// two-sided, as `scipy.stats.ttest_ind(a, b, equal_var=False)`.
///
/// # Errors
/// As [`student_t_test`].
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Result<TTest, StatsError> {
    let (ma, va) = mean_var("t-test sample a", a)?;
    let (mb, vb) = mean_var("t-test sample b", b)?;
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (sa, sb) = (va / na, vb / nb);
    let se2 = sa + sb;
    if se2 == 0.0 {
        return Err(StatsError::ZeroVariance {
            what: "Welch's t-test",
        });
    }
    let statistic = (ma - mb) / se2.sqrt();
    let df = se2 * se2 / (sa * sa / (na - 1.0) + sb * sb / (nb - 1.0));
    Ok(TTest {
        statistic,
        df,
        p_value: t_two_sided(statistic, df),
    })
}

/// Cohen's d (Cohen, 1988): `(mean(a) - mean(b)) / s_pooled` with
/// `s_pooled = sqrt(((n_a - 1) s_a^2 + (n_b - 1) s_b^2) / (n_a + n_b - 2))`.
///
/// # Errors
/// As [`student_t_test`].
pub fn cohens_d(a: &[f64], b: &[f64]) -> Result<f64, StatsError> {
    let (ma, va) = mean_var("Cohen's d sample a", a)?;
    let (mb, vb) = mean_var("Cohen's d sample b", b)?;
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let pooled = (((na - 1.0) * va + (nb - 1.0) * vb) / (na + nb - 2.0)).sqrt();
    if pooled == 0.0 {
        return Err(StatsError::ZeroVariance { what: "Cohen's d" });
    }
    Ok((ma - mb) / pooled)
}

/// Result of an F test (Brown-Forsythe).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FTest {
    /// F statistic.
    pub statistic: f64,
    /// Numerator degrees of freedom (groups - 1).
    pub df_between: f64,
    /// Denominator degrees of freedom (values - groups).
    pub df_within: f64,
    /// Upper-tail p-value.
    pub p_value: f64,
}

/// Brown-Forsythe test for equal variances: Levene's test on the absolute deviations from each
/// group's median, i.e. a one-way ANOVA of `z_ij = |x_ij - median_j|`; as
/// `scipy.stats.levene(*groups, center="median")`.
///
/// # Errors
/// [`StatsError::TooFewValues`] for fewer than 2 groups or a group with fewer than 2 values,
/// [`StatsError::NonFinite`], [`StatsError::ZeroVariance`] if every deviation equals its group
/// mean (F undefined).
pub fn brown_forsythe(groups: &[&[f64]]) -> Result<FTest, StatsError> {
    if groups.len() < 2 {
        return Err(StatsError::TooFewValues {
            what: "Brown-Forsythe groups",
            needed: 2,
            got: groups.len(),
        });
    }
    let mut z: Vec<Vec<f64>> = Vec::with_capacity(groups.len());
    for g in groups {
        check("Brown-Forsythe group", g, 2)?;
        let m = median(g)?;
        z.push(g.iter().map(|v| (v - m).abs()).collect());
    }
    let n: usize = z.iter().map(Vec::len).sum();
    let k = z.len();
    let grand = z.iter().flatten().sum::<f64>() / n as f64;
    let mut between = 0.0;
    let mut within = 0.0;
    for g in &z {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        between += g.len() as f64 * (m - grand) * (m - grand);
        within += g.iter().map(|v| (v - m) * (v - m)).sum::<f64>();
    }
    let (d1, d2) = ((k - 1) as f64, (n - k) as f64);
    if within == 0.0 {
        return Err(StatsError::ZeroVariance {
            what: "Brown-Forsythe test",
        });
    }
    let statistic = (between / d1) / (within / d2);
    // P(F >= f) = I_{d2 / (d2 + d1 f)}(d2 / 2, d1 / 2), computed without `1 - x` cancellation.
    let p_value = beta_reg(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * statistic));
    Ok(FTest {
        statistic,
        df_between: d1,
        df_within: d2,
        p_value,
    })
}

/// Pearson's linear correlation coefficient of paired samples.
///
/// # Errors
/// [`StatsError::LengthMismatch`], [`StatsError::TooFewValues`] for fewer than 2 pairs,
/// [`StatsError::NonFinite`], [`StatsError::ZeroVariance`] if either sample is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> Result<f64, StatsError> {
    if a.len() != b.len() {
        return Err(StatsError::LengthMismatch {
            left: a.len(),
            right: b.len(),
        });
    }
    let (ma, _) = mean_var("Pearson sample a", a)?;
    let (mb, _) = mean_var("Pearson sample b", b)?;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa == 0.0 || sbb == 0.0 {
        return Err(StatsError::ZeroVariance {
            what: "Pearson's correlation",
        });
    }
    Ok((sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0))
}

/// Counts of values in equal-width bins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Lower edge of the first bin.
    pub low: f64,
    /// Upper edge of the last bin.
    pub high: f64,
    /// Count per bin.
    pub counts: Vec<usize>,
    /// Values outside `[low, high]` (and NaN), not counted in any bin.
    pub outside: usize,
}

impl Histogram {
    /// Width of a bin.
    pub fn bin_width(&self) -> f64 {
        (self.high - self.low) / self.counts.len() as f64
    }

    /// Centre of bin `i`.
    pub fn bin_centre(&self, i: usize) -> f64 {
        self.low + (i as f64 + 0.5) * self.bin_width()
    }

    /// Total number of values given, inside and outside the range.
    pub fn total(&self) -> usize {
        self.counts.iter().sum::<usize>() + self.outside
    }
}

/// Histogram of `values` in `bins` equal bins on `[low, high]`. Bins are half-open
/// `[edge_i, edge_i+1)` except the last, which includes `high` (NumPy's convention).
///
/// # Errors
/// [`StatsError::InvalidBins`] for zero bins or an empty or non-finite range.
pub fn histogram(
    values: &[f64],
    low: f64,
    high: f64,
    bins: usize,
) -> Result<Histogram, StatsError> {
    if bins == 0 || !(low.is_finite() && high.is_finite() && low < high) {
        return Err(StatsError::InvalidBins { bins, low, high });
    }
    let mut counts = vec![0; bins];
    let mut outside = 0;
    let width = (high - low) / bins as f64;
    for &v in values {
        if v >= low && v <= high {
            let i = (((v - low) / width) as usize).min(bins - 1);
            counts[i] += 1;
        } else {
            outside += 1;
        }
    }
    Ok(Histogram {
        low,
        high,
        counts,
        outside,
    })
}

/// Counts of values in bins with given edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdgeHistogram {
    /// The bin edges, strictly increasing.
    pub edges: Vec<f64>,
    /// Count per bin.
    pub counts: Vec<usize>,
    /// Values outside `[edges[0], edges[last]]` (and NaN), not counted in any bin.
    pub outside: usize,
}

/// Histogram of `values` in the bins between consecutive `edges`: half-open `[e_i, e_i+1)`
/// except the last, which includes its upper edge (NumPy's and MATLAB's `histcounts`
/// convention, as [`histogram`]).
///
/// # Errors
/// [`StatsError::InvalidEdges`] for fewer than 2 edges or edges that are not finite and
/// strictly increasing.
pub fn histogram_edges(values: &[f64], edges: &[f64]) -> Result<EdgeHistogram, StatsError> {
    let valid = edges.len() >= 2
        && edges.iter().all(|e| e.is_finite())
        && edges.windows(2).all(|w| w[0] < w[1]);
    if !valid {
        return Err(StatsError::InvalidEdges(edges.to_vec()));
    }
    let bins = edges.len() - 1;
    let mut counts = vec![0; bins];
    let mut outside = 0;
    for &v in values {
        if v >= edges[0] && v <= edges[bins] {
            // The number of inner edges at or below `v` is its bin (the last bin is closed).
            let i = edges[1..bins].partition_point(|&e| e <= v);
            counts[i] += 1;
        } else {
            outside += 1;
        }
    }
    Ok(EdgeHistogram {
        edges: edges.to_vec(),
        counts,
        outside,
    })
}
