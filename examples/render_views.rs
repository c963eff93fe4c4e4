//! Writes what the agent sees for one rig state and stimulus: the left and right 320 x 240
//! views, their whitened versions (aec-whiten's filter, section 2.3), the whitened 160 x 160
//! region of interest the agent actually processes, and a side-by-side pair, as PNG.
//!
//! ```text
//! cargo run --release --example render_views -- [--distance D] [--azimuth A] [--elevation E]
//!     [--fixation F] [--vergence-error V] [--pan P --tilt T] [--width W] [--sphere]
//!     [--slant S] [--plane-tilt T] [--texture PATH] [--background PATH] [--seed N] [--out DIR]
//! ```
//!
//! Lengths in metres, angles in degrees. By default the eyes fixate the stimulus centre
//! exactly; `--fixation F` makes them fixate the point at distance F along the stimulus
//! direction instead, `--vergence-error V` adds V to the vergence (positive = too near), and
//! `--pan`/`--tilt` set the gaze explicitly (the vergence still fixates F straight along the
//! gaze). Textures are procedural dead leaves (seeded) unless image files are given.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use aec_icub::{RigState, StimulusShape, StimulusState, World, WorldParams, fixation_vergence_deg};
use aec_render::{DeadLeavesParams, ImageLoader, Texture, write_png};
use aec_whiten::WhiteningParams;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const USAGE: &str = "usage: render_views [--distance D] [--azimuth A] [--elevation E] \
[--fixation F] [--vergence-error V] [--pan P] [--tilt T] [--width W] [--sphere] [--slant S] \
[--plane-tilt T] [--texture PATH] [--background PATH] [--seed N] [--out DIR]";

#[derive(Debug)]
struct Args {
    distance: f64,
    azimuth: f64,
    elevation: f64,
    fixation: Option<f64>,
    vergence_error: f64,
    pan: Option<f64>,
    tilt: Option<f64>,
    width: f64,
    sphere: bool,
    slant: f64,
    plane_tilt: f64,
    texture: Option<PathBuf>,
    background: Option<PathBuf>,
    seed: u64,
    out: PathBuf,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        distance: 1.5,
        azimuth: 0.0,
        elevation: 0.0,
        fixation: None,
        vergence_error: 0.0,
        pan: None,
        tilt: None,
        width: 1.5,
        sphere: false,
        slant: 0.0,
        plane_tilt: 0.0,
        texture: None,
        background: None,
        seed: 0,
        out: PathBuf::from("target/render_views"),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--sphere" {
            args.sphere = true;
            continue;
        }
        if flag == "--help" || flag == "-h" {
            return Err(USAGE.to_string());
        }
        let value = it
            .next()
            .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))?;
        let number = || {
            value
                .parse::<f64>()
                .map_err(|e| format!("{flag} {value}: {e}"))
        };
        match flag.as_str() {
            "--distance" => args.distance = number()?,
            "--azimuth" => args.azimuth = number()?,
            "--elevation" => args.elevation = number()?,
            "--fixation" => args.fixation = Some(number()?),
            "--vergence-error" => args.vergence_error = number()?,
            "--pan" => args.pan = Some(number()?),
            "--tilt" => args.tilt = Some(number()?),
            "--width" => args.width = number()?,
            "--slant" => args.slant = number()?,
            "--plane-tilt" => args.plane_tilt = number()?,
            "--texture" => args.texture = Some(PathBuf::from(value)),
            "--background" => args.background = Some(PathBuf::from(value)),
            "--seed" => args.seed = value.parse().map_err(|e| format!("--seed {value}: {e}"))?,
            "--out" => args.out = PathBuf::from(value),
            _ => return Err(format!("unknown argument {flag}\n{USAGE}")),
        }
    }
    Ok(args)
}

fn texture(path: Option<&Path>, seed: u64) -> Result<Arc<Texture>, Box<dyn Error>> {
    Ok(Arc::new(match path {
        Some(path) => ImageLoader::new(600)?.load(path)?,
        None => DeadLeavesParams::man_made().seed(seed).generate()?,
    }))
}

