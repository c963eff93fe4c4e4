//! A member's work in training iterations, for the study's progress bar.

use aec::experiment::study::Member;
use aec::experiment::testing::trial_count;
use aec::experiment::training::test_iterations;

/// A member's work in training iterations (the ETA times training and test points apart,
/// [`crate::cli::pace`]): a greedy test iteration on all cores costs about a third of a
/// training iteration on one (docs/PERFORMANCE.md: 3.3 ms per training iteration, 2.3 ms per
/// test iteration and thread).
#[derive(Debug, Clone, Copy)]
pub struct Cost {
    iterations: u64,
    points: u64,
    per_point: u64,
}

impl Cost {
    /// The cost of a member.
    pub fn of(m: &Member) -> Self {
        let trials = trial_count(&m.config, m.config.config().textures.test);
        let per_point = (trials as u64 * m.config.config().testing.iterations) / 3;
        if m.trains() {
            Self {
                iterations: m.config.config().training.iterations,
                points: test_iterations(&m.config.config().training).len() as u64,
                per_point,
            }
        } else {
            Self {
                iterations: 0,
                points: 1,
                per_point,
            }
        }
    }

    /// The whole member's work.
    pub fn total(&self) -> u64 {
        self.iterations + self.points * self.per_point
    }

    /// Test points at or before `iteration` (those a member resumed there has done).
    pub fn points_before(&self, iteration: u64) -> u64 {
        if self.iterations == 0 || iteration == 0 {
            return 0;
        }
        (1 + (self.points - 1) * iteration / self.iterations).min(self.points)
    }

    /// The work done at `iteration` with `tests` test points done.
    pub fn done(&self, iteration: u64, tests: u64) -> u64 {
        (iteration.min(self.iterations) + tests.min(self.points) * self.per_point).min(self.total())
    }

    /// The training iterations and test points left to a member at `iteration` with `tests`
    /// test points done.
    pub fn left(&self, iteration: u64, tests: u64) -> (u64, u64) {
        (
            self.iterations.saturating_sub(iteration),
            self.points.saturating_sub(tests),
        )
    }
}
