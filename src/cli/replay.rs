//! `aec replay`: test trials of a run as an animated GIF (the paper's Videos 1 and 2).

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::agent::Model;
use aec::experiment::config::ValidConfig;
use aec::experiment::run_data::TrainedRun;
use aec::experiment::testing::{self, TestTrial};
use aec::experiment::textures::TextureSet;
use aec::figures::replay::{ReplayAgent, ReplayOptions, draw_replay, record_trials, spread_trials};
use aec::icub::{IntervalSetup, StimulusState};
use anyhow::Context;

use super::Global;
use super::progress::{Bar, ProgressDisplay};

#[derive(clap::Args)]
pub struct Args {
    /// The run directory.
    run: PathBuf,
    /// The GIF to write.
    #[arg(long)]
    out: PathBuf,
    /// Trials of the testing protocol, spread evenly over its trial list.
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
    trials: usize,
    /// These trials of the testing protocol instead (their index in `tests.csv`; repeatable).
    #[arg(long = "trial", conflicts_with = "texture")]
    trial: Vec<usize>,
    /// One trial of your own instead: this test texture ...
    #[arg(long, requires = "distance")]
    texture: Option<usize>,
    /// ... at this distance (m) ...
    #[arg(long, requires = "texture")]
    distance: Option<f64>,
    /// ... the eyes fixating at this distance (m; default: the stimulus's, no vergence error)
    /// ...
    #[arg(long, requires = "texture")]
    fixation: Option<f64>,
    /// ... and the stimulus moving at AZIMUTH,ELEVATION (deg/s),DEPTH (m/s) (default: still).
    #[arg(
        long,
        requires = "texture",
        value_delimiter = ',',
        num_args = 3,
        allow_negative_numbers = true
    )]
    velocity: Option<Vec<f64>>,
    /// Replay the untrained agent (test point 0: the run's initial model) instead.
    #[arg(long)]
    initial: bool,
    /// A second row: `initial` (the untrained agent) or another run's directory, on the same
    /// trials.
    #[arg(long)]
    compare: Option<String>,
    /// Screen pixels per pixel of the eyes' views (1 to 4; 2 for a talk, at about 4 times
    /// the file size).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    zoom: u32,
    /// Time each frame is shown (ms; the last frame of a trial is held 3 times as long).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(20..=10000))]
    frame_ms: u32,
    /// Also write every frame as a PNG into this folder.
    #[arg(long)]
    frames: Option<PathBuf>,
}

/// The trials to replay.
fn choose_trials(
    args: &Args,
    config: &ValidConfig,
    textures: &TextureSet,
) -> anyhow::Result<Vec<TestTrial>> {
    let all = testing::test_trials(config, textures.test.len());
    if let (Some(texture), Some(distance)) = (args.texture, args.distance) {
        if texture >= textures.test.len() {
            anyhow::bail!(
                "--texture {texture}: the run has {} test textures (0 to {})",
                textures.test.len(),
                textures.test.len().saturating_sub(1)
            );
        }
        let [azimuth_velocity, elevation_velocity, depth_velocity] =
            args.velocity.as_deref().unwrap_or(&[0.0, 0.0, 0.0])
        else {
            anyhow::bail!("--velocity takes three numbers: AZIMUTH,ELEVATION,DEPTH");
        };
        let stimulus = StimulusState {
            azimuth_velocity: *azimuth_velocity,
            elevation_velocity: *elevation_velocity,
            depth_velocity: *depth_velocity,
            ..StimulusState::at(0.0, 0.0, distance)
        };
        return Ok(vec![TestTrial {
            // One past the protocol's trials: a world and an action stream of its own.
            index: all.len(),
            setup: IntervalSetup {
                texture,
                stimulus,
                fixation_distance: args.fixation.unwrap_or(distance),
                interval: all.len() as u64,
            },
        }]);
    }
    if args.trial.is_empty() {
        return Ok(spread_trials(&all, args.trials));
    }
    args.trial
        .iter()
        .map(|&i| {
            all.get(i).copied().with_context(|| {
                format!(
                    "--trial {i}: the testing protocol has {} trials (0 to {})",
                    all.len(),
                    all.len().saturating_sub(1)
                )
            })
        })
        .collect()
}

/// A run's model with its label: the trained one, or the untrained one it started from.
fn model_of(
    run: &TrainedRun,
    config: &ValidConfig,
    initial: bool,
) -> anyhow::Result<(Model, String)> {
    Ok(if initial {
        (Model::new(config, run.seed)?, "untrained".to_string())
    } else {
        (
            run.state.model.clone(),
            format!("trained {} it.", run.state.iteration),
        )
    })
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let run = TrainedRun::open(&args.run)?;
    let config = &run.config;
    let textures = TextureSet::load(config)?;
    let trials = choose_trials(&args, config, &textures)?;
    let display = ProgressDisplay::new(global.quiet);

    let (model, label) = model_of(&run, config, args.initial)?;
    let bar = display.bar(Bar::Stages, 0)?;
    bar.set_message("recording the trials");
    let mut agents = vec![ReplayAgent {
        label,
        trials: record_trials(config, &textures, &model, &trials)?,
    }];
    match args.compare.as_deref() {
        None => {}
        Some("initial") => {
            let (model, label) = model_of(&run, config, true)?;
            agents.push(ReplayAgent {
                label,
                trials: record_trials(config, &textures, &model, &trials)?,
            });
        }
        Some(other) => {
            let second = TrainedRun::open(other.as_ref())?;
            let (ours, theirs) = (config.config(), second.config.config());
            if theirs.agent.view != ours.agent.view || theirs.scales.len() != ours.scales.len() {
                anyhow::bail!(
                    "--compare {other}: its agent sees {} px through {} scales, {} sees {} px \
                     through {}: the frames cannot be laid side by side",
                    theirs.agent.view,
                    theirs.scales.len(),
                    args.run.display(),
                    ours.agent.view,
                    ours.scales.len()
                );
            }
            let second_textures = TextureSet::load(&second.config)?;
            let (model, label) = model_of(&second, &second.config, false)?;
            agents.push(ReplayAgent {
                label: format!("{other} {label}"),
                trials: record_trials(&second.config, &second_textures, &model, &trials)?,
            });
        }
    }

    bar.set_message("drawing the frames");
    let options = ReplayOptions {
        zoom: args.zoom,
        frame_ms: args.frame_ms,
        hold_ms: 2 * args.frame_ms,
        title: args.run.file_name().map_or_else(
            || args.run.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        frames_dir: args.frames.clone(),
    };
    let info = draw_replay(config, &agents, &options, &args.out, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    display.remove(&bar);
    if !global.quiet {
        for trial in &agents[0].trials {
            println!(
                "trial {}: vergence error {:+.3} deg, pan {:+.3}, tilt {:+.3} deg/iteration at the end",
                trial.trial.index,
                trial.result.vergence_error,
                trial.result.pan_error,
                trial.result.tilt_error
            );
        }
        println!(
            "{} frames of {} x {} px, {:.1} MB",
            info.frames,
            info.size.0,
            info.size.1,
            info.bytes as f64 / 1e6
        );
    }
    println!("{}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
