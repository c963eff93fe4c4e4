//! Median and quartiles of a sample: the summary of the test errors ([`crate::testing`],
//! Figure 5A), which checkpoints and `summary.json` hold.
//!
//! This is the one statistic the core needs; the rest (t-tests, Cohen's d, the Brown-Forsythe
//! test, quantiles, histograms) is in `aec-analysis`, whose `stats::quantile_sorted` uses the
//! same interpolation.

use serde::{Deserialize, Serialize};

/// Median and quartiles of a sample, the summary of Figure 5A.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quartiles {
    /// First quartile (0.25 quantile).
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile (0.75 quantile).
    pub q3: f64,
}

impl Quartiles {
    /// Interquartile range `q3 - q1`.
    pub fn iqr(&self) -> f64 {
        self.q3 - self.q1
    }
}

/// Why a sample has no quartiles.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QuartilesError {
    /// The sample is empty.
    #[error("quartiles needs at least 1 values, got 0")]
    Empty,
    /// A value is NaN or infinite.
    #[error("value at index {index} is not finite")]
    NonFinite {
        /// Index of the first non-finite value.
        index: usize,
    },
}

/// Median and quartiles by linear interpolation between order statistics: the `q` quantile of
/// the sorted sample `x` is at position `h = q (n - 1)`,
/// `x[floor h] + (h - floor h) (x[floor h + 1] - x[floor h])` (Hyndman-Fan type 7, NumPy's
/// default `method="linear"`).
///
/// # Errors
/// [`QuartilesError::Empty`] for an empty sample, [`QuartilesError::NonFinite`].
pub fn quartiles(x: &[f64]) -> Result<Quartiles, QuartilesError> {
    if x.is_empty() {
        return Err(QuartilesError::Empty);
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(QuartilesError::NonFinite { index });
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    Ok(Quartiles {
        q1: quantile_sorted(&s, 0.25),
        median: quantile_sorted(&s, 0.5),
        q3: quantile_sorted(&s, 0.75),
    })
}

/// Quantile `q` in `[0, 1]` of a sorted, non-empty sample (see [`quartiles`]).
fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let h = q * (sorted.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_match_numpy_linear() {
        // [float(np.quantile(q, p)) for p in (0.25, 0.5, 0.75)] -> [1.75, 3.5, 5.25]
        // (NumPy 2.4.6).
        let q = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        let Quartiles { q1, median, q3 } = quartiles(&q).unwrap();
        assert_eq!((q1, median, q3), (1.75, 3.5, 5.25));
        assert_eq!(quartiles(&q).unwrap().iqr(), 3.5);
        let one = quartiles(&[7.0]).unwrap();
        assert_eq!((one.q1, one.median, one.q3), (7.0, 7.0, 7.0));
    }

    #[test]
    fn empty_and_non_finite_samples_are_errors_with_the_old_messages() {
        assert_eq!(quartiles(&[]), Err(QuartilesError::Empty));
        assert_eq!(
            quartiles(&[]).unwrap_err().to_string(),
            "quartiles needs at least 1 values, got 0"
        );
        let err = quartiles(&[1.0, f64::NAN]).unwrap_err();
        assert_eq!(err, QuartilesError::NonFinite { index: 1 });
        assert_eq!(err.to_string(), "value at index 1 is not finite");
    }

    #[test]
    fn the_serde_layout_is_that_of_the_checkpoints() {
        // Three f64 fields in this order: bincode writes them as 24 bytes, JSON by name.
        let q = Quartiles {
            q1: 1.0,
            median: 2.0,
            q3: 3.0,
        };
        let bytes = bincode::serde::encode_to_vec(q, bincode::config::standard()).unwrap();
        let want: Vec<u8> = [1.0f64, 2.0, 3.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(bytes, want);
        assert_eq!(
            serde_json::to_string(&q).unwrap(),
            r#"{"q1":1.0,"median":2.0,"q3":3.0}"#
        );
    }
}
