//! The model learns: a short run of the vergence-only preset (the code of
//! `cargo run --release --example vergence_only`, fewer iterations) must bring the vergence
//! error down. It fails when the reward stops carrying the binocular signal, when the learner
//! stops following it, or when the agent stops acting on it.

use aec::experiment::ExperimentConfig;
use aec::experiment::run_data::RunResults;
use aec::experiment::training::{Progress, Trainer};

const ITERATIONS: u64 = 10_000;

#[test]
fn vergence_only_agent_reduces_its_vergence_error() {
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/vergence_only.toml");
    let mut config = ExperimentConfig::read(std::path::Path::new(preset)).expect("preset");
    config.training.iterations = ITERATIONS;
    config.training.test_points = 0;
    config.testing.max_textures = Some(1);
    let run = std::env::temp_dir().join(format!("aec-vergence-learning-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run);
    let mut trainer = Trainer::start(&run, config.check().expect("valid"), 1).expect("start");
    trainer.run(None, &mut |_: Progress| {}).expect("train");

    // Mean |vergence error| (deg) of each metrics window.
    let windows = RunResults::open(&run)
        .expect("the run")
        .metrics
        .column("vergence_error")
        .expect("vergence_error column");
    assert_eq!(windows.len() as u64, ITERATIONS / 1000);
    let (first, last) = (windows[0], windows[windows.len() - 1]);
    eprintln!("mean |vergence error| per 1000 iterations: {windows:.3?}");
    // Measured with seed 1 (2026-12-21, the preset with the mask, actor decay 0.01 and
    // intervals of 10): 4.50 deg in the first 1000 iterations (a near-uniform policy), 1.41 in
    // the tenth (0.31 of the first); over 5000 only 0.72, the masked actor starting slower. With
    // the preset of before (no mask): 3.30 -> 0.64 in 5000. Without centred features (the
    // paper's raw state) at rates x 0.1 it was 0.68 of the first; an agent that does not learn
    // (decay 0.1) stayed near 0.93.
    assert!(
        last <= 0.5 * first,
        "mean |vergence error| went from {first:.3} to {last:.3} deg: not learning (windows {windows:?})"
    );
    let _ = std::fs::remove_dir_all(&run);
}
