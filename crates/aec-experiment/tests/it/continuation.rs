//! Continued training (issue 30, the recovery experiment of Klimmasch et al. 2021): a continued
//! run starts from its source's final model, records where it came from, resumes exactly like
//! any run, refuses keys that shape the model, with `dictionary.frozen` leaves the
//! dictionaries as they were, and with `training.fresh_learner` keeps only them.

use std::path::PathBuf;

use aec_experiment::ExperimentConfig;
use aec_experiment::continuation::{self, continuation_config};
use aec_experiment::run_data::RunResults;
use aec_experiment::training::{Progress, Trainer};

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-continue-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn quiet(_: Progress) {}

fn model_bytes(trainer: &Trainer) -> Vec<u8> {
    bincode::serde::encode_to_vec(trainer.agent().model(), bincode::config::standard())
        .expect("encode")
}

fn dictionaries(trainer: &Trainer) -> Vec<Vec<u32>> {
    trainer
        .agent()
        .model()
        .coders
        .iter()
        .map(|c| {
            c.dictionary()
                .as_slice()
                .iter()
                .map(|x| x.to_bits())
                .collect()
        })
        .collect()
}

/// A finished tiny source run (seed 3).
fn source(name: &str) -> (PathBuf, Vec<u8>) {
    let dir = fresh_dir(&format!("{name}-source"));
    let mut trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 3).expect("start");
    trainer.run(None, &mut quiet).expect("train");
    let model = model_bytes(&trainer);
    (dir, model)
}

fn overrides(text: &str) -> toml::Table {
    toml::from_str(text).expect("toml")
}

#[test]
fn a_continued_run_starts_from_the_source_model_and_resumes_exactly() {
    let (src, source_model) = source("exact");
    let base = ExperimentConfig::tiny().check().expect("valid");
    let config = continuation_config(
        &base,
        &overrides("[training]\niterations = 120\n[world.optics.right]\nblur_sigma_x_px = 3.0\n"),
        "test",
    )
    .expect("allowed keys");

    // Before any continued training the model is the source's (the first test point tests it).
    let straight = fresh_dir("exact-straight");
    let mut trainer = Trainer::continue_from(&src, &straight, config.clone(), 3).expect("start");
    assert_eq!(trainer.iteration(), 0);
    assert!(
        model_bytes(&trainer) == source_model,
        "not the source's model"
    );
    trainer.run(None, &mut quiet).expect("run");
    let straight_model = model_bytes(&trainer);
    assert!(
        straight_model != source_model,
        "continued training changed nothing"
    );
    let record = continuation::read_record(&straight)
        .expect("read")
        .expect("continued_from.json");
    assert_eq!(record.source_iteration, 160);
    assert_eq!(
        record.source,
        std::path::absolute(&src).expect("absolute"),
        "the source's path"
    );

    // Stopped half-way and resumed: the same model and files as straight through.
    let split = fresh_dir("exact-split");
    let mut first = Trainer::continue_from(&src, &split, config, 3).expect("start");
    first.run(Some(40), &mut quiet).expect("first part");
    drop(first);
    let mut second = Trainer::resume(&split).expect("resume");
    assert_eq!(second.iteration(), 40);
    second.run(None, &mut quiet).expect("second part");
    assert!(
        model_bytes(&second) == straight_model,
        "models differ after resume"
    );
    for file in ["metrics.csv", "tests.csv", "continued_from.json"] {
        assert_eq!(
            std::fs::read(straight.join(file)).expect("read"),
            std::fs::read(split.join(file)).expect("read"),
            "{file} differs after resume"
        );
    }
    let results = RunResults::open(&split).expect("a continued run reads as a run");
    assert_eq!(results.tests.iterations(), vec![0, 120]);
    for dir in [&src, &straight, &split] {
        std::fs::remove_dir_all(dir).ok();
    }
}

