//! A run does not depend on the number of threads: the eyes render and whiten in parallel, the
//! scales encode and learn in parallel, and the test trials run in parallel, but each result is
//! computed exactly as sequentially.

use std::path::PathBuf;

use aec_experiment::ExperimentConfig;
use aec_experiment::training::{Progress, Trainer};

/// The encoded model, `metrics.csv` and `tests.csv` of the tiny run trained in a rayon pool of
/// `threads` threads.
fn run_in_pool(threads: usize) -> (Vec<u8>, String, String) {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("aec-threads-{threads}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let model = pool.install(|| {
        let mut trainer =
            Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 11)
                .expect("start");
        trainer.run(None, &mut |_: Progress| {}).expect("run");
        bincode::serde::encode_to_vec(trainer.agent().model(), bincode::config::standard())
            .expect("encode")
    });
    let read = |file: &str| std::fs::read_to_string(dir.join(file)).expect(file);
    let out = (model, read("metrics.csv"), read("tests.csv"));
    let _ = std::fs::remove_dir_all(&dir);
    out
}

#[test]
fn runs_are_bit_identical_on_one_and_on_three_threads() {
    let (model_1, metrics_1, tests_1) = run_in_pool(1);
    let (model_3, metrics_3, tests_3) = run_in_pool(3);
    assert!(tests_1.lines().count() > 1, "the tiny run has test rows");
    assert_eq!(metrics_1, metrics_3);
    assert_eq!(tests_1, tests_3);
    assert!(model_1 == model_3, "the models differ");
}
