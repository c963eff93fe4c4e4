//! Every plot primitive writes a PNG of the requested size with something drawn on it.
//!
//! Set `AEC_PLOT_DIR=/some/dir` to keep the PNGs for a look.

use std::f64::consts::PI;
use std::path::PathBuf;

use aec_analysis::{BinocularLayout, GaborParams};
use aec_figures::plot::{
    AtomGrid, CategoryBox, CategoryPlot, Figure, GrayImage, GrayScale, HeatMap, HistogramPlot,
    HistogramSeries, ImageGrid, LinePlot, Panel, PlotError, ScatterPlot, ScatterSeries, Series,
    save_png,
};

fn out(name: &str) -> PathBuf {
    let dir = std::env::var_os("AEC_PLOT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::env::temp_dir().join(format!("aec-plot-test-{}", std::process::id()))
        });
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Decodes the PNG and checks its size and that it is not blank (has dark and coloured pixels).
fn check_png(path: &PathBuf, w: u32, h: u32) {
    let img = image::open(path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (w, h), "{}", path.display());
    let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
    let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        dark > 50,
        "{}: no text or axes drawn ({dark} dark pixels)",
        path.display()
    );
    assert!(
        non_white > (w * h / 50) as usize,
        "{}: almost blank",
        path.display()
    );
}

fn line_plot() -> LinePlot {
    let xs: Vec<f64> = (0..=50).map(|i| i as f64 * 1e4).collect();
    let curve = |a: f64, b: f64| -> Vec<(f64, f64)> {
        xs.iter()
            .map(|&x| (x, a + b * (-x / 1.2e5).exp()))
            .collect()
    };
    let mut coarse = Series::new("coarse", curve(0.35, 0.4));
    coarse.band = Some(
        xs.iter()
            .map(|&x| {
                (
                    x,
                    0.3 + 0.35 * (-x / 1.2e5).exp(),
                    0.4 + 0.45 * (-x / 1.2e5).exp(),
                )
            })
            .collect(),
    );
    let fine = Series::new("fine", curve(0.25, 0.3));
    let mut control = Series::new("coarse, random policy", curve(0.6, 0.15));
    control.dashed = true;
    control.color = coarse.color;
    LinePlot {
        title: "Reconstruction error".into(),
        x_label: "training iteration".into(),
        y_label: "reconstruction error".into(),
        series: vec![coarse, fine, control],
    }
}

fn histogram_plot() -> HistogramPlot {
    let a: Vec<f64> = (0..600)
        .map(|i| ((i * 37 % 600) as f64 / 600.0 - 0.5) * 6.0 * ((i % 7) as f64 / 7.0))
        .collect();
    let b: Vec<f64> = a.iter().map(|v| v * 0.4 + 0.3).collect();
    HistogramPlot {
        title: "Disparity preference".into(),
        x_label: "disparity (deg)".into(),
        y_label: "atoms (%)".into(),
        low: -4.0,
        high: 4.0,
        bins: 32,
        percent: true,
        series: vec![
            HistogramSeries {
                label: "coarse".into(),
                values: a,
                color: None,
            },
            HistogramSeries {
                label: "fine".into(),
                values: b,
                color: None,
            },
        ],
    }
}

fn scatter_plot() -> ScatterPlot {
    let pts = |s: f64| -> Vec<(f64, f64)> {
        (0..300)
            .map(|i| {
                let t = i as f64 * 0.7;
                (2.0 * t.sin() * s, 2.0 * (t * 1.3).cos() * s + 0.3 * t.sin())
            })
            .collect()
    };
    ScatterPlot {
        title: "Disparity t vs t-1".into(),
        x_label: "disparity t (px)".into(),
        y_label: "disparity t-1 (px)".into(),
        range: Some(((-3.0, 3.0), (-3.0, 3.0))),
        diagonal: true,
        series: vec![
            ScatterSeries {
                label: "coarse".into(),
                points: pts(1.0),
                color: None,
            },
            ScatterSeries {
                label: "fine".into(),
                points: pts(0.5),
                color: None,
            },
        ],
    }
}

