//! Test support: which levels a test runs, and a visible note of the ones it cannot.

use crate::Level;

impl Level {
    /// Whether `test` can run this level here. If not, says so on stderr (visible with
    /// `cargo test -- --nocapture`), so that a skipped level is never taken for a tested one;
    /// if the environment variable `AEC_REQUIRE_SIMD` (comma-separated level names, e.g.
    /// `avx2,avx512`) names the level, panics instead (for a machine that must run it).
    pub fn runs_in_test(self, test: &str) -> bool {
        if self.runs_here() {
            return true;
        }
        let why = if cfg!(target_arch = "x86_64") {
            format!("this CPU lacks {}", self.needs())
        } else {
            "not compiled for this target".to_string()
        };
        let message =
            format!("{test}: SKIPPED the {self} kernels: {why}, so they are NOT tested here");
        assert!(
            !required(self),
            "{message} (AEC_REQUIRE_SIMD requires them)"
        );
        eprintln!("{message}");
        false
    }
}

/// The levels of [`Level::ALL`] that `test` can run here, narrowest first (portable always),
/// after [`Level::runs_in_test`] reported the others.
pub fn levels_in_test(test: &str) -> Vec<Level> {
    Level::ALL
        .into_iter()
        .filter(|l| l.runs_in_test(test))
        .collect()
}

/// Whether `AEC_REQUIRE_SIMD` names `level`.
fn required(level: Level) -> bool {
    std::env::var("AEC_REQUIRE_SIMD").is_ok_and(|v| {
        v.split(',')
            .any(|s| s.trim().eq_ignore_ascii_case(level.name()))
    })
}
