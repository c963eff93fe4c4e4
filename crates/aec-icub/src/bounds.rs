//! Closed intervals `[min, max]` used for joint ranges, stimulus ranges and random draws.

use serde::{Deserialize, Serialize};

use crate::error::IcubParamsError;

/// A closed interval `[min, max]` of `f64` (in the unit of the parameter that holds it).
///
/// `min == max` is allowed (a degenerate range, e.g. a velocity that is always 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Lower bound (inclusive).
    pub min: f64,
    /// Upper bound (inclusive).
    pub max: f64,
}

impl Bounds {
    /// The interval `[min, max]` (unchecked; see [`Bounds::check`]).
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// The symmetric interval `[-half_width, half_width]`.
    pub const fn symmetric(half_width: f64) -> Self {
        Self {
            min: -half_width,
            max: half_width,
        }
    }

    /// Whether `min <= x <= max`. NaN is never contained.
    pub fn contains(&self, x: f64) -> bool {
        x >= self.min && x <= self.max
    }

    /// `max - min`.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    /// Checks that both bounds are finite and `min <= max`; `name` is the parameter name used in
    /// the error.
    pub fn check(&self, name: &'static str) -> Result<(), IcubParamsError> {
        for value in [self.min, self.max] {
            if !value.is_finite() {
                return Err(IcubParamsError::NotFinite { name, value });
            }
        }
        if self.min > self.max {
            return Err(IcubParamsError::EmptyRange {
                name,
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    /// Moves `position` by `velocity * dt` and reflects it at the bounds, reversing the velocity
    /// at each reflection ("reversing at a bound", section 2.2). Returns the new position and
    /// velocity. A degenerate interval pins the position to `min` and keeps the velocity's
    /// magnitude with its sign unchanged.
    pub(crate) fn reflect_move(&self, position: f64, velocity: f64, dt: f64) -> (f64, f64) {
        let width = self.width();
        if width <= 0.0 {
            return (self.min, velocity);
        }
        let p = position + velocity * dt;
        if !p.is_finite() {
            return (p, velocity);
        }
        // Unfold the reflections: the motion inside [min, max] with reflecting walls is the
        // free motion folded with period 2 * width; every crossed wall reverses the velocity.
        let offset = p - self.min;
        let crossings = offset.div_euclid(width);
        let folded = offset.rem_euclid(2.0 * width);
        let p = if folded <= width {
            self.min + folded
        } else {
            self.min + 2.0 * width - folded
        };
        let v = if crossings.rem_euclid(2.0) == 0.0 {
            velocity
        } else {
            -velocity
        };
        (p, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_reverses_at_both_bounds() {
        let b = Bounds::new(1.0, 2.5);
        let (p, v) = b.reflect_move(2.4, 0.375, 0.4);
        assert!((p - 2.45).abs() < 1e-12);
        assert_eq!(v, -0.375);
        let (p, v) = b.reflect_move(1.05, -1.0, 0.1);
        assert!((p - 1.05).abs() < 1e-12);
        assert_eq!(v, 1.0);
        let (p, v) = b.reflect_move(1.5, 0.2, 0.1);
        assert!((p - 1.52).abs() < 1e-12);
        assert_eq!(v, 0.2);
    }

    #[test]
    fn check_rejects_empty_and_nan() {
        assert!(Bounds::new(2.0, 1.0).check("r").is_err());
        assert!(Bounds::new(f64::NAN, 1.0).check("r").is_err());
        assert!(Bounds::new(1.0, 1.0).check("r").is_ok());
    }
}