/// Writes a whitened image with a symmetric range of +-3 standard deviations (0 = mid gray).
fn write_whitened(path: &Path, w: usize, h: usize, img: &[f32]) -> Result<(), Box<dyn Error>> {
    let n = img.len() as f64;
    let mean = img.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let var = img
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n;
    let r = (3.0 * var.sqrt()).max(1e-12) as f32;
    write_png(path, w, h, img, Some((-r, r)))?;
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = match parse_args() {
        Ok(args) => args,
        Err(message) => {
            eprintln!("{message}");
            std::process::exit(2);
        }
    };
    let mut params = WorldParams::default();
    params.stimulus.shape = if args.sphere {
        StimulusShape::Sphere {
            diameter: args.width,
        }
    } else {
        StimulusShape::Plane { width: args.width }
    };
    // Let the stimulus sit anywhere the command line puts it (within the renderer's sanity).
    params.stimulus.distance_range.min = params.stimulus.distance_range.min.min(args.distance);
    params.stimulus.distance_range.max = params.stimulus.distance_range.max.max(args.distance);
    let mut world = World::new(
        params.check()?,
        texture(args.texture.as_deref(), args.seed)?,
        texture(args.background.as_deref(), args.seed + 1_000_003)?,
        ChaCha8Rng::seed_from_u64(args.seed),
    )?;
    world.set_stimulus_state(StimulusState {
        slant_deg: args.slant,
        tilt_deg: args.plane_tilt,
        ..StimulusState::at(args.azimuth, args.elevation, args.distance)
    })?;

    // The rig: exact fixation of the point at the fixation distance along the stimulus
    // direction, or an explicit gaze; then the vergence error.
    let fixation = args.fixation.unwrap_or(args.distance);
    let baseline = world.rig().params().baseline();
    let mut state = if args.pan.is_some() || args.tilt.is_some() {
        RigState {
            pan: args.pan.unwrap_or(0.0),
            tilt: args.tilt.unwrap_or(0.0),
            vergence: fixation_vergence_deg(baseline, fixation),
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        }
    } else {
        let target = fixation * world.stimulus().direction();
        let (pan, tilt, vergence) = world.rig().fixation_angles(target)?;
        RigState {
            pan,
            tilt,
            vergence,
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        }
    };
    state.vergence += args.vergence_error;
    world.set_rig_state(state)?;

    let rig = world.rig().params();
    let (w, h) = (rig.width(), rig.height());
    let mut left = vec![0.0f32; w * h];
    let mut right = vec![0.0f32; w * h];
    world.render(&mut left, &mut right)?;
    let roi = world.centred_roi(160, 160);
    let mut left_roi = vec![0.0f32; roi.len()];
    let mut right_roi = vec![0.0f32; roi.len()];
    world.render_roi(&mut left_roi, &mut right_roi, roi)?;

    std::fs::create_dir_all(&args.out)?;
    let out = |name: &str| args.out.join(name);
    write_png(&out("left.png"), w, h, &left, Some((0.0, 1.0)))?;
    write_png(&out("right.png"), w, h, &right, Some((0.0, 1.0)))?;
    let mut pair = vec![0.0f32; 2 * w * h];
    for y in 0..h {
        pair[2 * w * y..2 * w * y + w].copy_from_slice(&left[w * y..w * (y + 1)]);
        pair[2 * w * y + w..2 * w * (y + 1)].copy_from_slice(&right[w * y..w * (y + 1)]);
    }
    write_png(&out("pair.png"), 2 * w, h, &pair, Some((0.0, 1.0)))?;

    let mut frame_filter = WhiteningParams::paper().plan(w, h)?;
    let mut whitened = vec![0.0f32; w * h];
    for (eye, img) in [("left", &left), ("right", &right)] {
        frame_filter.apply(img, &mut whitened)?;
        write_whitened(&out(&format!("{eye}_whitened.png")), w, h, &whitened)?;
    }
    let mut roi_filter = WhiteningParams::paper().plan(roi.width, roi.height)?;
    let mut left_white = vec![0.0f32; roi.len()];
    let mut right_white = vec![0.0f32; roi.len()];
    roi_filter.apply(&left_roi, &mut left_white)?;
    roi_filter.apply(&right_roi, &mut right_white)?;
    let mut roi_pair = vec![0.0f32; 2 * roi.len()];
    let rw = roi.width;
    for y in 0..roi.height {
        roi_pair[2 * rw * y..2 * rw * y + rw].copy_from_slice(&left_white[rw * y..rw * (y + 1)]);
        roi_pair[2 * rw * y + rw..2 * rw * (y + 1)]
            .copy_from_slice(&right_white[rw * y..rw * (y + 1)]);
    }
    write_whitened(&out("roi_whitened_pair.png"), 2 * rw, roi.height, &roi_pair)?;

    let s = world.rig().state();
    let gt = world.ground_truth();
    println!(
        "rig: pan {:.3} deg, tilt {:.3} deg, vergence {:.3} deg",
        s.pan, s.tilt, s.vergence
    );
    println!(
        "stimulus: azimuth {} deg, elevation {} deg, distance {} m; desired vergence {:.3} deg, \
         vergence error {:.3} deg",
        args.azimuth, args.elevation, args.distance, gt.desired_vergence_deg, gt.vergence_error_deg
    );
    println!(
        "wrote left.png, right.png, pair.png, left_whitened.png, right_whitened.png, \
         roi_whitened_pair.png to {}",
        args.out.display()
    );
    Ok(())
}
