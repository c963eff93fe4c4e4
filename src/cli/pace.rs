//! How long is left, for `aec train` / `aec resume` and for `aec study run`: training and
//! testing are timed apart, because a test point takes as long as thousands of training
//! iterations and a rate over both misleads (it said 53 minutes to go just before a paper run's
//! test point at 5 x 10^4, 1 h 38 min just after). The time left is the training iterations
//! left at the training rate plus the test points left at the mean duration of those timed.

use std::fmt;
use std::time::{Duration, Instant};

/// `3725.0` s as `1h 02m 05s`.
pub fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, min, sec) => format!("{min}m {sec:02}s"),
        (h, min, sec) => format!("{h}h {min:02}m {sec:02}s"),
    }
}

/// The time one process (a run, or a study member) spent training and testing, and the work it
/// did in each.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Spent {
    /// Seconds spent training (everything but the test points).
    pub training: f64,
    /// Training iterations done in them.
    pub iterations: u64,
    /// Seconds spent in finished test points.
    pub testing: f64,
    /// Test points finished.
    pub tests: u64,
}

impl Spent {
    /// The time and work of both.
    pub fn add(self, other: Self) -> Self {
        Self {
            training: self.training + other.training,
            iterations: self.iterations + other.iterations,
            testing: self.testing + other.testing,
            tests: self.tests + other.tests,
        }
    }

    /// Training iterations per second, once some were timed.
    pub fn rate(&self) -> Option<f64> {
        (self.iterations > 0 && self.training > 0.0).then(|| self.iterations as f64 / self.training)
    }

    /// The time `iterations` training iterations and `tests` test points take at these rates.
    pub fn left(&self, iterations: u64, tests: u64) -> Left {
        let training = match (iterations, self.rate()) {
            (0, _) => 0.0,
            (n, Some(rate)) => n as f64 / rate,
            (_, None) => return Left::Unknown,
        };
        if self.tests == 0 {
            return Left::Seconds {
                seconds: training,
                untimed_tests: tests,
            };
        }
        let per_test = self.testing / self.tests as f64;
        Left::Seconds {
            seconds: training + per_test * tests as f64,
            untimed_tests: 0,
        }
    }
}

/// The time left for some work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Left {
    /// Not known yet: no training iteration was timed.
    Unknown,
    /// `seconds`, plus `untimed_tests` test points that no timed test point gives a duration.
    Seconds {
        /// The time known.
        seconds: f64,
        /// Test points left beyond it.
        untimed_tests: u64,
    },
}

impl Left {
    /// The time left when `workers` processes share the work.
    pub fn shared_by(self, workers: usize) -> Self {
        match self {
            Self::Unknown => Self::Unknown,
            Self::Seconds {
                seconds,
                untimed_tests,
            } => Self::Seconds {
                seconds: seconds / workers.max(1) as f64,
                untimed_tests,
            },
        }
    }
}

impl fmt::Display for Left {
    /// `?`, `6m 35s` or `6m 35s + 2 test points`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Unknown => f.write_str("?"),
            Self::Seconds {
                seconds,
                untimed_tests: 0,
            } => f.write_str(&format_duration(seconds)),
            Self::Seconds {
                seconds,
                untimed_tests,
            } => write!(
                f,
                "{} + {untimed_tests} test points",
                format_duration(seconds)
            ),
        }
    }
}

/// The timeline of one process: when it started, at which iteration, and when its test points
/// began and ended. The caller passes the time, so a timeline can be replayed.
#[derive(Debug, Clone)]
pub(crate) struct Pace {
    first: u64,
    started: Instant,
    testing: Duration,
    tested: u64,
    test_started: Option<Instant>,
}

impl Pace {
    /// A process that starts at iteration `first` at `now`.
    pub fn new(first: u64, now: Instant) -> Self {
        Self {
            first,
            started: now,
            testing: Duration::ZERO,
            tested: 0,
            test_started: None,
        }
    }

    /// A test point begins at `now`.
    pub fn test_started(&mut self, now: Instant) {
        self.test_started = Some(now);
    }

