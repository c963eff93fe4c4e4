//! Replays of test trials, the paper's Videos 1 and 2: what both eyes see, their red/cyan
//! anaglyph (fused when the vergence is right), each scale's input and reconstruction, and the
//! errors and actions over the trial, as an animated GIF (`aec replay RUN`).
//!
//! [`record_trials`] runs the testing protocol's trials exactly as `aec test` does (the same
//! world, seeds and greedy decisions), so a replay ends with the errors of `tests.csv`;
//! [`draw_replay`] lays the recorded frames out and encodes them.

use std::fs;
use std::path::{Path, PathBuf};

use aec_icub::{EyeCommand, GroundTruth};
use aec_sparse::Encoder;
use plotters::prelude::*;
use rayon::prelude::*;

use aec_experiment::agent::{Agent, Mode, Model};
use aec_experiment::config::ValidConfig;
use aec_experiment::environment::{Environment, IcubEnvironment, IcubFactory, ProtocolEnvironment};
use aec_experiment::error::{ExperimentError, Result as ExperimentResult};
use aec_experiment::testing::{TestTrial, TrialResult, begin_trial, trial_result};
use aec_experiment::textures::TextureSet;

use crate::error::{FigureError, Result};
use crate::plot::{
    Figure, LinePlot, Panel, PlotError, Rgb, Series, font, register_font, render_rgb,
};
use crate::probe::tile;

/// One scale's window in one frame: the whitened, normalised patches put back together and
/// their reconstruction by the coder (images `side x side`, the left eye's `t` sub-fields).
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleFrame {
    /// Side of the (reduced) window.
    pub side: usize,
    /// What the coder was given.
    pub input: Vec<f32>,
    /// What it reconstructed.
    pub reconstruction: Vec<f32>,
}

/// One iteration of a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayFrame {
    /// The left eye's view as rendered (`view x view`, row-major), before whitening.
    pub left: Vec<f32>,
    /// The right eye's view.
    pub right: Vec<f32>,
    /// Every scale, in the configuration's order.
    pub scales: Vec<ScaleFrame>,
    /// The errors when the views were rendered (before this iteration's action).
    pub truth: GroundTruth,
    /// The command the agent chose.
    pub command: EyeCommand,
}

/// A recorded trial: its frames and its result (the errors after the last action, as
/// `tests.csv` has them).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayTrial {
    /// The trial.
    pub trial: TestTrial,
    /// One frame per iteration.
    pub frames: Vec<ReplayFrame>,
    /// The errors after the last action.
    pub result: TrialResult,
    /// The ground truth after the last action.
    pub end: GroundTruth,
}

/// The world of a trial seen through the agent's view, keeping a copy of the last views.
struct Recorder<'a> {
    env: &'a mut IcubEnvironment,
    left: Vec<f32>,
    right: Vec<f32>,
}

impl Environment for Recorder<'_> {
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> ExperimentResult<()> {
        self.env.observe(left, right)?;
        self.left.clear();
        self.left.extend_from_slice(left);
        self.right.clear();
        self.right.extend_from_slice(right);
        Ok(())
    }

    fn act(&mut self, command: EyeCommand) -> ExperimentResult<bool> {
        self.env.act(command)
    }

    fn vergence_headroom(&self) -> Option<aec_icub::Bounds> {
        self.env.vergence_headroom()
    }
}

