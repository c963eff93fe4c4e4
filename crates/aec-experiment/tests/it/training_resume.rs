//! A run is a pure function of its config and seed, and a resumed run equals an uninterrupted one.

use std::path::{Path, PathBuf};

use aec_experiment::ExperimentConfig;
use aec_experiment::config::LearnerAnnealing;
use aec_experiment::training::{Progress, Trainer};

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    let config = ExperimentConfig::tiny();
    check_resume_is_exact(&config, "plain");
}

/// With `training.learner_annealing` the rates are a function of the iteration, so a resume in
/// the middle of the schedule continues it exactly; and the schedule changes what is learned.
#[test]
fn annealed_run_resumes_exactly_and_lowers_the_rates() {
    let plain = ExperimentConfig::tiny();
    let mut config = plain.clone();
    config.training.learner_annealing = Some(LearnerAnnealing {
        start: 40,
        final_scale: 0.25,
    });
    let annealed = check_resume_is_exact(&config, "annealed");
    assert!(
        annealed != check_resume_is_exact(&plain, "unannealed"),
        "annealing changed nothing"
    );
}

/// With `[world.optics]` on, which blurs are on in an interval is a function of the interval's
/// number and the run's optics key, so a resume in the middle of training draws the same ones;
/// and the optics change what is learned.
#[test]
fn a_run_with_optics_resumes_exactly() {
    let plain = ExperimentConfig::tiny();
    let mut config = plain.clone();
    let o = &mut config.world.optics;
    o.left.blur_sigma_x_px = 3.0;
    o.left.blur_probability = 0.5;
    o.right.blur_sigma_y_px = 6.0;
    o.right.blur_probability = 0.5;
    o.right.inward_deg = 2.0;
    o.right.magnification = 1.1;
    o.in_testing = true;
    let with_optics = check_resume_is_exact(&config, "optics");
    assert!(
        with_optics != check_resume_is_exact(&plain, "no-optics"),
        "the optics changed nothing"
    );
}

/// Trains `config` straight and with a stop and resume at iteration 80; asserts bit-identical
/// models, metrics and test rows; returns the encoded model.
fn check_resume_is_exact(config: &ExperimentConfig, name: &str) -> Vec<u8> {
    let config = config.clone();
    let mut quiet = |_: Progress| {};

    let straight = fresh_dir(&format!("{name}-straight"));
    let mut trainer =
        Trainer::start(&straight, config.clone().check().expect("valid"), 7).expect("start");
    trainer.run(None, &mut quiet).expect("run");
    let straight_model =
        bincode::serde::encode_to_vec(trainer.agent().model(), bincode::config::standard())
            .expect("encode");

    let split = fresh_dir(&format!("{name}-split"));
    let mut first = Trainer::start(&split, config.check().expect("valid"), 7).expect("start");
    first.run(Some(80), &mut quiet).expect("first half");
    assert_eq!(first.iteration(), 80);
    drop(first);
    let mut second = Trainer::resume(&split).expect("resume");
    assert_eq!(second.iteration(), 80);
    second.run(None, &mut quiet).expect("second half");
    let split_model =
        bincode::serde::encode_to_vec(second.agent().model(), bincode::config::standard())
            .expect("encode");

    assert!(straight_model == split_model, "models differ after resume");
    for file in ["metrics.csv", "tests.csv"] {
        assert_eq!(
            read(&straight, file),
            read(&split, file),
            "{file} differs after resume"
        );
    }
    let snapshots = |dir: &Path| -> Vec<(std::ffi::OsString, Vec<u8>)> {
        let mut files: Vec<_> = std::fs::read_dir(dir.join("dictionaries"))
            .expect("dictionaries/")
            .map(|e| {
                let path = e.expect("entry").path();
                (
                    path.file_name().expect("name").to_owned(),
                    std::fs::read(&path).expect("read"),
                )
            })
            .collect();
        files.sort();
        files
    };
    let straight_snapshots = snapshots(&straight);
    assert_eq!(straight_snapshots.len(), 2 * 2, "2 scales at 2 test points");
    assert!(
        straight_snapshots == snapshots(&split),
        "dictionary snapshots differ after resume"
    );
    let metrics = read(&straight, "metrics.csv");
    assert_eq!(
        metrics.lines().count(),
        1 + 160 / 20,
        "one metrics row per window"
    );
    let tests = read(&straight, "tests.csv");
    assert_eq!(
        tests.lines().count(),
        1 + 2 * 8,
        "8 trials at 2 test points"
    );
    straight_model
}

