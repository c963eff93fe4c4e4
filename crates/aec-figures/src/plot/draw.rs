//! Rendering of the plot primitives with plotters' bitmap backend.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{
    AtomGrid, CategoryPlot, Figure, GrayScale, HeatMap, HistogramPlot, ImageGrid, LinePlot,
    PALETTE, Panel, PlotError, Rgb, ScatterPlot,
};
use aec_analysis::stats::histogram;
use aec_whiten::SubField;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Family name plotters uses for its default text; the embedded font is registered under it.
const FONT: &str = "sans-serif";

pub(crate) fn register_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

pub(crate) fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font())
}

fn color(c: Option<Rgb>, i: usize) -> RGBColor {
    let Rgb(r, g, b) = c.unwrap_or(PALETTE[i % PALETTE.len()]);
    RGBColor(r, g, b)
}

fn invalid(panel: &str, reason: impl Into<String>) -> PlotError {
    PlotError::InvalidData {
        panel: panel.to_string(),
        reason: reason.into(),
    }
}

/// A tick value, with the rounding residue of a tick at zero (`-1.1e-16` on an axis from -0.6
/// to 0.4) set to zero.
fn on_axis(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if v.abs() <= 1e-9 * (hi - lo).abs() {
        0.0
    } else {
        v
    }
}

/// Tick label: short decimals, scientific notation for very large or small magnitudes.
fn tick(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        s.replace("e0", "").replace(".0e", "e")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    }
}

/// Finite range of `values` padded by 5 % (a degenerate range is widened to a unit interval).
fn padded_range(values: impl Iterator<Item = f64>, what: &str) -> Result<(f64, f64), PlotError> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if lo > hi {
        return Err(invalid(what, "no finite values"));
    }
    if lo == hi {
        let w = if lo == 0.0 { 0.5 } else { 0.1 * lo.abs() };
        return Ok((lo - w, hi + w));
    }
    let pad = 0.05 * (hi - lo);
    Ok((lo - pad, hi + pad))
}

/// Font size for a panel of this pixel size.
fn font_size(area: &Area) -> f64 {
    let (w, h) = area.dim_in_pixel();
    (f64::from(w.min(h)) / 26.0).clamp(11.0, 22.0)
}

/// Draws `figure` and writes it to `path` as a PNG.
pub(super) fn save_png(path: &Path, figure: &Figure) -> Result<(), PlotError> {
    let pixels = render_rgb(figure)?;
    image::save_buffer_with_format(
        path,
        &pixels,
        figure.width,
        figure.height,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(PlotError::Write)
}

/// Draws `figure` into an RGB buffer (`width x height x 3`, row-major).
pub(super) fn render_rgb(figure: &Figure) -> Result<Vec<u8>, PlotError> {
    let sides = 64..=16384;
    if !sides.contains(&figure.width) || !sides.contains(&figure.height) {
        return Err(PlotError::InvalidFigure(format!(
            "size {} x {} px outside 64..=16384 a side",
            figure.width, figure.height
        )));
    }
    if figure.rows == 0 || figure.columns == 0 {
        return Err(PlotError::InvalidFigure(
            "the panel grid has no cell".into(),
        ));
    }
    if figure.panels.len() > figure.rows * figure.columns {
        return Err(PlotError::InvalidFigure(format!(
            "{} panels for {} x {} cells",
            figure.panels.len(),
            figure.rows,
            figure.columns
        )));
    }
    register_font()?;
    let mut pixels = vec![0u8; figure.width as usize * figure.height as usize * 3];
    let root =
        BitMapBackend::with_buffer(&mut pixels, (figure.width, figure.height)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let body = if figure.title.is_empty() {
        root.clone()
    } else {
        let fs = (f64::from(figure.width.min(figure.height)) / 30.0).clamp(14.0, 30.0);
        root.titled(&figure.title, font(fs)).map_err(draw_err)?
    };
    let cells = body.split_evenly((figure.rows, figure.columns));
    for (panel, area) in figure.panels.iter().zip(&cells) {
        match panel {
            Panel::Line(p) => line(area, p)?,
            Panel::Histogram(p) => hist(area, p)?,
            Panel::Scatter(p) => scatter(area, p)?,
            Panel::HeatMap(p) => heat_map(area, p)?,
            Panel::Atoms(p) => atoms(area, p)?,
            Panel::Images(p) => images(area, p)?,
            Panel::Categories(p) => categories(area, p)?,
        }
    }
    root.present().map_err(draw_err)?;
    drop(cells);
    drop(body);
    drop(root);
    Ok(pixels)
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Chart with title, axis labels and a light mesh.
fn chart<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: (f64, f64),
    y: (f64, f64),
    fs: f64,
) -> Result<Chart<'a, 'b>, PlotError> {
    chart_with_labels(area, title, x_label, y_label, x, y, fs, (6, 6))
}

/// [`chart`] with the number of x and y tick labels (0: none, for categorical axes whose
/// labels the caller writes).
#[allow(clippy::too_many_arguments)]
fn chart_with_labels<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: (f64, f64),
    y: (f64, f64),
    fs: f64,
    labels: (usize, usize),
) -> Result<Chart<'a, 'b>, PlotError> {
    chart_with_x_area(area, title, x_label, y_label, x, y, fs, labels, fs * 2.8)
}

/// [`chart_with_labels`] with `x_area` pixels below the x axis for its labels.
#[allow(clippy::too_many_arguments)]
fn chart_with_x_area<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: (f64, f64),
    y: (f64, f64),
    fs: f64,
    (x_labels, y_labels): (usize, usize),
    x_area: f64,
) -> Result<Chart<'a, 'b>, PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, font(fs * 1.15))
        .margin(fs * 0.8)
        .x_label_area_size(x_area)
        .y_label_area_size(fs * 4.2)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(font(fs * 0.9))
        .axis_desc_style(font(fs))
        .x_labels(x_labels)
        .y_labels(y_labels)
        .x_label_formatter(&|v| tick(&on_axis(*v, x)))
        .y_label_formatter(&|v| tick(&on_axis(*v, y)))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(draw_err)?;
    Ok(chart)
}

fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, fs: f64) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .label_font(font(fs * 0.9))
        .legend_area_size(fs * 2.4)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(120, 120, 120))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(draw_err)
}

fn line(area: &Area, p: &LinePlot) -> Result<(), PlotError> {
    if p.series.is_empty() {
        return Err(invalid(&p.title, "no series"));
    }
    for s in &p.series {
        if s.points
            .iter()
            .any(|(x, y)| !x.is_finite() || !y.is_finite())
        {
            return Err(invalid(
                &p.title,
                format!("series {:?} has non-finite points", s.label),
            ));
        }
    }
    let xs = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0));
    let ys = p.series.iter().flat_map(|s| {
        s.points.iter().map(|q| q.1).chain(
            s.band
                .iter()
                .flat_map(|b| b.iter().flat_map(|&(_, lo, hi)| [lo, hi])),
        )
    });
    let fs = font_size(area);
    let x = padded_range(xs, &p.title)?;
    let y = padded_range(ys, &p.title)?;
    let mut ch = chart(area, &p.title, &p.x_label, &p.y_label, x, y, fs)?;
    let width = (fs / 6.0).round().max(2.0) as u32;
    // Bands first, so that every line stays visible on top of them.
    for (i, s) in p.series.iter().enumerate() {
        if let Some(band) = &s.band {
            let c = color(s.color, i);
            let mut outline: Vec<(f64, f64)> = band.iter().map(|&(x, _, hi)| (x, hi)).collect();
            outline.extend(band.iter().rev().map(|&(x, lo, _)| (x, lo)));
            ch.draw_series(std::iter::once(Polygon::new(outline, c.mix(0.22).filled())))
                .map_err(draw_err)?;
        }
    }
    let mut labelled = false;
    for (i, s) in p.series.iter().enumerate() {
        let style = color(s.color, i).stroke_width(width);
        let entry = if s.dashed {
            let dash = (fs * 0.7) as u32;
            ch.draw_series(DashedLineSeries::new(
                s.points.iter().copied(),
                dash,
                dash / 2,
                style,
            ))
            .map_err(draw_err)?
        } else {
            ch.draw_series(LineSeries::new(s.points.iter().copied(), style))
                .map_err(draw_err)?
        };
        if !s.label.is_empty() {
            labelled = true;
            let len = (fs * 1.8) as i32;
            // A dashed series gets a dashed legend entry: two strokes with a gap.
            let (first_end, second_start) = if s.dashed {
                (len * 2 / 5, len * 3 / 5)
            } else {
                (len / 2, len / 2)
            };
            entry.label(s.label.as_str()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (first_end, 0)], style)
                    + PathElement::new(vec![(second_start, 0), (len, 0)], style)
            });
        }
    }
    if labelled {
        legend(&mut ch, fs)
    } else {
        Ok(())
    }
}