/// Runs `trials` with `model` greedily, as the testing protocol does (`testing::run_trials`: the
/// trial's own world and action stream), and records every iteration. Parallel over trials.
///
/// # Errors
/// A model that does not fit the configuration, a trial whose texture is not a test texture,
/// world and rendering errors.
pub fn record_trials(
    config: &ValidConfig,
    textures: &TextureSet,
    model: &Model,
    trials: &[TestTrial],
) -> Result<Vec<ReplayTrial>> {
    let factory = IcubFactory::new(config);
    let scales = config.scales();
    trials
        .par_iter()
        .map(|trial| {
            let mut agent = Agent::with_model(config, model.clone())?;
            let (mut env, mut rng) = begin_trial(
                &factory,
                config,
                &mut agent,
                trial,
                &textures.test,
                &textures.background,
            )?;
            let mut frames = Vec::new();
            for _ in 0..config.config().testing.iterations {
                let truth = env.ground_truth();
                let mut recorder = Recorder {
                    env: &mut env,
                    left: Vec::new(),
                    right: Vec::new(),
                };
                let report = agent.iterate(&mut recorder, Mode::Test, &mut rng)?;
                let (left, right) = (recorder.left, recorder.right);
                let mut scale_frames = Vec::with_capacity(scales.len());
                for (k, scale) in scales.iter().enumerate() {
                    let batch = agent.patches(k).ok_or_else(|| {
                        ExperimentError::Mismatch(format!("the agent has no scale {k}"))
                    })?;
                    let coder = &agent.model().coders[k];
                    let mut reconstructed = vec![0.0; batch.len()];
                    coder
                        .dictionary()
                        .reconstruct(coder.code(), &mut reconstructed)
                        .map_err(ExperimentError::from)?;
                    scale_frames.push(ScaleFrame {
                        side: scale.reduced_window(),
                        input: tile(scale, batch),
                        reconstruction: tile(scale, &reconstructed),
                    });
                }
                frames.push(ReplayFrame {
                    left,
                    right,
                    scales: scale_frames,
                    truth,
                    command: report.command,
                });
            }
            let truth = env.ground_truth();
            let result = trial_result(trial, &truth, &agent);
            Ok(ReplayTrial {
                trial: *trial,
                frames,
                result,
                end: truth,
            })
        })
        .collect()
}

/// `k` trials spread evenly over `all` (the first, then every `len / k`-th).
pub fn spread_trials(all: &[TestTrial], k: usize) -> Vec<TestTrial> {
    let k = k.min(all.len());
    (0..k).map(|i| all[i * all.len() / k]).collect()
}

/// One agent of a replay: its label and its recorded trials.
#[derive(Debug, Clone)]
pub struct ReplayAgent {
    /// Shown above its row, e.g. `trained (10^5 iterations)`.
    pub label: String,
    /// Its trials, the same trials for every agent of a replay.
    pub trials: Vec<ReplayTrial>,
}

/// How a replay is laid out and timed.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Screen pixels per view pixel of the eye images (1 to 4).
    pub zoom: u32,
    /// Time a frame is shown (ms).
    pub frame_ms: u32,
    /// Extra time the last frame of each trial is held (ms).
    pub hold_ms: u32,
    /// Text above every frame (the run).
    pub title: String,
    /// Where to write every frame as a PNG as well (`frame-0001.png`, ...).
    pub frames_dir: Option<PathBuf>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            zoom: 1,
            frame_ms: 300,
            hold_ms: 900,
            title: String::new(),
            frames_dir: None,
        }
    }
}

/// What [`draw_replay`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayInfo {
    /// Frames of the animation.
    pub frames: usize,
    /// Frame width and height (px).
    pub size: (u32, u32),
    /// Size of the GIF file (bytes).
    pub bytes: u64,
}

const TITLE_H: u32 = 26;
const LABEL_H: u32 = 22;
const FINE_MARK: [u8; 3] = [255, 255, 0];
/// Per agent: the vergence and pan line, the tilt line.
const TRACE_COLOURS: [[Rgb; 2]; 2] = [
    [Rgb(31, 119, 180), Rgb(120, 180, 230)],
    [Rgb(230, 110, 10), Rgb(250, 180, 110)],
];
const COARSE_MARK: [u8; 3] = [0, 255, 255];

