//! The model learns to track: the pan and tilt actors alone (vergence left where the interval
//! starts it), 30 000 iterations, then the paper's test protocol on 10 test textures. Too long for
//! the default suite (about 2.5 minutes in release); run it with
//!
//! ```sh
//! cargo test --release --test it tracking_learning -- --ignored --nocapture
//! ```
//!
//! It fails when the pan and tilt actors stop following the slip in the frame pairs, e.g. when
//! they are credited with the paper's delay of 2 (measured with seed 1: pan 0.175, tilt 0.225
//! deg/iteration) instead of 1 (`agent.actor_delays`, the default; measured: 0.150 and 0.125,
//! from 0.875 and 1.025 untrained, on an AVX-512 machine; 0.150 and 0.175 on an AVX2 AMD EPYC
//! with the portable sparse kernels: runs differ between kernel levels by rounding, and learning
//! amplifies it; with the actor weight decay, the default since 2026-12-17, 0.125 and 0.100 on
//! the AMD EPYC). Test errors come in steps of 0.025 deg/iteration.

use aec::experiment::ExperimentConfig;
use aec::experiment::config::Joint;
use aec::experiment::run_data::TrainedRun;
use aec::experiment::training::{Progress, Trainer};

#[test]
#[ignore = "2.5 minutes of training; run with --ignored"]
fn pan_and_tilt_actors_learn_to_track() {
    let mut config = ExperimentConfig::default();
    config.agent.joints = vec![Joint::Pan, Joint::Tilt];
    config.training.iterations = 30_000;
    config.training.test_points = 1;
    config.textures.train = 20;
    config.textures.test = 10;
    let run = std::env::temp_dir().join(format!("aec-tracking-learning-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run);
    let mut trainer = Trainer::start(&run, config.check().expect("valid"), 1).expect("start");
    trainer.run(None, &mut |_: Progress| {}).expect("train");

    let data = TrainedRun::open(&run).expect("run data");
    let (before, after) = (
        &data.state.tests[0],
        data.state.tests.last().expect("tests"),
    );
    eprintln!(
        "median |pan error| {:.3} -> {:.3}, |tilt error| {:.3} -> {:.3} deg/iteration",
        before.pan.median, after.pan.median, before.tilt.median, after.tilt.median
    );
    // Eyes that never move score 0.375 on both (the median of the test speeds' magnitudes).
    for (joint, quartiles) in [("pan", after.pan), ("tilt", after.tilt)] {
        assert!(
            quartiles.median <= 0.18,
            "median |{joint} error| {:.3} deg/iteration after training: not tracking",
            quartiles.median
        );
    }
    let _ = std::fs::remove_dir_all(&run);
}
