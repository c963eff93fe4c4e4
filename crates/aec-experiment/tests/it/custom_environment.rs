//! The protocols are generic over the world: the agent is trained and tested, checkpointed and
//! resumed, in a small hand-written world that is not the iCub simulation.
//!
//! The world: both eyes see the same texture, shifted horizontally against each other by the
//! vergence error (one pixel per degree); a vergence action changes the error by its value; the
//! error leaves `[-8, 8]` deg only through a gaze reset, which draws a new one.

use std::path::PathBuf;
use std::sync::Arc;

use aec_experiment::environment::{Environment, EnvironmentFactory, ProtocolEnvironment};
use aec_experiment::seed::{RunRng, stream};
use aec_experiment::training::{Progress, RunEnd, Trainer};
use aec_experiment::{ExperimentConfig, config::Joint};
use aec_icub::{Bounds, EyeCommand, GroundTruth, IntervalSetup};
use aec_render::Texture;
use rand::RngExt;
use serde::{Deserialize, Serialize};

const LIMIT_DEG: f64 = 8.0;

/// What a checkpoint keeps of the shifted-texture world.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ShiftSnapshot {
    error_deg: f64,
    rng: RunRng,
}

struct ShiftWorld {
    view: usize,
    texture: Arc<Texture>,
    error_deg: f64,
    rng: RunRng,
}

impl ShiftWorld {
    fn shift_px(&self) -> isize {
        (self.error_deg / 2.0).round() as isize
    }

    fn paint(&self, out: &mut [f32], shift: isize) {
        let (w, h) = (
            self.texture.width() as isize,
            self.texture.height() as isize,
        );
        let pixels = self.texture.pixels();
        for (y, row) in out.chunks_exact_mut(self.view).enumerate() {
            for (x, value) in row.iter_mut().enumerate() {
                let u = (x as isize + shift).rem_euclid(w);
                let v = (y as isize).rem_euclid(h);
                *value = pixels[(v * w + u) as usize];
            }
        }
    }
}

impl Environment for ShiftWorld {
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> aec_experiment::Result<()> {
        let s = self.shift_px();
        self.paint(left, s);
        self.paint(right, -s);
        Ok(())
    }

    fn act(&mut self, command: EyeCommand) -> aec_experiment::Result<bool> {
        self.error_deg += command.vergence;
        if self.error_deg.abs() > LIMIT_DEG {
            self.error_deg = self.rng.random_range(-LIMIT_DEG..LIMIT_DEG);
            return Ok(true);
        }
        Ok(false)
    }

    fn vergence_headroom(&self) -> Option<Bounds> {
        Some(Bounds::new(
            -LIMIT_DEG - self.error_deg,
            LIMIT_DEG - self.error_deg,
        ))
    }
}

impl ProtocolEnvironment for ShiftWorld {
    type Snapshot = ShiftSnapshot;

    fn begin_interval(
        &mut self,
        setup: &IntervalSetup,
        texture: Arc<Texture>,
    ) -> aec_experiment::Result<()> {
        // The eyes fixate `fixation_distance`, the object is at the stimulus distance.
        let vergence = |d: f64| 2.0 * (0.068 / (2.0 * d)).atan().to_degrees();
        self.error_deg = (vergence(setup.fixation_distance) - vergence(setup.stimulus.distance))
            .clamp(-LIMIT_DEG, LIMIT_DEG);
        self.texture = texture;
        Ok(())
    }

    fn ground_truth(&self) -> GroundTruth {
        GroundTruth {
            object_distance: 1.0,
            desired_vergence_deg: 0.0,
            vergence_error_deg: self.error_deg,
            pan_velocity_error: 0.0,
            tilt_velocity_error: 0.0,
            azimuth_error_deg: 0.0,
            elevation_error_deg: 0.0,
        }
    }

    fn snapshot(&self) -> ShiftSnapshot {
        ShiftSnapshot {
            error_deg: self.error_deg,
            rng: self.rng.clone(),
        }
    }

    fn restore(
        &mut self,
        snapshot: &ShiftSnapshot,
        texture: Arc<Texture>,
    ) -> aec_experiment::Result<()> {
        self.error_deg = snapshot.error_deg;
        self.rng = snapshot.rng.clone();
        self.texture = texture;
        Ok(())
    }
}

struct ShiftFactory {
    view: usize,
}

impl ShiftFactory {
    fn world(&self, texture: Arc<Texture>, rng: RunRng) -> ShiftWorld {
        ShiftWorld {
            view: self.view,
            texture,
            error_deg: 0.0,
            rng,
        }
    }
}

impl EnvironmentFactory for ShiftFactory {
    type Env = ShiftWorld;

    fn training(
        &self,
        seed: u64,
        texture: Arc<Texture>,
        _background: &Arc<Texture>,
    ) -> aec_experiment::Result<ShiftWorld> {
        Ok(self.world(texture, stream(seed, "shift/resets")))
    }

    fn test_trial(
        &self,
        trial: usize,
        texture: Arc<Texture>,
        _background: &Arc<Texture>,
    ) -> aec_experiment::Result<ShiftWorld> {
        Ok(self.world(texture, stream(7, &format!("shift/test/{trial}"))))
    }
}

fn config() -> ExperimentConfig {
    let mut config = ExperimentConfig::tiny();
    config.agent.joints = vec![Joint::Vergence];
    config
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-shift-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn factory() -> ShiftFactory {
    ShiftFactory {
        view: config().agent.view,
    }
}

#[test]
fn the_protocols_train_test_and_resume_an_agent_in_another_world() {
    let mut quiet = |_: Progress| {};
    let straight = fresh_dir("straight");
    let mut trainer =
        Trainer::start_with(&straight, config().check().expect("valid"), 2, factory())
            .expect("start");
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    assert_eq!(trainer.test_summaries().len(), 2);
    drop(trainer);

    // The test errors are this world's: no pan or tilt error, vergence errors within its range
    // and not all equal (the trials start at different distances).
    let tests = std::fs::read_to_string(straight.join("tests.csv")).expect("tests.csv");
    let rows: Vec<Vec<f64>> = tests
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 2 * 8);
    assert!(rows.iter().all(|r| r[8] == 0.0 && r[9] == 0.0), "{tests}");
    assert!(rows.iter().all(|r| r[10].abs() <= LIMIT_DEG), "{tests}");
    assert!(rows.iter().any(|r| r[10] != rows[0][10]), "{tests}");

    // Stopped and resumed, the run in this world ends as the uninterrupted one: its snapshot
    // went through the checkpoint.
    let split = fresh_dir("split");
    let mut first =
        Trainer::start_with(&split, config().check().expect("valid"), 2, factory()).expect("start");
    first.run(Some(80), &mut quiet).expect("first half");
    drop(first);
    let mut second = Trainer::resume_with(&split, |_| Ok(factory())).expect("resume");
    assert_eq!(second.iteration(), 80);
    assert_eq!(second.run(None, &mut quiet).expect("run"), RunEnd::Finished);
    drop(second);
    for file in ["checkpoint.bin", "metrics.csv", "tests.csv"] {
        assert!(
            std::fs::read(straight.join(file)).expect("read")
                == std::fs::read(split.join(file)).expect("read"),
            "{file} differs after resume in the shifted-texture world"
        );
    }
}