fn hist(area: &Area, p: &HistogramPlot) -> Result<(), PlotError> {
    if p.series.is_empty() {
        return Err(invalid(&p.title, "no series"));
    }
    let mut heights = Vec::with_capacity(p.series.len());
    for s in &p.series {
        let h = histogram(&s.values, p.low, p.high, p.bins)
            .map_err(|e| invalid(&p.title, e.to_string()))?;
        let total = h.total().max(1) as f64;
        let scale = if p.percent { 100.0 / total } else { 1.0 };
        heights.push(
            h.counts
                .iter()
                .map(|&c| c as f64 * scale)
                .collect::<Vec<f64>>(),
        );
    }
    let top = heights.iter().flatten().fold(0.0f64, |m, &v| m.max(v));
    let top = if top > 0.0 { top * 1.12 } else { 1.0 };
    let fs = font_size(area);
    let mut ch = chart(
        area,
        &p.title,
        &p.x_label,
        &p.y_label,
        (p.low, p.high),
        (0.0, top),
        fs,
    )?;
    let w = (p.high - p.low) / p.bins as f64;
    for (i, (s, hs)) in p.series.iter().zip(&heights).enumerate() {
        let c = color(s.color, i);
        let bars = hs
            .iter()
            .enumerate()
            .filter(|(_, h)| **h > 0.0)
            .flat_map(|(b, &h)| {
                let x0 = p.low + b as f64 * w;
                [
                    Rectangle::new([(x0, 0.0), (x0 + w, h)], c.mix(0.4).filled()),
                    Rectangle::new([(x0, 0.0), (x0 + w, h)], c.stroke_width(1)),
                ]
            });
        let entry = ch.draw_series(bars).map_err(draw_err)?;
        let side = (fs * 0.8) as i32;
        entry.label(s.label.as_str()).legend(move |(x, y)| {
            Rectangle::new(
                [(x, y - side / 2), (x + side, y + side / 2)],
                c.mix(0.6).filled(),
            )
        });
    }
    legend(&mut ch, fs)
}

fn scatter(area: &Area, p: &ScatterPlot) -> Result<(), PlotError> {
    if p.series.is_empty() {
        return Err(invalid(&p.title, "no series"));
    }
    let finite = |q: &&(f64, f64)| q.0.is_finite() && q.1.is_finite();
    let (x, y) = match p.range {
        Some((x, y)) => {
            if !(x.0 < x.1 && y.0 < y.1 && [x.0, x.1, y.0, y.1].iter().all(|v| v.is_finite())) {
                return Err(invalid(&p.title, "empty or non-finite axis range"));
            }
            (x, y)
        }
        None => (
            padded_range(
                p.series
                    .iter()
                    .flat_map(|s| s.points.iter().filter(finite).map(|q| q.0)),
                &p.title,
            )?,
            padded_range(
                p.series
                    .iter()
                    .flat_map(|s| s.points.iter().filter(finite).map(|q| q.1)),
                &p.title,
            )?,
        ),
    };
    let fs = font_size(area);
    let mut ch = chart(area, &p.title, &p.x_label, &p.y_label, x, y, fs)?;
    if p.diagonal {
        let (lo, hi) = (x.0.max(y.0), x.1.min(y.1));
        if lo < hi {
            let style = RGBColor(90, 90, 90).stroke_width(1);
            ch.draw_series(DashedLineSeries::new(
                [(lo, hi), (hi, hi)].map(|q| (q.0, q.0)),
                8,
                5,
                style,
            ))
            .map_err(draw_err)?;
        }
    }
    let radius = (fs / 5.0).round().max(2.0) as i32;
    for (i, s) in p.series.iter().enumerate() {
        let c = color(s.color, i);
        let inside = |q: &&(f64, f64)| q.0 >= x.0 && q.0 <= x.1 && q.1 >= y.0 && q.1 <= y.1;
        let dots = s
            .points
            .iter()
            .filter(finite)
            .filter(inside)
            .map(|&q| Circle::new(q, radius, c.mix(0.55).filled()));
        let entry = ch.draw_series(dots).map_err(draw_err)?;
        if !s.label.is_empty() {
            entry
                .label(s.label.as_str())
                .legend(move |q| Circle::new(q, radius + 1, c.filled()));
        }
    }
    if p.series.iter().any(|s| !s.label.is_empty()) {
        legend(&mut ch, fs)
    } else {
        Ok(())
    }
}