/// An RGB image being composed.
struct Canvas {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Canvas {
    fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: vec![255; width as usize * height as usize * 3],
        }
    }

    fn put(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = (y as usize * self.width as usize + x as usize) * 3;
            self.pixels[i..i + 3].copy_from_slice(&rgb);
        }
    }

    /// Draws a `side x side` image at `(x0, y0)`, each pixel a `zoom x zoom` block coloured by
    /// `colour(i)` for pixel `i`.
    fn image(
        &mut self,
        x0: u32,
        y0: u32,
        side: usize,
        zoom: u32,
        colour: impl Fn(usize) -> [u8; 3],
    ) {
        for i in 0..side * side {
            let (x, y) = ((i % side) as u32 * zoom, (i / side) as u32 * zoom);
            let rgb = colour(i);
            for dy in 0..zoom {
                for dx in 0..zoom {
                    self.put(x0 + x + dx, y0 + y + dy, rgb);
                }
            }
        }
    }

    /// A rectangle outline two pixels wide.
    fn outline(&mut self, x0: u32, y0: u32, w: u32, h: u32, rgb: [u8; 3]) {
        for t in 0..2 {
            for x in x0..x0 + w {
                self.put(x, y0 + t, rgb);
                self.put(x, y0 + h - 1 - t, rgb);
            }
            for y in y0..y0 + h {
                self.put(x0 + t, y, rgb);
                self.put(x0 + w - 1 - t, y, rgb);
            }
        }
    }

    /// Copies an RGB buffer of `w x h` to `(x0, y0)`.
    fn paste(&mut self, x0: u32, y0: u32, w: u32, h: u32, rgb: &[u8]) {
        for y in 0..h {
            for x in 0..w {
                let i = (y as usize * w as usize + x as usize) * 3;
                self.put(x0 + x, y0 + y, [rgb[i], rgb[i + 1], rgb[i + 2]]);
            }
        }
    }
}

/// Gray levels of the images and of each eye in the anaglyph: few enough for one GIF palette
/// (256 colours) to hold them, the anaglyph's pairs and the plots' colours exactly, so that
/// frames need no per-frame quantisation and compress (`Palette`).
const GRAYS: u32 = 16;
const ANAGLYPH_LEVELS: u32 = 10;

/// `v` in `[lo, hi]` as one of `levels` evenly spaced bytes.
fn level(v: f32, lo: f32, hi: f32, levels: u32) -> u8 {
    let t = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let k = (t * (levels - 1) as f32).round() as u32;
    (k * 255 / (levels - 1)) as u8
}

fn byte(v: f32, lo: f32, hi: f32) -> u8 {
    level(v, lo, hi, GRAYS)
}

/// The fixed palette of every frame: the gray levels, the anaglyph's (left, right, right)
/// pairs, the traces' colours blended with white (plotters anti-aliases), the window marks.
/// Drawn pixels off the palette (text and line edges) go to the nearest colour in it.
struct Palette {
    exact: std::collections::HashMap<[u8; 3], ()>,
    /// Nearest colour of each 5-bit-per-channel RGB cell.
    nearest: Vec<[u8; 3]>,
}

impl Palette {
    fn new() -> Self {
        let mut colours: Vec<[u8; 3]> = Vec::new();
        let step = |levels: u32| (0..levels).map(move |k| (k * 255 / (levels - 1)) as u8);
        colours.extend(step(GRAYS).map(|g| [g; 3]));
        for l in step(ANAGLYPH_LEVELS) {
            colours.extend(step(ANAGLYPH_LEVELS).map(|r| [l, r, r]));
        }
        for Rgb(r, g, b) in TRACE_COLOURS.iter().flatten() {
            for k in 0..6u16 {
                let mix = |c: u8| ((u16::from(c) * (6 - k) + 255 * k) / 6) as u8;
                colours.push([mix(*r), mix(*g), mix(*b)]);
            }
        }
        colours.extend([FINE_MARK, COARSE_MARK]);
        colours.sort_unstable();
        colours.dedup();
        debug_assert!(colours.len() < 256, "{} colours", colours.len());
        let nearest = (0..32 * 32 * 32)
            .map(|cell: usize| {
                let centre = [cell >> 10, (cell >> 5) & 31, cell & 31].map(|c| (c * 8 + 4) as i32);
                *colours
                    .iter()
                    .min_by_key(|c| {
                        (0..3)
                            .map(|i| (i32::from(c[i]) - centre[i]).pow(2))
                            .sum::<i32>()
                    })
                    .unwrap_or(&[0; 3])
            })
            .collect();
        Self {
            exact: colours.into_iter().map(|c| (c, ())).collect(),
            nearest,
        }
    }