#[test]
fn rows_written_after_the_last_checkpoint_are_dropped_on_resume() {
    let dir = fresh_dir("killed");
    let mut quiet = |_: Progress| {};
    let mut trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 3).expect("start");
    trainer.run(Some(40), &mut quiet).expect("run");
    drop(trainer);
    // A run killed after appending rows but before replacing the checkpoint.
    let metrics = dir.join("metrics.csv");
    let mut text = read(&dir, "metrics.csv");
    text.push_str("60,0,0,0,0,0,0,0,0\n");
    std::fs::write(&metrics, text).expect("write");
    let trainer = Trainer::resume(&dir).expect("resume");
    assert_eq!(trainer.iteration(), 40);
    assert!(
        !read(&dir, "metrics.csv").contains("\n60,"),
        "the row past the checkpoint must go"
    );
}

#[test]
fn a_new_run_refuses_an_existing_run_directory() {
    let dir = fresh_dir("exists");
    let config = ExperimentConfig::tiny();
    Trainer::start(&dir, config.clone().check().expect("valid"), 1).expect("start");
    let err = Trainer::start(&dir, config.check().expect("valid"), 1)
        .expect_err("second start must fail");
    assert!(err.to_string().contains("already holds a run"), "{err}");
}

#[test]
fn every_test_point_keeps_a_snapshot_of_the_dictionaries() {
    let dir = fresh_dir("snapshots");
    let config = ExperimentConfig::tiny();
    let mut quiet = |_: Progress| {};
    let mut trainer =
        Trainer::start(&dir, config.clone().check().expect("valid"), 5).expect("start");
    trainer.run(None, &mut quiet).expect("run");
    let tested = trainer.test_iterations();
    drop(trainer);

    let run = aec_experiment::run_data::TrainedRun::open(&dir).expect("open");
    let snapshots = run.dictionary_snapshots().expect("snapshots");
    let iterations: Vec<u64> = snapshots.iter().map(|s| s.iteration).collect();
    assert_eq!(iterations, tested);
    let dictionaries = |model: &aec_experiment::Model| -> Vec<Vec<f32>> {
        model
            .coders
            .iter()
            .map(|c| c.dictionary().as_slice().to_vec())
            .collect()
    };
    let initial = aec_experiment::Model::new(&config.check().expect("valid"), 5).expect("model");
    assert_eq!(snapshots[0].dictionaries, dictionaries(&initial));
    let last = snapshots.last().expect("a snapshot");
    assert_eq!(last.dictionaries, dictionaries(&run.state.model));
    assert_ne!(
        snapshots[0].dictionaries, last.dictionaries,
        "the coders learned"
    );

    // A damaged snapshot is an error naming the file; a missing one leaves its test point out.
    let first = run.dir.dictionary_snapshot(&config.scales[0].name, 0);
    std::fs::write(&first, b"not npy").expect("write");
    let err = run.dictionary_snapshots().unwrap_err().to_string();
    assert!(err.contains(&first.display().to_string()), "{err}");
    std::fs::remove_file(&first).expect("remove");
    let left: Vec<u64> = run
        .dictionary_snapshots()
        .expect("snapshots")
        .iter()
        .map(|s| s.iteration)
        .collect();
    assert_eq!(left, tested[1..]);
}

/// Every file of a run directory under `dir` (relative path, CRC-32 of its bytes), sorted.
fn file_digests(dir: &Path) -> Vec<(String, u32)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, u32)>) {
        for entry in std::fs::read_dir(dir).expect("read_dir") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let name = path
                    .strip_prefix(root)
                    .expect("inside")
                    .display()
                    .to_string();
                out.push((name, crc32fast::hash(&std::fs::read(&path).expect("read"))));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

#[test]
fn zz_print_digests() {
    let dir = fresh_dir("digest");
    let mut quiet = |_: Progress| {};
    let mut trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 7).expect("start");
    trainer.run(None, &mut quiet).expect("run");
    drop(trainer);
    for (name, crc) in file_digests(&dir) {
        eprintln!("DIGEST {name} {crc:#010x}");
    }
}