/// Viridis colour map at `t` in `[0, 1]` (piecewise linear through 11 samples of the original).
fn viridis(t: f64) -> RGBColor {
    const V: [(f64, f64, f64); 11] = [
        (0.267, 0.005, 0.329),
        (0.283, 0.141, 0.458),
        (0.254, 0.265, 0.530),
        (0.207, 0.372, 0.553),
        (0.164, 0.471, 0.558),
        (0.128, 0.567, 0.551),
        (0.135, 0.659, 0.518),
        (0.267, 0.749, 0.441),
        (0.478, 0.821, 0.319),
        (0.741, 0.873, 0.150),
        (0.993, 0.906, 0.144),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = t * (V.len() - 1) as f64;
    let i = (f.floor() as usize).min(V.len() - 2);
    let u = f - i as f64;
    let mix = |a: f64, b: f64| ((a + u * (b - a)) * 255.0).round() as u8;
    RGBColor(
        mix(V[i].0, V[i + 1].0),
        mix(V[i].1, V[i + 1].1),
        mix(V[i].2, V[i + 1].2),
    )
}

/// Colour of heat-map cells without a finite value.
const NO_DATA: RGBColor = RGBColor(225, 225, 225);

fn heat_map(area: &Area, p: &HeatMap) -> Result<(), PlotError> {
    if p.rows == 0 || p.columns == 0 || p.values.len() != p.rows * p.columns {
        return Err(invalid(
            &p.title,
            format!(
                "{} values for {} x {} cells",
                p.values.len(),
                p.rows,
                p.columns
            ),
        ));
    }
    let ok = |r: (f64, f64)| r.0.is_finite() && r.1.is_finite() && r.0 < r.1;
    if !ok(p.x_range) || !ok(p.y_range) {
        return Err(invalid(&p.title, "empty or non-finite x or y range"));
    }
    let (v0, v1) = match p.value_range {
        Some(r) if ok(r) => r,
        Some(_) => return Err(invalid(&p.title, "empty or non-finite value range")),
        None => {
            let (lo, hi) = p
                .values
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            if lo > hi {
                return Err(invalid(&p.title, "no finite values"));
            }
            if lo == hi {
                (lo - 0.5, hi + 0.5)
            } else {
                (lo, hi)
            }
        }
    };
    let fs = font_size(area);
    let (w, _) = area.dim_in_pixel();
    let bar_w = (fs * 6.5) as u32;
    let (main, bar) = area.split_horizontally(w.saturating_sub(bar_w));
    if !p.row_labels.is_empty() && p.row_labels.len() != p.rows {
        return Err(invalid(
            &p.title,
            format!("{} row labels for {} rows", p.row_labels.len(), p.rows),
        ));
    }
    if p.overlay
        .iter()
        .any(|q| !q.0.is_finite() || !q.1.is_finite())
    {
        return Err(invalid(&p.title, "non-finite overlay point"));
    }
    let y_ticks = if p.row_labels.is_empty() { 6 } else { 0 };
    let mut ch = chart_with_labels(
        &main,
        &p.title,
        &p.x_label,
        &p.y_label,
        p.x_range,
        p.y_range,
        fs,
        (6, y_ticks),
    )?;
    let cw = (p.x_range.1 - p.x_range.0) / p.columns as f64;
    let rh = (p.y_range.1 - p.y_range.0) / p.rows as f64;
    let cells = (0..p.rows).flat_map(|r| {
        (0..p.columns).map(move |c| {
            let v = p.values[r * p.columns + c];
            let x0 = p.x_range.0 + c as f64 * cw;
            let y0 = p.y_range.0 + r as f64 * rh;
            let fill = if v.is_finite() {
                viridis((v - v0) / (v1 - v0))
            } else {
                NO_DATA
            };
            Rectangle::new([(x0, y0), (x0 + cw, y0 + rh)], fill.filled())
        })
    });
    ch.draw_series(cells).map_err(draw_err)?;
    if p.diagonal {
        let (lo, hi) = (p.x_range.0.max(p.y_range.0), p.x_range.1.min(p.y_range.1));
        if lo < hi {
            ch.draw_series(LineSeries::new([(lo, lo), (hi, hi)], WHITE.stroke_width(2)))
                .map_err(draw_err)?;
        }
    }
    if !p.overlay.is_empty() {
        ch.draw_series(LineSeries::new(
            p.overlay.iter().copied(),
            WHITE.stroke_width(2),
        ))
        .map_err(draw_err)?;
    }
    if !p.row_labels.is_empty() {
        let base = main.get_base_pixel();
        let style = font(fs * 0.85).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Right,
            plotters::style::text_anchor::VPos::Center,
        ));
        for (r, label) in p.row_labels.iter().enumerate() {
            let (px, py) = ch.backend_coord(&(p.x_range.0, p.y_range.0 + (r as f64 + 0.5) * rh));
            main.draw_text(
                label,
                &style,
                (px - base.0 - (fs * 0.4) as i32, py - base.1),
            )
            .map_err(draw_err)?;
        }
    }
    // Colour bar: same vertical extent as the main plot's caption and label areas.
    let mut cb = ChartBuilder::on(&bar)
        .caption(" ", font(fs * 1.15))
        .margin_top(fs * 0.8)
        .margin_bottom(fs * 0.8)
        .margin_right(fs * 0.5)
        .x_label_area_size(fs * 2.8)
        .right_y_label_area_size(fs * 3.8)
        .build_cartesian_2d(0.0..1.0, v0..v1)
        .map_err(draw_err)?;
    let steps = 128;
    let dv = (v1 - v0) / steps as f64;
    cb.draw_series((0..steps).map(|i| {
        let a = v0 + i as f64 * dv;
        Rectangle::new(
            [(0.0, a), (1.0, a + dv)],
            viridis((i as f64 + 0.5) / steps as f64).filled(),
        )
    }))
    .map_err(draw_err)?;
    // The axis after the bar, so that nothing paints over its labels.
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(p.value_label.as_str())
        .label_style(font(fs * 0.9))
        .axis_desc_style(font(fs))
        .y_labels(6)
        // A leading space: with ab_glyph the right-axis labels otherwise lose their first
        // glyph against the bar (seen on rendered figures).
        .y_label_formatter(&|v| format!(" {}", tick(v)))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

