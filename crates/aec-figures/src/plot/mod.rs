//! Plot primitives for the paper's figures, drawn into PNG files with `plotters`.
//!
//! A [`Figure`] is a grid of [`Panel`]s; each panel is one primitive: a line plot with optional
//! shaded bands ([`LinePlot`], Figures 3A and 5A), a histogram of several series
//! ([`HistogramPlot`], Figure 9), a scatter plot ([`ScatterPlot`], Figure 10), a heat map with a
//! colour bar and an optional diagonal ([`HeatMap`], Figure 6), a grid of atoms shown as their
//! four sub-fields side by side ([`AtomGrid`], Figure 3B) and a grid of gray images
//! ([`ImageGrid`], Figure 4), and medians with IQR boxes per category ([`CategoryPlot`],
//! Figures 5B and 8). [`save_png`] renders a figure.
//!
//! Text uses DejaVu Sans, embedded from the `dejavu` crate and registered with plotters'
//! `ab_glyph` renderer on first use: no system font is needed.
//!
//! ```no_run
//! use aec_figures::plot::{Figure, LinePlot, Panel, Series, save_png};
//!
//! let plot = LinePlot {
//!     title: "Reconstruction error".into(),
//!     x_label: "iteration".into(),
//!     y_label: "error".into(),
//!     series: vec![Series::new("coarse", vec![(0.0, 1.0), (1.0, 0.5), (2.0, 0.4)])],
//! };
//! save_png("/tmp/error.png".as_ref(), &Figure::single(Panel::Line(plot), 800, 600))?;
//! # Ok::<(), aec_figures::plot::PlotError>(())
//! ```

mod draw;
pub(crate) use draw::{font, register_font};

use std::path::Path;

use aec_whiten::BinocularLayout;
use serde::{Deserialize, Serialize};

/// Errors of the plot primitives.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The figure's size or grid is unusable.
    #[error("invalid figure: {0}")]
    InvalidFigure(String),
    /// A panel's data are inconsistent (lengths, ranges, non-finite values).
    #[error("invalid data in panel {panel:?}: {reason}")]
    InvalidData {
        /// Title of the panel.
        panel: String,
        /// What is wrong.
        reason: String,
    },
    /// The embedded font could not be registered.
    #[error("the embedded font could not be registered")]
    Font,
    /// Drawing failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// Encoding or writing the PNG failed.
    #[error("writing the PNG failed: {0}")]
    Write(#[source] image::ImageError),
    /// Encoding the GIF failed.
    #[error("encoding the GIF failed: {0}")]
    Gif(#[source] gif::EncodingError),
}

/// An RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// Colours given to series without one, in order (blue, red, green, orange, purple, brown,
/// pink, gray: distinguishable, and the paper's coarse = blue, fine = red come first).
pub const PALETTE: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(214, 39, 40),
    Rgb(44, 160, 44),
    Rgb(255, 127, 14),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
    Rgb(227, 119, 194),
    Rgb(127, 127, 127),
];

/// One line of a [`LinePlot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Legend entry (empty: no entry).
    pub label: String,
    /// Points `(x, y)`, drawn in order.
    pub points: Vec<(f64, f64)>,
    /// Optional shaded band `(x, low, high)`, e.g. the IQR around a median (Figure 5A).
    pub band: Option<Vec<(f64, f64, f64)>>,
    /// Colour (default: [`PALETTE`] by position).
    pub color: Option<Rgb>,
    /// Dashed line (e.g. the random-policy control of Figure 3A).
    pub dashed: bool,
}

impl Series {
    /// A solid line with the palette's colour and no band.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            band: None,
            color: None,
            dashed: false,
        }
    }
}

/// Line plot of several series (Figures 3A, 5A, 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinePlot {
    /// Panel title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// One distribution of a [`HistogramPlot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistogramSeries {
    /// Legend entry.
    pub label: String,
    /// Raw values; those outside the range are left out (and counted in the denominator of
    /// percentages).
    pub values: Vec<f64>,
    /// Colour (default: [`PALETTE`] by position).
    pub color: Option<Rgb>,
}

/// Histogram of several series drawn as translucent overlapping bars (Figure 9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistogramPlot {
    /// Panel title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Lower edge of the first bin.
    pub low: f64,
    /// Upper edge of the last bin.
    pub high: f64,
    /// Number of equal bins.
    pub bins: usize,
    /// Plot each bin as a percentage of its series' values instead of a count.
    pub percent: bool,
    /// The distributions.
    pub series: Vec<HistogramSeries>,
}

/// One point set of a [`ScatterPlot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScatterSeries {
    /// Legend entry.
    pub label: String,
    /// Points `(x, y)`; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Colour (default: [`PALETTE`] by position).
    pub color: Option<Rgb>,
}

/// Scatter plot (Figure 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScatterPlot {
    /// Panel title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Axis ranges `((x_low, x_high), (y_low, y_high))`; `None` fits the finite points.
    pub range: Option<((f64, f64), (f64, f64))>,
    /// Draw the line `y = x`.
    pub diagonal: bool,
    /// The point sets.
    pub series: Vec<ScatterSeries>,
}

