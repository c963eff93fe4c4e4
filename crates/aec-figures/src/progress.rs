//! What the figures report while they work (a stage starts, Gabor fits progress), for a
//! caller's progress bar.

/// What [`draw_run_figures`](crate::draw_run_figures) reports while it works.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FigureProgress {
    /// A stage starts.
    Stage(&'static str),
    /// Gabor fits: `done` of `total` atoms.
    Fitting {
        /// Atoms fitted.
        done: usize,
        /// Atoms to fit.
        total: usize,
    },
}