fn categories(area: &Area, p: &CategoryPlot) -> Result<(), PlotError> {
    if p.boxes.is_empty() {
        return Err(invalid(&p.title, "no boxes"));
    }
    for b in &p.boxes {
        let ok = [b.q1, b.median, b.q3].iter().all(|v| v.is_finite())
            && b.q1 <= b.median
            && b.median <= b.q3;
        if !ok {
            return Err(invalid(
                &p.title,
                format!("box {:?} is not finite with q1 <= median <= q3", b.label),
            ));
        }
    }
    let fs = font_size(area);
    let n = p.boxes.len() as f64;
    let hi = p.boxes.iter().fold(0.0f64, |m, b| m.max(b.q3));
    let y = (0.0, if hi > 0.0 { hi * 1.12 } else { 1.0 });
    // Labels wider than their box's slot are written downwards (about 0.55 em per character).
    let label_px = |b: &super::CategoryBox| b.label.chars().count() as f64 * fs * 0.8 * 0.55;
    let widest = p.boxes.iter().map(label_px).fold(0.0f64, f64::max);
    let slot = f64::from(area.dim_in_pixel().0) * 0.8 / n;
    let rotate = widest > slot * 0.95;
    let x_area = if rotate { widest + fs * 1.2 } else { fs * 2.8 };
    let mut ch = chart_with_x_area(
        area,
        &p.title,
        "",
        &p.y_label,
        (0.0, n),
        y,
        fs,
        (0, 6),
        x_area,
    )?;
    let width = (fs / 6.0).round().max(2.0) as u32;
    for (i, b) in p.boxes.iter().enumerate() {
        let c = color(b.color, i);
        let (x0, x1) = (i as f64 + 0.2, i as f64 + 0.8);
        ch.draw_series([
            Rectangle::new([(x0, b.q1), (x1, b.q3)], c.mix(0.3).filled()),
            Rectangle::new([(x0, b.q1), (x1, b.q3)], c.stroke_width(1)),
        ])
        .map_err(draw_err)?;
        ch.draw_series(std::iter::once(PathElement::new(
            vec![(x0, b.median), (x1, b.median)],
            c.stroke_width(width + 1),
        )))
        .map_err(draw_err)?;
    }
    let base = area.get_base_pixel();
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let style = if rotate {
        font(fs * 0.8)
            .transform(FontTransform::Rotate90)
            .pos(Pos::new(HPos::Left, VPos::Center))
    } else {
        font(fs * 0.8).pos(Pos::new(HPos::Center, VPos::Top))
    };
    for (i, b) in p.boxes.iter().enumerate() {
        let (px, py) = ch.backend_coord(&(i as f64 + 0.5, y.0));
        area.draw_text(
            &b.label,
            &style,
            (px - base.0, py - base.1 + (fs * 0.4) as i32),
        )
        .map_err(draw_err)?;
    }
    Ok(())
}