    fn snap(&self, rgb: [u8; 3]) -> [u8; 3] {
        if self.exact.contains_key(&rgb) {
            rgb
        } else {
            let [r, g, b] = rgb.map(|c| usize::from(c >> 3));
            self.nearest[(r << 10) | (g << 5) | b]
        }
    }
}

fn range(images: &[&[f32]]) -> (f32, f32) {
    images
        .iter()
        .flat_map(|im| im.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

fn plot_err(path: &Path) -> impl Fn(PlotError) -> FigureError + '_ {
    move |source| FigureError::Plot {
        path: path.to_path_buf(),
        source,
    }
}

/// The frame layout: one row per agent (left eye, anaglyph, right eye, each scale's input and
/// reconstruction), the traces below.
struct Layout {
    view: usize,
    /// The part of the view shown: origin and side (the largest window: what the coders see).
    shown: (usize, usize, usize),
    zoom: u32,
    cell: u32,
    width: u32,
    row_h: u32,
    traces_h: u32,
}

impl Layout {
    fn new(view: usize, shown: (usize, usize, usize), zoom: u32) -> Self {
        let cell = shown.2 as u32 * zoom;
        let width = 4 * cell;
        let row_h = LABEL_H + cell;
        let traces_h = (cell * 3 / 4).max(150);
        Self {
            view,
            shown,
            zoom,
            cell,
            width,
            row_h,
            traces_h,
        }
    }

    fn height(&self, agents: usize) -> u32 {
        TITLE_H + agents as u32 * self.row_h + self.traces_h
    }
}

/// Draws the eye views, the anaglyph and the reconstructions of one agent's frame at `y0`.
fn draw_row(
    canvas: &mut Canvas,
    layout: &Layout,
    y0: u32,
    frame: &ReplayFrame,
    windows: &[(u32, u32, u32, [u8; 3])],
) {
    let (zoom, cell) = (layout.zoom, layout.cell);
    let (x0, y0_view, side) = layout.shown;
    // Pixel `i` of the shown part is pixel `at(i)` of the view.
    let at = |i: usize| (y0_view + i / side) * layout.view + x0 + i % side;
    let (lo, hi) = range(&[&frame.left, &frame.right]);
    let y = y0 + LABEL_H;
    canvas.image(0, y, side, zoom, |i| [byte(frame.left[at(i)], lo, hi); 3]);
    canvas.image(cell, y, side, zoom, |i| {
        let l = level(frame.left[at(i)], lo, hi, ANAGLYPH_LEVELS);
        let r = level(frame.right[at(i)], lo, hi, ANAGLYPH_LEVELS);
        [l, r, r]
    });
    canvas.image(2 * cell, y, side, zoom, |i| {
        [byte(frame.right[at(i)], lo, hi); 3]
    });
    for &(x, wy, w, rgb) in windows {
        let (x, wy) = (
            x.saturating_sub(x0 as u32),
            wy.saturating_sub(y0_view as u32),
        );
        for eye in [0, 2] {
            canvas.outline(
                eye * cell + x * zoom,
                y + wy * zoom,
                w * zoom,
                w * zoom,
                rgb,
            );
        }
    }
    // Each scale a row of the last cell: its input and its reconstruction side by side.
    let n = frame.scales.len().max(1) as u32;
    let slot = cell / n;
    let half = cell / 2;
    for (k, s) in frame.scales.iter().enumerate() {
        let (lo, hi) = range(&[&s.input, &s.reconstruction]);
        let m = lo.abs().max(hi.abs());
        let zoom = (slot.min(half) / s.side as u32).max(1);
        let yk = y + k as u32 * slot;
        canvas.image(3 * cell, yk, s.side, zoom, |i| [byte(s.input[i], -m, m); 3]);
        canvas.image(3 * cell + half, yk, s.side, zoom, |i| {
            [byte(s.reconstruction[i], -m, m); 3]
        });
    }
}

/// The agent's state and action in a frame, for the joints it moves.
fn agent_text(label: &str, f: &ReplayFrame, velocities: bool) -> String {
    let c = &f.command;
    let mut s = format!(
        "{label} · vergence {:+.2}° · action {:+.2}°",
        f.truth.vergence_error_deg, c.vergence
    );
    if velocities {
        s += &format!(" pan {:+.1} tilt {:+.1}", c.pan, c.tilt);
    }
    s
}

/// What the trial shows.
fn trial_text(run: &str, trial: &ReplayTrial, ti: usize, n: usize, t: usize) -> String {
    let st = &trial.trial.setup.stimulus;
    let mut s = format!(
        "{run} · trial {} ({}/{n}) · texture {}, {:.2} m",
        trial.trial.index,
        ti + 1,
        trial.trial.setup.texture,
        st.distance
    );
    if st.azimuth_velocity != 0.0 || st.elevation_velocity != 0.0 || st.depth_velocity != 0.0 {
        s += &format!(
            ", ({:+.1}, {:+.1}) deg/s, {:+.2} m/s",
            st.azimuth_velocity, st.elevation_velocity, st.depth_velocity
        );
    }
    s + &format!(" · {}/{}", t + 1, trial.frames.len())
}

/// The traces of one trial up to iteration `t`: |vergence error| and the pan and tilt velocity
/// errors of every agent, the whole trial drawn faintly so the axes do not move.
fn traces(
    agents: &[ReplayAgent],
    trial: usize,
    t: usize,
    (width, height): (u32, u32),
    velocities: bool,
) -> Figure {
    let mut vergence = Vec::new();
    let mut velocity = Vec::new();
    for (a, agent) in agents.iter().enumerate() {
        let rt = &agent.trials[trial];
        let [strong, light] = TRACE_COLOURS[a % 2];
        let truths: Vec<GroundTruth> = rt
            .frames
            .iter()
            .map(|f| f.truth)
            .chain(std::iter::once(rt.end))
            .collect();
        let pts = |f: fn(&GroundTruth) -> f64, upto: usize| -> Vec<(f64, f64)> {
            truths
                .iter()
                .take(upto)
                .enumerate()
                .map(|(i, g)| (i as f64, f(g)))
                .collect()
        };
        let all = truths.len();
        let line = |label: String, f: fn(&GroundTruth) -> f64, c: Rgb, out: &mut Vec<Series>| {
            let mut faint = Series::new("", pts(f, all));
            faint.color = Some(c);
            faint.dashed = true;
            out.push(faint);
            let mut now = Series::new(label, pts(f, t + 1));
            now.color = Some(c);
            out.push(now);
        };
        let name = if agents.len() > 1 {
            format!("{}: ", agent.label)
        } else {
            String::new()
        };
        line(
            format!("{name}vergence"),
            |g| g.vergence_error_deg,
            strong,
            &mut vergence,
        );
        line(
            format!("{name}pan"),
            |g| g.pan_velocity_error,
            strong,
            &mut velocity,
        );
        line(
            format!("{name}tilt"),
            |g| g.tilt_velocity_error,
            light,
            &mut velocity,
        );
    }
    let mut panels = vec![Panel::Line(LinePlot {
        title: "vergence error".into(),
        x_label: "iteration".into(),
        y_label: "deg".into(),
        series: vergence,
    })];
    if velocities {
        panels.push(Panel::Line(LinePlot {
            title: "velocity errors".into(),
            x_label: "iteration".into(),
            y_label: "deg / iteration".into(),
            series: velocity,
        }));
    }
    Figure {
        width,
        height,
        rows: 1,
        columns: panels.len(),
        title: String::new(),
        panels,
    }
}

/// Draws every frame of `agents` (the same trials each) and writes the animation to `gif`.
///
/// # Errors
/// [`FigureError::NoData`] for no agent, no trial, or agents with different trials;
/// [`FigureError::Plot`] and [`FigureError::Io`] naming the file that could not be written.
pub fn draw_replay(
    config: &ValidConfig,
    agents: &[ReplayAgent],
    opts: &ReplayOptions,
    gif: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReplayInfo> {
    let no_data = |what: &str| FigureError::NoData {
        run: opts.title.clone(),
        what: what.into(),
    };
    let first = agents
        .first()
        .ok_or_else(|| no_data("no agent to replay"))?;
    if first.trials.is_empty() {
        return Err(no_data("no trial to replay"));
    }
    let same = agents.iter().all(|a| {
        a.trials.len() == first.trials.len()
            && a.trials
                .iter()
                .zip(&first.trials)
                .all(|(x, y)| x.trial == y.trial && x.frames.len() == y.frames.len())
    });
    if !same {
        return Err(no_data("the agents replayed different trials"));
    }
    if !(1..=4).contains(&opts.zoom) {
        return Err(FigureError::Plot {
            path: gif.to_path_buf(),
            source: PlotError::InvalidFigure(format!("zoom {} outside 1..=4", opts.zoom)),
        });
    }
    let view = config.config().agent.view;
    // Every scale's window in the view: the smallest (the fine scale) marked yellow, the others
    // (the coarse scale) cyan.
    let smallest = config
        .config()
        .scales
        .iter()
        .map(|s| s.window)
        .min()
        .unwrap_or(0);
    let windows: Vec<(u32, u32, u32, [u8; 3])> = config
        .config()
        .scales
        .iter()
        .zip(config.scales())
        .map(|(s, scale)| {
            let (x, y) = scale.window_origin();
            let rgb = if s.window == smallest && config.config().scales.len() > 1 {
                FINE_MARK
            } else {
                COARSE_MARK
            };
            (x as u32, y as u32, s.window as u32, rgb)
        })
        .collect();
    // The largest window's part of the view is shown (the whitening margin is never coded).
    let shown = windows
        .iter()
        .max_by_key(|w| w.2)
        .map_or((0, 0, view), |&(x, y, side, _)| {
            (x as usize, y as usize, side as usize)
        });
    let layout = Layout::new(view, shown, opts.zoom);
    let (width, height) = (layout.width, layout.height(agents.len()));

    if let Some(dir) = &opts.frames_dir {
        fs::create_dir_all(dir).map_err(|source| FigureError::Io {
            path: dir.clone(),
            source,
        })?;
    }
    // Encoded in memory: the encoder writes the GIF's trailer when dropped, where a write error
    // would be lost.
    let mut bytes = Vec::new();
    let encode_err = |e: ::gif::EncodingError| FigureError::Plot {
        path: gif.to_path_buf(),
        source: PlotError::Gif(e),
    };
    let too_large = || FigureError::Plot {
        path: gif.to_path_buf(),
        source: PlotError::InvalidFigure(format!("{width} x {height} px is too large for a GIF")),
    };
    let (w16, h16) = (
        u16::try_from(width).map_err(|_| too_large())?,
        u16::try_from(height).map_err(|_| too_large())?,
    );
    let mut encoder = ::gif::Encoder::new(&mut bytes, w16, h16, &[]).map_err(encode_err)?;
    encoder
        .set_repeat(::gif::Repeat::Infinite)
        .map_err(encode_err)?;
    register_font().map_err(plot_err(gif))?;

    let total: usize = first.trials.iter().map(|t| t.frames.len()).sum();
    let velocities = config
        .config()
        .agent
        .joints
        .iter()
        .any(|&j| j != aec_experiment::config::Joint::Vergence);
    let palette = Palette::new();
    // The previous frame as shown: pixels that did not change are sent transparent (the GIF
    // keeps the frame below), which is most of a frame where the eyes keep still.
    let mut shown: Option<Vec<u8>> = None;
    let mut n = 0;
    for (ti, trial) in first.trials.iter().enumerate() {
        let figure = |t| traces(agents, ti, t, (width, layout.traces_h), velocities);
        for t in 0..trial.frames.len() {
            let mut canvas = Canvas::new(width, height);
            for (a, agent) in agents.iter().enumerate() {
                let y0 = TITLE_H + a as u32 * layout.row_h;
                draw_row(
                    &mut canvas,
                    &layout,
                    y0,
                    &agent.trials[ti].frames[t],
                    &windows,
                );
            }
            let chart = render_rgb(&figure(t)).map_err(plot_err(gif))?;
            canvas.paste(0, height - layout.traces_h, width, layout.traces_h, &chart);
            let title = trial_text(&opts.title, trial, ti, first.trials.len(), t);
            let labels: Vec<String> = agents
                .iter()
                .map(|agent| agent_text(&agent.label, &agent.trials[ti].frames[t], velocities))
                .collect();
            {
                let root = BitMapBackend::with_buffer(&mut canvas.pixels, (width, height))
                    .into_drawing_area();
                let text = |s: &str, x: i32, y: i32, size: f64| {
                    root.draw_text(s, &font(size), (x, y))
                        .map_err(|e| PlotError::Draw(e.to_string()))
                };
                text(&title, 6, 5, 13.0).map_err(plot_err(gif))?;
                for (a, label) in labels.iter().enumerate() {
                    let y = (TITLE_H + a as u32 * layout.row_h) as i32 + 4;
                    text(label, 6, y, 12.0).map_err(plot_err(gif))?;
                }
                root.present()
                    .map_err(|e| plot_err(gif)(PlotError::Draw(e.to_string())))?;
            }
            // The frame in the GIF's palette, the PNGs the same frame.
            for p in canvas.pixels.chunks_exact_mut(3) {
                let rgb = palette.snap([p[0], p[1], p[2]]);
                p.copy_from_slice(&rgb);
            }
            if let Some(dir) = &opts.frames_dir {
                let path = dir.join(format!("frame-{:04}.png", n + 1));
                image::save_buffer_with_format(
                    &path,
                    &canvas.pixels,
                    width,
                    height,
                    image::ExtendedColorType::Rgb8,
                    image::ImageFormat::Png,
                )
                .map_err(|e| plot_err(&path)(PlotError::Write(e)))?;
            }
            let hold = if t + 1 == trial.frames.len() {
                opts.hold_ms
            } else {
                0
            };
            let mut rgba: Vec<u8> = Vec::with_capacity(canvas.pixels.len() / 3 * 4);
            for (i, p) in canvas.pixels.chunks_exact(3).enumerate() {
                let same = shown.as_ref().is_some_and(|s| s[3 * i..3 * i + 3] == *p);
                rgba.extend_from_slice(&[p[0], p[1], p[2], if same { 0 } else { 255 }]);
            }
            shown = Some(canvas.pixels.clone());
            // At most 256 colours (the palette): an exact palette, no quantisation.
            let mut frame = ::gif::Frame::from_rgba_speed(w16, h16, &mut rgba, 10);
            frame.delay = u16::try_from((opts.frame_ms + hold) / 10).unwrap_or(u16::MAX);
            // Keep this frame under the next one, whose unchanged pixels are transparent.
            frame.dispose = ::gif::DisposalMethod::Keep;
            encoder.write_frame(&frame).map_err(encode_err)?;
            n += 1;
            progress(n, total);
        }
    }
    drop(encoder);
    fs::write(gif, &bytes).map_err(|source| FigureError::Io {
        path: gif.to_path_buf(),
        source,
    })?;
    Ok(ReplayInfo {
        frames: n,
        size: (width, height),
        bytes: bytes.len() as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(
        view: usize,
        left: impl Fn(usize) -> f32,
        right: impl Fn(usize) -> f32,
    ) -> ReplayFrame {
        ReplayFrame {
            left: (0..view * view).map(left).collect(),
            right: (0..view * view).map(right).collect(),
            scales: Vec::new(),
            truth: GroundTruth {
                object_distance: 1.0,
                desired_vergence_deg: 3.0,
                vergence_error_deg: 0.0,
                pan_velocity_error: 0.0,
                tilt_velocity_error: 0.0,
                azimuth_error_deg: 0.0,
                elevation_error_deg: 0.0,
            },
            command: EyeCommand::default(),
        }
    }

    fn pixel(c: &Canvas, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * c.width as usize + x as usize) * 3;
        [c.pixels[i], c.pixels[i + 1], c.pixels[i + 2]]
    }

    #[test]
    fn the_anaglyph_is_gray_where_the_eyes_agree_and_red_cyan_where_they_differ() {
        let (view, zoom) = (8, 2);
        let layout = Layout::new(view, (0, 0, view), zoom);
        let mut canvas = Canvas::new(layout.width, layout.row_h);
        // The same ramp in both eyes, except pixel 0: bright left, dark right.
        let ramp = |i: usize| i as f32 / 63.0;
        let f = frame(
            view,
            |i| if i == 0 { 1.0 } else { ramp(i) },
            |i| if i == 0 { 0.0 } else { ramp(i) },
        );
        draw_row(&mut canvas, &layout, 0, &f, &[]);
        let cell = layout.cell;
        let y = LABEL_H;
        for i in 1..view * view {
            let (x, yy) = ((i % view) as u32 * zoom, (i / view) as u32 * zoom);
            let [r, g, b] = pixel(&canvas, cell + x, y + yy);
            assert!(r == g && g == b, "pixel {i}: {r} {g} {b}");
            assert_eq!(r, level(ramp(i), 0.0, 1.0, ANAGLYPH_LEVELS));
            // The eye views show the same pixel, in their own gray levels.
            let eye = [byte(ramp(i), 0.0, 1.0); 3];
            assert_eq!(pixel(&canvas, x, y + yy), eye);
            assert_eq!(pixel(&canvas, 2 * cell + x + 1, y + yy + 1), eye);
        }
        assert_eq!(pixel(&canvas, cell, y), [255, 0, 0]);
    }

    #[test]
    fn the_windows_are_outlined_on_both_eyes() {
        let (view, zoom) = (16, 2);
        let layout = Layout::new(view, (0, 0, view), zoom);
        let mut canvas = Canvas::new(layout.width, layout.row_h);
        let f = frame(view, |_| 0.5, |_| 0.5);
        draw_row(
            &mut canvas,
            &layout,
            0,
            &f,
            &[(4, 4, 8, FINE_MARK), (0, 0, 16, COARSE_MARK)],
        );
        let y = LABEL_H;
        for eye in [0, 2 * layout.cell] {
            assert_eq!(pixel(&canvas, eye + 8, y + 8), FINE_MARK);
            assert_eq!(pixel(&canvas, eye + 8 + 15, y + 8 + 15), FINE_MARK);
            assert_eq!(
                pixel(&canvas, eye + 12, y + 12),
                [byte(0.5, 0.5, 0.5); 3],
                "inside the window"
            );
            assert_eq!(pixel(&canvas, eye, y), COARSE_MARK);
        }
        // Not on the anaglyph.
        let gray = [level(0.5, 0.5, 0.5, ANAGLYPH_LEVELS); 3];
        assert_eq!(pixel(&canvas, layout.cell + 8, y + 8), gray);
    }

    #[test]
    fn spread_trials_takes_evenly_spaced_trials_and_at_most_all() {
        let setup = aec_icub::IntervalSetup {
            texture: 0,
            stimulus: aec_icub::StimulusState::at(0.0, 0.0, 1.0),
            fixation_distance: 1.0,
            interval: 0,
        };
        let all: Vec<TestTrial> = (0..10).map(|index| TestTrial { index, setup }).collect();
        let idx = |k| {
            spread_trials(&all, k)
                .iter()
                .map(|t| t.index)
                .collect::<Vec<_>>()
        };
        assert_eq!(idx(2), [0, 5]);
        assert_eq!(idx(3), [0, 3, 6]);
        assert_eq!(idx(20), (0..10).collect::<Vec<_>>());
        assert!(idx(0).is_empty());
    }
}