/// In the source's own world the continued run's first test point is the source's last: the
/// same model, the same trials.
#[test]
fn the_first_test_point_of_an_unchanged_continuation_is_the_sources_last() {
    let (src, _) = source("same");
    let config = continuation_config(
        &ExperimentConfig::tiny().check().expect("valid"),
        &overrides("[training]\niterations = 40\n"),
        "test",
    )
    .expect("config");
    let out = fresh_dir("same-out");
    Trainer::continue_from(&src, &out, config, 3)
        .expect("start")
        .run(None, &mut quiet)
        .expect("run");
    let source = RunResults::open(&src).expect("source");
    let continued = RunResults::open(&out).expect("continued");
    // The rows name their run's iteration (0 here, 160 in the source); the rest is equal.
    let mut first = continued.tests.at(0);
    first.iter_mut().for_each(|row| row.iteration = 160);
    assert_eq!(first, source.tests.last());
    std::fs::remove_dir_all(&src).ok();
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn frozen_dictionaries_stay_as_the_source_left_them_while_the_learner_learns() {
    let (src, _) = source("frozen");
    let config = continuation_config(
        &ExperimentConfig::tiny().check().expect("valid"),
        &overrides("[training]\niterations = 80\n[dictionary]\nfrozen = true\n"),
        "test",
    )
    .expect("config");
    let out = fresh_dir("frozen-out");
    let mut trainer = Trainer::continue_from(&src, &out, config, 3).expect("start");
    let (before, policy_before) = (dictionaries(&trainer), model_bytes(&trainer));
    trainer.run(None, &mut quiet).expect("run");
    assert_eq!(dictionaries(&trainer), before, "a frozen dictionary moved");
    assert!(model_bytes(&trainer) != policy_before, "nothing learned");
    std::fs::remove_dir_all(&src).ok();
    std::fs::remove_dir_all(&out).ok();
}

/// `training.fresh_learner`: the source's dictionaries and a new learner, the one a new run of
/// the same configuration and seed starts with; resumed, it stays that run.
#[test]
fn a_fresh_learner_keeps_the_dictionaries_and_draws_the_learner_of_a_new_run() {
    use aec_experiment::agent::Model;
    let (src, _) = source("fresh");
    let config = continuation_config(
        &ExperimentConfig::tiny().check().expect("valid"),
        &overrides("[training]\niterations = 80\nfresh_learner = true\n"),
        "test",
    )
    .expect("config");
    let policy_bytes = |model: &Model| {
        bincode::serde::encode_to_vec(&model.policy, bincode::config::standard()).expect("encode")
    };
    let out = fresh_dir("fresh-out");
    let trainer = Trainer::continue_from(&src, &out, config.clone(), 3).expect("start");
    let source = Trainer::resume(&src).expect("source");
    assert_eq!(
        dictionaries(&trainer),
        dictionaries(&source),
        "not the source's dictionaries"
    );
    let new = Model::new(&config, 3).expect("new model");
    assert!(
        policy_bytes(trainer.agent().model()) == policy_bytes(&new),
        "not a new run's learner"
    );
    assert!(
        policy_bytes(trainer.agent().model()) != policy_bytes(source.agent().model()),
        "the source's learner"
    );
    drop(source);
    // Killed before its first checkpoint, it starts again with the same new learner.
    drop(trainer);
    let again = Trainer::resume(&out).expect("restart");
    assert!(policy_bytes(again.agent().model()) == policy_bytes(&new));
    std::fs::remove_dir_all(&src).ok();
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn keys_that_shape_the_model_are_refused_naming_the_key() {
    let base = ExperimentConfig::tiny().check().expect("valid");
    for (text, key) in [
        ("[agent]\njoints = [\"vergence\"]\n", "agent.joints"),
        ("[learner]\nupdate_delay = 3\n", "learner.update_delay"),
        (
            "[actions]\nvergence = [-1.0, 0.0, 1.0]\n",
            "actions.vergence",
        ),
        (
            "[agent]\nfeature_centering = 0.0\n",
            "agent.feature_centering",
        ),
    ] {
        let message = match continuation_config(&base, &overrides(text), "over.toml") {
            Ok(_) => panic!("{text}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(message.contains(key), "{text}: {message}");
    }
    // A source without a checkpoint (nothing trained yet) is refused, naming it.
    let empty = fresh_dir("no-source");
    std::fs::create_dir_all(&empty).expect("dir");
    let out = fresh_dir("no-source-out");
    let Err(err) = Trainer::continue_from(&empty, &out, base, 1) else {
        panic!("continued from nothing");
    };
    assert!(err.to_string().contains(&*empty.to_string_lossy()), "{err}");
    assert!(
        !out.exists(),
        "a refused continuation left {}",
        out.display()
    );
    std::fs::remove_dir_all(&empty).ok();
}