/// Gray level of `v` on a scale.
fn gray(v: f32, lo: f32, hi: f32) -> RGBColor {
    let t = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let g = (t * 255.0).round() as u8;
    RGBColor(g, g, g)
}

/// Draws a `w x h` raster of values into the pixel rectangle at `(x, y)` of size `pw x ph`,
/// with pixel boundaries rounded so that neighbouring cells leave no seams.
#[allow(clippy::too_many_arguments)]
fn raster(
    area: &Area,
    data: &[f32],
    w: usize,
    h: usize,
    (x, y): (i32, i32),
    (pw, ph): (f64, f64),
    (lo, hi): (f32, f32),
) -> Result<(), PlotError> {
    let edge_x = |c: usize| x + (c as f64 * pw / w as f64).round() as i32;
    let edge_y = |r: usize| y + (r as f64 * ph / h as f64).round() as i32;
    for r in 0..h {
        for c in 0..w {
            let rect = Rectangle::new(
                [(edge_x(c), edge_y(r)), (edge_x(c + 1), edge_y(r + 1))],
                gray(data[r * w + c], lo, hi).filled(),
            );
            area.draw(&rect).map_err(draw_err)?;
        }
    }
    Ok(())
}

fn symmetric(data: &[f32]) -> (f32, f32) {
    let m = data
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f32, |m, v| m.max(v.abs()));
    (-m, m)
}