fn heat_map() -> HeatMap {
    let (rows, columns) = (13, 41);
    let mut values = vec![0.0; rows * columns];
    for c in 0..columns {
        let err = -16.0 + 32.0 * (c as f64 + 0.5) / columns as f64;
        let mut col: Vec<f64> = (0..rows)
            .map(|r| {
                let a = -16.0 + 32.0 * (r as f64 + 0.5) / rows as f64;
                (-(a - err) * (a - err) / 20.0).exp()
            })
            .collect();
        let s: f64 = col.iter().sum();
        col.iter_mut().for_each(|v| *v /= s);
        for r in 0..rows {
            values[r * columns + c] = col[r];
        }
    }
    HeatMap {
        title: "Pan policy".into(),
        x_label: "pan speed error (deg/s)".into(),
        y_label: "action (deg/s)".into(),
        value_label: "probability".into(),
        rows,
        columns,
        values,
        x_range: (-16.0, 16.0),
        y_range: (-16.0, 16.0),
        value_range: Some((0.0, 1.0)),
        diagonal: true,
        row_labels: Vec::new(),
        overlay: Vec::new(),
    }
}

fn atom_grid() -> AtomGrid {
    let atoms = (0..6)
        .map(|i| {
            (0..4)
                .flat_map(|k| {
                    GaborParams {
                        amplitude: 0.25,
                        lambda: 4.0 + i as f64,
                        theta: 0.3 * i as f64 + 0.2 * k as f64,
                        psi: k as f64 * PI / 3.0,
                        sigma: 2.5,
                        beta: 0.8,
                        x_c: 4.5,
                        y_c: 4.5,
                    }
                    .render(8)
                })
                .map(|v| v as f32)
                .collect()
        })
        .collect();
    AtomGrid {
        title: "Atoms at initialisation".into(),
        atoms,
        layout: BinocularLayout::default(),
        columns: 3,
    }
}

fn image_grid() -> ImageGrid {
    let img = |w: usize, h: usize, f: f32| GrayImage {
        caption: format!("{w} x {h}"),
        width: w,
        height: h,
        data: (0..w * h)
            .map(|i| ((i % w) as f32 * f).sin() * ((i / w) as f32 * 0.11).cos())
            .collect(),
    };
    ImageGrid {
        title: "Reconstructions".into(),
        images: vec![
            img(160, 160, 0.2),
            img(32, 32, 0.5),
            img(64, 64, 0.3),
            img(32, 32, 0.9),
        ],
        columns: 4,
        scale: GrayScale::Symmetric,
    }
}

/// Figure 6's form: categorical action rows, an ideal-policy staircase, an unprobed column.
fn categorical_heat_map() -> HeatMap {
    let actions = [-2.0, -1.0, 0.0, 1.0, 2.0];
    let columns = 5;
    let mut values = vec![0.0; actions.len() * columns];
    for c in 0..columns {
        values[c * columns + c] = 1.0;
    }
    values[4] = f64::NAN;
    let overlay = (0..columns)
        .flat_map(|c| {
            let (x, y) = (-2.5 + c as f64, c as f64 + 0.5);
            [(x, y), (x + 1.0, y)]
        })
        .collect();
    HeatMap {
        row_labels: actions.iter().map(|a| a.to_string()).collect(),
        overlay,
        rows: actions.len(),
        columns,
        values,
        x_range: (-2.5, 2.5),
        y_range: (0.0, actions.len() as f64),
        diagonal: false,
        ..heat_map()
    }
}

fn category_plot() -> CategoryPlot {
    CategoryPlot {
        title: "Final vergence error".into(),
        y_label: "|vergence error| (deg)".into(),
        boxes: ["std", "nfs", "cas"]
            .iter()
            .enumerate()
            .map(|(i, name)| CategoryBox {
                label: (*name).into(),
                q1: 0.1 * (i + 1) as f64,
                median: 0.2 * (i + 1) as f64,
                q3: 0.4 * (i + 1) as f64,
                color: None,
            })
            .collect(),
    }
}

