//! A region of interest: the rectangle of a camera's pixel grid that a scene renders into a
//! caller buffer ([`Scene::render_roi`](crate::Scene::render_roi)).

use serde::{Deserialize, Serialize};

use crate::camera::Camera;

/// A rectangle of the pixel grid: columns `x0 .. x0 + width`, rows `y0 .. y0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row (row 0 is the top of the frame).
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl Roi {
    /// The region `x0 .. x0 + width`, `y0 .. y0 + height`.
    pub fn new(x0: usize, y0: usize, width: usize, height: usize) -> Self {
        Self {
            x0,
            y0,
            width,
            height,
        }
    }

    /// The whole frame of `camera`.
    pub fn full(camera: &Camera) -> Self {
        Self::new(0, 0, camera.width(), camera.height())
    }

    /// A `width` x `height` region centred on the frame centre (`x0 = (W - width) / 2`, exact
    /// when the parities match, as for the 160 x 160 ROI of a 320 x 240 frame: `x0 = 80`,
    /// `y0 = 40`). Saturates at 0 for regions larger than the frame (then it does not fit and
    /// rendering reports it).
    pub fn centred(camera: &Camera, width: usize, height: usize) -> Self {
        Self::new(
            camera.width().saturating_sub(width) / 2,
            camera.height().saturating_sub(height) / 2,
            width,
            height,
        )
    }

    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// `true` for an empty region.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