/// Heat map of a `rows x columns` matrix over a rectangle of the plane, with a colour bar
/// (Figure 6: action probability over error x action).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeatMap {
    /// Panel title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Colour bar label.
    pub value_label: String,
    /// Number of rows (cells along y).
    pub rows: usize,
    /// Number of columns (cells along x).
    pub columns: usize,
    /// Row-major values; row 0 is the bottom row (lowest y), column 0 the left column. A
    /// non-finite value is drawn light gray (no data).
    pub values: Vec<f64>,
    /// x range covered by the columns (cell `c` spans `[x0 + c w, x0 + (c + 1) w)`).
    pub x_range: (f64, f64),
    /// y range covered by the rows.
    pub y_range: (f64, f64),
    /// Value range of the colour map; `None` uses the data's min and max.
    pub value_range: Option<(f64, f64)>,
    /// Draw the line `y = x` in data coordinates.
    pub diagonal: bool,
    /// Labels of the rows, bottom to top, written at the row centres instead of a numeric y
    /// axis (empty: numeric axis). For categorical rows such as the actions of Figure 6.
    pub row_labels: Vec<String>,
    /// A white polyline in data coordinates drawn over the cells (empty: none), e.g. the ideal
    /// policy of Figure 6 as a staircase through the ideal action of every column.
    pub overlay: Vec<(f64, f64)>,
}

/// One box of a [`CategoryPlot`]: a median and its interquartile range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CategoryBox {
    /// Label under the box.
    pub label: String,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Colour (default: [`PALETTE`] by position).
    pub color: Option<Rgb>,
}

/// Medians with IQR boxes of several categories side by side (Figures 5B and 8: final test
/// errors of several runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CategoryPlot {
    /// Panel title.
    pub title: String,
    /// y-axis label.
    pub y_label: String,
    /// The boxes, left to right.
    pub boxes: Vec<CategoryBox>,
}

/// Grid of atoms, each shown as its four sub-fields side by side
/// (`[left_t, right_t, left_t-1, right_t-1]`, 8 x 8 each in the paper), each sub-field scaled
/// symmetrically around 0 (0 is mid gray, the sub-field's largest magnitude is black or white)
/// (Figure 3B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AtomGrid {
    /// Panel title.
    pub title: String,
    /// The atoms, `layout.dim()` values each (256 in the paper).
    pub atoms: Vec<Vec<f32>>,
    /// The layout of the atoms' sub-fields.
    pub layout: BinocularLayout,
    /// Atoms per row of the grid.
    pub columns: usize,
}

/// How an [`ImageGrid`] maps values to gray.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GrayScale {
    /// Symmetric around 0: `-m` black, 0 mid gray, `+m` white with `m` the largest magnitude.
    Symmetric,
    /// The image's minimum black, its maximum white.
    MinMax,
}

/// A gray image with a caption.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrayImage {
    /// Caption under the image.
    pub caption: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major values, row 0 at the top.
    pub data: Vec<f32>,
}

/// Grid of gray images with captions, each scaled on its own (Figure 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageGrid {
    /// Panel title.
    pub title: String,
    /// The images.
    pub images: Vec<GrayImage>,
    /// Images per row.
    pub columns: usize,
    /// Gray mapping.
    pub scale: GrayScale,
}

/// One panel of a [`Figure`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Panel {
    /// A line plot.
    Line(LinePlot),
    /// A histogram.
    Histogram(HistogramPlot),
    /// A scatter plot.
    Scatter(ScatterPlot),
    /// A heat map.
    HeatMap(HeatMap),
    /// A grid of atoms.
    Atoms(AtomGrid),
    /// A grid of images.
    Images(ImageGrid),
    /// Medians with IQR boxes per category.
    Categories(CategoryPlot),
}

/// A PNG figure: `rows x columns` equal panels filled row by row, with an optional title.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Rows of the panel grid.
    pub rows: usize,
    /// Columns of the panel grid.
    pub columns: usize,
    /// Figure title above the panels (empty: none).
    pub title: String,
    /// At most `rows x columns` panels.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// A figure of one panel.
    pub fn single(panel: Panel, width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            rows: 1,
            columns: 1,
            title: String::new(),
            panels: vec![panel],
        }
    }
}

/// Renders `figure` into a PNG file at `path`.
///
/// # Errors
/// [`PlotError::InvalidFigure`] for a size below 64 x 64 px or above 16384 px a side, an empty
/// grid, or more panels than cells; [`PlotError::InvalidData`] for inconsistent panel data;
/// [`PlotError::Font`] and [`PlotError::Draw`] from the renderer, [`PlotError::Write`] from the
/// encoder and the file system.
pub fn save_png(path: &Path, figure: &Figure) -> Result<(), PlotError> {
    draw::save_png(path, figure)
}

/// Draws a figure into an RGB buffer (`width x height x 3` bytes, row-major), e.g. a frame of
/// an animation.
///
/// # Errors
/// As [`save_png`], without the writing.
pub fn render_rgb(figure: &Figure) -> Result<Vec<u8>, PlotError> {
    draw::render_rgb(figure)
}