fn atoms(area: &Area, p: &AtomGrid) -> Result<(), PlotError> {
    if p.atoms.is_empty() || p.columns == 0 {
        return Err(invalid(&p.title, "no atoms or zero columns"));
    }
    let n = p.layout.patch();
    if n == 0 {
        return Err(invalid(&p.title, "the layout has empty sub-fields"));
    }
    if let Some(i) = p.atoms.iter().position(|a| a.len() != p.layout.dim()) {
        return Err(invalid(
            &p.title,
            format!("atom {i} does not have {} values", p.layout.dim()),
        ));
    }
    let fs = font_size(area);
    let area = area.titled(&p.title, font(fs * 1.15)).map_err(draw_err)?;
    let (aw, ah) = area.dim_in_pixel();
    let note_h = (fs * 2.0) as i32;
    let rows = p.atoms.len().div_ceil(p.columns);
    let cols = p.columns.min(p.atoms.len());
    // In sub-field pixels: an atom is 4 x n wide with 1 px gaps, atoms are 4 px apart.
    let atom_w = 4 * n + 3;
    let (gap_x, gap_y) = (4, 4);
    let total_w = cols * atom_w + (cols - 1) * gap_x;
    let total_h = rows * n + (rows - 1) * gap_y;
    let margin = (fs * 0.8) as i32;
    let avail_w = aw as i32 - 2 * margin;
    let avail_h = ah as i32 - 2 * margin - note_h;
    let cell = (avail_w / total_w as i32).min(avail_h / total_h as i32);
    if cell < 1 {
        return Err(invalid(
            &p.title,
            "the panel is too small for this many atoms",
        ));
    }
    let x0 = margin + (avail_w - cell * total_w as i32) / 2;
    let y0 = margin + (avail_h - cell * total_h as i32) / 2;
    let side = (n as i32 * cell) as f64;
    for (i, atom) in p.atoms.iter().enumerate() {
        let (r, c) = (i / p.columns, i % p.columns);
        let ax = x0 + cell * (c * (atom_w + gap_x)) as i32;
        let ay = y0 + cell * (r * (n + gap_y)) as i32;
        for sub in SubField::ALL {
            let values = &atom[p.layout.range(sub)];
            let sx = ax + cell * ((n + 1) * sub.index()) as i32;
            raster(
                &area,
                values,
                n,
                n,
                (sx, ay),
                (side, side),
                symmetric(values),
            )?;
        }
    }
    let note = "each atom: left t | right t | left t-1 | right t-1 (gray 0, each sub-field scaled to its max |value|)";
    let style = font(fs * 0.8).pos(plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Center,
        plotters::style::text_anchor::VPos::Bottom,
    ));
    area.draw_text(note, &style, (aw as i32 / 2, ah as i32 - margin / 2))
        .map_err(draw_err)
}

fn images(area: &Area, p: &ImageGrid) -> Result<(), PlotError> {
    if p.images.is_empty() || p.columns == 0 {
        return Err(invalid(&p.title, "no images or zero columns"));
    }
    for (i, im) in p.images.iter().enumerate() {
        if im.width == 0 || im.height == 0 || im.data.len() != im.width * im.height {
            return Err(invalid(
                &p.title,
                format!(
                    "image {i}: {} values for {} x {}",
                    im.data.len(),
                    im.width,
                    im.height
                ),
            ));
        }
    }
    let fs = font_size(area);
    let area = area.titled(&p.title, font(fs * 1.15)).map_err(draw_err)?;
    let rows = p.images.len().div_ceil(p.columns);
    let cells = area.split_evenly((rows, p.columns));
    for (im, cell) in p.images.iter().zip(&cells) {
        let (cw, chh) = cell.dim_in_pixel();
        let caption_h = fs * 1.8;
        let margin = fs * 0.5;
        let avail_w = f64::from(cw) - 2.0 * margin;
        let avail_h = f64::from(chh) - 2.0 * margin - caption_h;
        let scale = (avail_w / im.width as f64).min(avail_h / im.height as f64);
        if scale <= 0.0 {
            return Err(invalid(
                &p.title,
                "the panel is too small for this many images",
            ));
        }
        let (pw, ph) = (scale * im.width as f64, scale * im.height as f64);
        let x = ((f64::from(cw) - pw) / 2.0) as i32;
        let y = (margin + (avail_h - ph) / 2.0) as i32;
        let range = match p.scale {
            GrayScale::Symmetric => symmetric(&im.data),
            GrayScale::MinMax => im
                .data
                .iter()
                .filter(|v| v.is_finite())
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                }),
        };
        raster(cell, &im.data, im.width, im.height, (x, y), (pw, ph), range)?;
        let style = font(fs * 0.9).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ));
        cell.draw_text(
            &im.caption,
            &style,
            (cw as i32 / 2, y + ph.round() as i32 + (margin as i32)),
        )
        .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick(&0.0), "0");
        assert_eq!(tick(&0.5), "0.5");
        assert_eq!(tick(&2.0), "2");
        assert_eq!(tick(&-0.25), "-0.25");
        assert_eq!(tick(&500000.0), "5e5");
        assert_eq!(tick(&0.0001), "1e-4");
        // A zero tick's rounding residue is zero on its axis, a small value on a small axis not.
        assert_eq!(tick(&on_axis(-1.1e-16, (-0.6, 0.4))), "0");
        assert_eq!(tick(&on_axis(2e-7, (0.0, 1e-6))), "2e-7");
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
    }
}