    /// The test point under way ends at `now`; its duration (zero, and not counted, when none
    /// was under way).
    pub fn test_done(&mut self, now: Instant) -> Duration {
        let Some(start) = self.test_started.take() else {
            return Duration::ZERO;
        };
        let took = now.saturating_duration_since(start);
        self.testing += took;
        self.tested += 1;
        took
    }

    /// What the process spent up to `now`, having reached `iteration`: a test point under way
    /// counts as neither training nor testing until it ends.
    pub fn spent(&self, iteration: u64, now: Instant) -> Spent {
        let under_way = self
            .test_started
            .map_or(Duration::ZERO, |t| now.saturating_duration_since(t));
        let training = now
            .saturating_duration_since(self.started)
            .saturating_sub(self.testing)
            .saturating_sub(under_way);
        Spent {
            training: training.as_secs_f64(),
            iterations: iteration.saturating_sub(self.first),
            testing: self.testing.as_secs_f64(),
            tests: self.tested,
        }
    }
}

/// The pace of `aec train` / `aec resume`: its timeline and where it stops.
pub(crate) struct RunPace {
    pace: Pace,
    end: u64,
    points: Vec<u64>,
}

impl RunPace {
    /// A process that starts at iteration `first` now and stops at `end`, with test points at
    /// `points`.
    pub fn new(first: u64, end: u64, points: Vec<u64>) -> Self {
        Self {
            pace: Pace::new(first, Instant::now()),
            end,
            points,
        }
    }

    /// A test point begins.
    pub fn test_started(&mut self) {
        self.pace.test_started(Instant::now());
    }

    /// The test point under way ends; its duration.
    pub fn test_done(&mut self) -> Duration {
        self.pace.test_done(Instant::now())
    }

    /// `"250 it/s, eta 6m 35s"`: the training rate and the time left.
    pub fn describe(&self, iteration: u64) -> String {
        self.describe_at(iteration, Instant::now())
    }

    fn describe_at(&self, iteration: u64, now: Instant) -> String {
        let spent = self.pace.spent(iteration, now);
        let Some(rate) = spent.rate() else {
            return "eta ?".to_owned();
        };
        let tests = self
            .points
            .iter()
            .filter(|&&p| p > iteration && p <= self.end)
            .count() as u64;
        let left = spent.left(self.end.saturating_sub(iteration), tests);
        format!("{rate:.0} it/s, eta {left}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_test_points_left_count_at_the_test_rate_not_the_training_rate() {
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        // 100 iterations in 10 s, then a test point of 50 s; 900 iterations and 3 test points
        // left: 90 s of training and 150 s of testing (one rate over the 60 s would say 540 s
        // for the training alone).
        let mut run = RunPace {
            pace: Pace::new(0, t0),
            end: 1000,
            points: vec![0, 250, 500, 750, 1000],
        };
        assert_eq!(
            run.describe_at(100, at(10)),
            "10 it/s, eta 1m 30s + 4 test points"
        );
        run.pace.test_started(at(10));
        // While the test point runs, the training rate stays.
        assert_eq!(run.pace.spent(100, at(40)).rate(), Some(10.0));
        assert_eq!(run.pace.test_done(at(60)), Duration::from_secs(50));
        let spent = run.pace.spent(100, at(60));
        assert_eq!(
            spent.left(900, 3),
            Left::Seconds {
                seconds: 240.0,
                untimed_tests: 0
            }
        );
        assert_eq!(run.describe_at(250, at(75)), "10 it/s, eta 3m 45s");
        assert_eq!(Pace::new(0, t0).spent(0, at(5)).left(10, 0), Left::Unknown);
    }

    #[test]
    fn processes_sharing_the_work_add_their_time_and_divide_the_time_left() {
        let a = Spent {
            training: 10.0,
            iterations: 100,
            testing: 20.0,
            tests: 1,
        };
        let b = Spent {
            training: 30.0,
            iterations: 300,
            testing: 60.0,
            tests: 3,
        };
        let both = a.add(b);
        assert_eq!(both.rate(), Some(10.0));
        assert_eq!(
            both.left(400, 2).shared_by(2),
            Left::Seconds {
                seconds: 40.0,
                untimed_tests: 0
            }
        );
        assert_eq!(both.left(0, 1).to_string(), "20s");
    }
}
