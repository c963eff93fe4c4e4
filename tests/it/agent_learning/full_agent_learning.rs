//! The full agent (pan, tilt and vergence, the paper's moving stimulus) starts to verge within
//! 10^4 iterations and does not use gaze resets as a lottery. It fails when the vergence actor
//! settles on leaving its range (what three of six seeds did before `agent.vergence_mask`) or
//! when the learning stops.

use aec::experiment::ExperimentConfig;
use aec::experiment::run_data::RunResults;
use aec::experiment::training::{Progress, Trainer};

const ITERATIONS: u64 = 10_000;

#[test]
fn full_agent_verges_without_resetting() {
    let mut config = ExperimentConfig::default();
    config.training.iterations = ITERATIONS;
    config.training.test_points = 0;
    config.textures.train = 20;
    config.textures.test = 1;
    config.testing.max_textures = Some(1);
    let run = std::env::temp_dir().join(format!("aec-full-learning-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run);
    let mut trainer = Trainer::start(&run, config.check().expect("valid"), 1).expect("start");
    trainer.run(None, &mut |_: Progress| {}).expect("train");

    // Per metrics window (1000 iterations): mean |vergence error| (deg) and gaze resets.
    let metrics = RunResults::open(&run).expect("the run").metrics;
    let column = |name: &str| metrics.column(name).expect(name);
    let (vergence, resets) = (column("vergence_error"), column("gaze_resets"));
    assert_eq!(vergence.len() as u64, ITERATIONS / 1000);
    eprintln!(
        "per 1000 iterations, mean |vergence error| (deg) {vergence:.3?}, gaze resets {resets:?}"
    );
    let last = vergence.len() - 1;
    // Measured with seed 1: 5.19 deg and 68 resets in the first 1000 iterations, 0.85 deg and
    // 39 resets in the tenth. With `agent.vergence_mask = false` (the paper's rule): 3.61 deg /
    // 264 resets, then 1.05 deg / 296 resets, which fails the second bound; seed 1 is one of the
    // seeds that learn without the mask, others reset in 60-80 % of their iterations.
    // The first window is high with the mask because no reset re-draws a fixation near the
    // stimulus range.
    assert!(
        vergence[last] <= 0.5 * vergence[0],
        "mean |vergence error| went from {:.3} to {:.3} deg: not learning",
        vergence[0],
        vergence[last]
    );
    assert!(
        resets[last] <= 100.0,
        "{} gaze resets in the last 1000 iterations: the agent resets instead of verging",
        resets[last]
    );
    let _ = std::fs::remove_dir_all(&run);
}