#[test]
fn each_primitive_writes_a_png_of_the_requested_size() {
    let panels = [
        ("line.png", Panel::Line(line_plot()), 900, 600),
        (
            "histogram.png",
            Panel::Histogram(histogram_plot()),
            800,
            600,
        ),
        ("scatter.png", Panel::Scatter(scatter_plot()), 700, 700),
        ("heatmap.png", Panel::HeatMap(heat_map()), 800, 600),
        ("atoms.png", Panel::Atoms(atom_grid()), 900, 400),
        ("images.png", Panel::Images(image_grid()), 1200, 400),
        (
            "heatmap_rows.png",
            Panel::HeatMap(categorical_heat_map()),
            700,
            600,
        ),
        (
            "categories.png",
            Panel::Categories(category_plot()),
            700,
            500,
        ),
    ];
    for (name, panel, w, h) in panels {
        let path = out(name);
        save_png(&path, &Figure::single(panel, w, h)).unwrap();
        check_png(&path, w, h);
    }
}

#[test]
fn multi_panel_figure() {
    let fig = Figure {
        width: 1500,
        height: 1000,
        rows: 2,
        columns: 3,
        title: "Figure 9-like layout".into(),
        panels: vec![
            Panel::Line(line_plot()),
            Panel::Histogram(histogram_plot()),
            Panel::Scatter(scatter_plot()),
            Panel::HeatMap(heat_map()),
            Panel::Atoms(atom_grid()),
        ],
    };
    let path = out("figure.png");
    save_png(&path, &fig).unwrap();
    check_png(&path, 1500, 1000);
}

#[test]
fn bad_figures_are_errors() {
    let path = out("bad.png");
    let mut fig = Figure::single(Panel::Line(line_plot()), 10, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidFigure(_))
    ));
    fig.width = 600;
    fig.panels.push(Panel::Line(line_plot()));
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidFigure(_))
    ));
    let mut hm = heat_map();
    hm.values.pop();
    let fig = Figure::single(Panel::HeatMap(hm), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
    let mut hm = categorical_heat_map();
    hm.row_labels.pop();
    let fig = Figure::single(Panel::HeatMap(hm), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
    let mut cp = category_plot();
    cp.boxes[1].median = 10.0;
    let fig = Figure::single(Panel::Categories(cp), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
    let mut lp = line_plot();
    lp.series[0].points[3].1 = f64::NAN;
    let fig = Figure::single(Panel::Line(lp), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
    let grid = AtomGrid {
        title: "x".into(),
        atoms: vec![vec![0.0; 255]],
        layout: BinocularLayout::default(),
        columns: 1,
    };
    let fig = Figure::single(Panel::Atoms(grid), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
    // 256 values are not atoms of 6 x 6 sub-fields.
    let mut grid = atom_grid();
    grid.layout = BinocularLayout::new(6);
    let fig = Figure::single(Panel::Atoms(grid), 600, 600);
    assert!(matches!(
        save_png(&path, &fig),
        Err(PlotError::InvalidData { .. })
    ));
}

#[test]
fn atom_grid_draws_the_sub_fields_of_its_layout() {
    // Atoms of 6 x 6 sub-fields (144 values), as a scale with `patch = 6` learns them.
    let atoms = (0..4)
        .map(|i| {
            (0..4)
                .flat_map(|k| {
                    GaborParams {
                        amplitude: 0.25,
                        lambda: 3.0 + i as f64,
                        theta: 0.4 * i as f64 + 0.2 * k as f64,
                        psi: k as f64 * PI / 3.0,
                        sigma: 2.0,
                        beta: 0.8,
                        x_c: 3.5,
                        y_c: 3.5,
                    }
                    .render(6)
                })
                .map(|v| v as f32)
                .collect()
        })
        .collect();
    let grid = AtomGrid {
        title: "Atoms of 6 x 6 sub-fields".into(),
        atoms,
        layout: BinocularLayout::new(6),
        columns: 2,
    };
    let path = out("atoms_6x6.png");
    save_png(&path, &Figure::single(Panel::Atoms(grid), 900, 400)).unwrap();
    check_png(&path, 900, 400);
}
