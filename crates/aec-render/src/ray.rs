//! Rays: an origin and a (not necessarily unit) direction.

use glam::DVec3;

/// A ray `origin + t * dir`, `t >= 0`.
///
/// The direction need not be normalised: rays made by [`crate::Camera`] have a camera-frame
/// direction with z component 1, so `t` is the depth along the optical axis and comparing `t`
/// between surfaces compares depths. The Euclidean distance is `t * dir.length()`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point (world, metres).
    pub origin: DVec3,
    /// Direction (world); any non-zero length.
    pub dir: DVec3,
}

impl Ray {
    /// A ray from `origin` along `dir`.
    pub fn new(origin: DVec3, dir: DVec3) -> Self {
        Self { origin, dir }
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + t * self.dir
    }
}
