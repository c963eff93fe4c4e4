//! Studies: the repository's study files load and resolve as the paper's experiments, bad study
//! files name the file, the condition and the key, members run idempotently, and a test-only
//! member of an unchanged world reproduces its trained member's last test point.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use aec_experiment::config::ExperimentConfig;
use aec_experiment::evaluation::{self, EvaluationEnd};
use aec_experiment::run_data::RunResults;
use aec_experiment::study::{MemberEnd, MemberKind, MemberState, Study, StudyError, StudyOptions};

fn studies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Writes a study file into `dir` (presets resolve against the repository's `configs/`).
fn study_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        text.replace("CONFIGS", configs.to_str().expect("utf-8")),
    )
    .expect("write");
    path
}

#[test]
fn every_study_of_the_repository_loads_with_checked_members() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(studies()).expect("studies/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let study = Study::load(&path, &StudyOptions::default())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!study.members.is_empty(), "{}", path.display());
            names.push(study.name);
        }
    }
    names.sort();
    for expected in [
        "paper-all",
        "paper-figure3a",
        "paper-figure5a",
        "paper-figure5b",
        "paper-figure8",
        "paper-noise-init",
        "paper-slant-tilt",
        "paper-sphere",
        "paper-widths",
        "smoke",
    ] {
        assert!(
            names.iter().any(|n| n == expected),
            "no studies/{expected}.toml"
        );
    }
}

/// The recovery conditions of the rearing studies train MD's model on with normal input. A
/// continued condition's keys are laid on its source's configuration, so each must take MD's
/// blur off itself: the first recovery runs did not and trained on under MD.
#[test]
fn the_rearing_recovery_conditions_train_on_with_normal_input() {
    for file in ["rearing.toml", "rearing-vergence-only.toml"] {
        let study = Study::load(&studies().join(file), &StudyOptions::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        let optics = |condition: &str| {
            study
                .members
                .iter()
                .find(|m| m.condition == condition)
                .map(|m| m.config.config().world.optics.clone())
                .unwrap_or_else(|| panic!("{file}: no condition {condition}"))
        };
        let (normal, md) = (optics("normal"), optics("MD"));
        assert_ne!(normal, md);
        let mut recovery = 0;
        for m in &study.members {
            if !m.condition.starts_with("MD-then-normal") {
                continue;
            }
            assert!(matches!(m.kind, MemberKind::Continue { ref source } if source == "MD"));
            let mut seen = m.config.config().world.optics.clone();
            seen.right.contrast = 1.0; // the contrast variant's one change
            assert_eq!(seen, normal, "{file}: {} {}", m.condition, m.seed);
            recovery += 1;
        }
        assert_eq!(recovery, 4 * 3, "{file}: 4 recovery conditions x 3 seeds");
    }
}

/// `aec study run --only`: patterns pick members by `condition/seed-n`, and a continued or
/// test-only member brings the member it starts from; a pattern that matches nothing is an
/// error naming it.
#[test]
fn a_selection_of_members_brings_the_members_they_start_from() {
    let study = Study::load(
        &studies().join("rearing-vergence-only.toml"),
        &StudyOptions::default(),
    )
    .expect("load");
    let ids = |patterns: &[&str]| -> Vec<String> {
        let patterns: Vec<String> = patterns.iter().map(|p| (*p).to_owned()).collect();
        let mut ids: Vec<String> = study
            .select(&patterns)
            .expect("matches")
            .iter()
            .map(|m| m.id())
            .collect();
        ids.sort();
        ids
    };
    assert_eq!(
        ids(&["MD-then-normal*/seed-2"]),
        [
            "MD-then-normal-contrast/seed-2",
            "MD-then-normal-fresh-learner/seed-2",
            "MD-then-normal-frozen/seed-2",
            "MD-then-normal/seed-2",
            "MD/seed-2",
        ]
    );
    assert_eq!(
        ids(&["strabismus-10/seed-3", "aniseikonia-2*/seed-1"]),
        ["aniseikonia-25/seed-1", "strabismus-10/seed-3"]
    );
    assert_eq!(ids(&["normal-aniseikonia-*/seed-3"]).len(), 6 + 1);
    assert!(ids(&["normal-aniseikonia-*/seed-3"]).contains(&"normal/seed-3".to_owned()));
    assert_eq!(ids(&["*"]).len(), study.members.len());
    assert_eq!(
        ids(&["normal/*"]),
        ["normal/seed-1", "normal/seed-2", "normal/seed-3"]
    );
    for bad in ["normal/seed-4", "normal", "*/seed-9"] {
        match study.select(&[bad.to_owned()]) {
            Err(e @ StudyError::NoMatchingMember { .. }) => {
                assert!(e.to_string().contains(bad), "{e}");
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
}

/// The investigations' files (`lab/`) are run by hand, not by CI: every study file there (one
/// with `[[conditions]]`) must still load as a study and every other TOML file as a
/// configuration, so that a renamed or removed key shows here and not months later.
#[test]
fn every_study_and_config_of_the_lab_loads() {
    let mut files = Vec::new();
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("../../lab")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).expect("lab/") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "toml") {
                files.push(path);
            }
        }
    }
    files.sort();
    let (mut studies, mut configs) = (0, 0);
    for path in &files {
        let text = std::fs::read_to_string(path).expect("read");
        let table: toml::Table = text
            .parse()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if table.contains_key("conditions") {
            let study = Study::load(path, &StudyOptions::default())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!study.members.is_empty(), "{}", path.display());
            studies += 1;
        } else {
            ExperimentConfig::load(path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                .into_config();
            configs += 1;
        }
    }
    // lab/rf-investigation's study; the vergence-only variants, the photographs' trainings and
    // evaluation sets.
    assert!(
        studies >= 1 && configs >= 20,
        "{studies} studies and {configs} configurations in lab/"
    );
}

#[test]
fn paper_all_is_the_union_of_the_paper_studies_without_duplicates() {
    let all = Study::load(&studies().join("paper-all.toml"), &StudyOptions::default())
        .expect("paper-all");
    let mut ids: Vec<String> = all.members.iter().map(|m| m.id()).collect();
    let n = ids.len();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), n, "a member twice");
    // STD: 10 seeds (Figure 5A and the slant/tilt comparison), shared by every section.
    assert_eq!(all.condition_members("STD").len(), 10);
    let mut expected = 0;
    for part in std::fs::read_dir(studies()).expect("studies/") {
        let path = part.expect("entry").path();
        let stem = path
            .file_stem()
            .expect("stem")
            .to_string_lossy()
            .into_owned();
        let is_study = path.extension().is_some_and(|e| e == "toml");
        if !is_study || !stem.starts_with("paper-") || stem == "paper-all" {
            continue;
        }
        let study = Study::load(&path, &StudyOptions::default()).expect("load");
        for m in &study.members {
            let twin = all
                .member(&m.id())
                .unwrap_or_else(|| panic!("{} missing", m.id()));
            assert_eq!(twin, m, "{} differs in paper-all", m.id());
        }
        expected += study.sections.len();
    }
    assert_eq!(all.sections.len(), expected);
    // Figure 5B's K = 600 is the standard agent itself; the ablations change what they say.
    let std = all.condition_members("STD")[0].config.config();
    assert_eq!(std.scales[0].atoms, 600);
    let nfs = all.condition_members("NFS")[0].config.config();
    assert_eq!(nfs.scales.len(), 1);
    assert_eq!(std.changed_keys(nfs).expect("diff"), vec!["scales"]);
    let sphere = all.condition_members("sphere")[0];
    assert_eq!(
        sphere.kind,
        MemberKind::Evaluate {
            source: "STD".into()
        }
    );
    assert_eq!(
        std.changed_keys(sphere.config.config()).expect("diff"),
        vec![
            "world.stimulus.shape.diameter",
            "world.stimulus.shape.kind",
            "world.stimulus.shape.width"
        ]
    );
}

#[test]
fn the_short_form_sets_length_seeds_and_keys_of_every_member() {
    let mut options = StudyOptions {
        length: Some(100_000),
        seeds: Some(2),
        ..StudyOptions::default()
    };
    options.set_key("textures.test=10").expect("set");
    options.set_key("training.test_points = 2").expect("set");
    let study = Study::load(&studies().join("paper-widths.toml"), &options).expect("load");
    assert_eq!(study.members.len(), 4 * 2);
    for m in &study.members {
        assert!(m.seed <= 2);
        assert_eq!(m.config.config().textures.test, 10, "{}", m.id());
        assert_eq!(m.config.config().training.iterations, 100_000);
        assert_eq!(m.config.config().training.test_points, 2);
    }
    for bad in ["textures.test", "=3", "a..b=1"] {
        let err = StudyOptions::default().set_key(bad).unwrap_err();
        assert!(matches!(err, StudyError::Option { .. }), "{bad}: {err}");
    }
    // A length that is no whole number of intervals names the condition and the key.
    let options = StudyOptions {
        length: Some(1001),
        ..StudyOptions::default()
    };
    let err = Study::load(&studies().join("paper-figure8.toml"), &options).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("condition `STD`") && text.contains("training.iterations"),
        "{text}"
    );
}

#[test]
fn bad_study_files_name_the_file_the_condition_and_the_key() {
    let dir = scratch("bad");
    let cases: [(&str, &str, &[&str]); 11] = [
        (
            "unknown",
            "seeds = 2\nbogus = 1\n[[conditions]]\nname = \"A\"\n",
            &["unknown.toml", "bogus"],
        ),
        ("empty", "seeds = 2\n", &["empty.toml", "no [[conditions]]"]),
        (
            "preset",
            "[[conditions]]\nname = \"A\"\npresets = [\"CONFIGS/nope.toml\"]\n",
            &["condition `A`", "nope.toml"],
        ),
        (
            "key",
            "[[conditions]]\nname = \"A\"\nconfig = { learner = { discount = 7.0 } }\n",
            &["condition `A`", "learner"],
        ),
        (
            "evaluate_scales",
            "[[conditions]]\nname = \"A\"\n[[conditions]]\nname = \"B\"\nevaluate = \"A\"\npresets = [\"CONFIGS/nfs.toml\"]\n",
            &["condition `B`", "scales", "may change"],
        ),
        (
            "evaluate_source",
            "[[conditions]]\nname = \"B\"\nevaluate = \"A\"\n",
            &["condition `B`", "names no trained condition"],
        ),
        (
            "continue_scales",
            "[[conditions]]\nname = \"A\"\n[[conditions]]\nname = \"B\"\ncontinue = \"A\"\npresets = [\"CONFIGS/nfs.toml\"]\n",
            &["condition `B`", "scales", "may change"],
        ),
        (
            "continue_source",
            "[[conditions]]\nname = \"B\"\ncontinue = \"A\"\n",
            &[
                "condition `B`",
                "continue = \"A\"",
                "names no trained condition",
            ],
        ),
        (
            "continue_and_evaluate",
            "[[conditions]]\nname = \"A\"\n[[conditions]]\nname = \"B\"\ncontinue = \"A\"\nevaluate = \"A\"\n",
            &["condition `B`", "exclude each other"],
        ),
        (
            "name",
            "[[conditions]]\nname = \"../up\"\n",
            &["condition `../up`", "directory name"],
        ),
        (
            "twice",
            "[[conditions]]\nname = \"A\"\n[[conditions]]\nname = \"A\"\n",
            &["condition `A`", "twice"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = study_file(&dir, name, text);
        let err = Study::load(&path, &StudyOptions::default()).unwrap_err();
        let message = err.to_string();
        for needle in needles {
            assert!(
                message.contains(needle),
                "{name}: {message:?} lacks {needle:?}"
            );
        }
    }
    // An include cycle, and one condition name for two experiments.
    study_file(&dir, "loop_a", "include = [\"loop_b.toml\"]\n");
    study_file(&dir, "loop_b", "include = [\"loop_a.toml\"]\n");
    let err = Study::load(&dir.join("loop_a.toml"), &StudyOptions::default()).unwrap_err();
    assert!(err.to_string().contains("cycle"), "{err}");
    study_file(&dir, "one", "[[conditions]]\nname = \"X\"\n");
    study_file(
        &dir,
        "two",
        "[[conditions]]\nname = \"X\"\npresets = [\"CONFIGS/cas.toml\"]\n",
    );
    let both = study_file(&dir, "both", "include = [\"one.toml\", \"two.toml\"]\n");
    let err = Study::load(&both, &StudyOptions::default()).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("defined differently") && message.contains("actions"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn members_run_once_and_a_changed_study_is_refused() {
    let dir = scratch("run");
    let root = dir.join("out");
    let study = Study::load(&studies().join("smoke.toml"), &StudyOptions::default())
        .expect("smoke")
        .store(&root)
        .expect("store");
    assert_eq!(Study::open(&root).expect("open"), study);
    let flag = Arc::new(AtomicBool::new(false));
    let sphere = study.member("sphere/seed-1").expect("sphere");
    assert_eq!(study.status(&root, sphere).state, MemberState::Blocked);
    assert!(matches!(
        study.run_member(&root, sphere, &flag, &mut |_| {}),
        Err(StudyError::SourceNotFinished { .. })
    ));
    let std1 = study.member("STD/seed-1").expect("STD");
    assert_eq!(study.status(&root, std1).state, MemberState::Waiting);
    let mut tests = 0;
    let end = study
        .run_member(&root, std1, &flag, &mut |p| {
            tests += usize::from(matches!(p, aec_experiment::training::Progress::TestDone(_)));
        })
        .expect("run");
    assert_eq!((end, tests), (MemberEnd::Finished, 2));
    assert_eq!(study.status(&root, std1).state, MemberState::Finished);
    let checkpoint = std::fs::read(std1.dir(&root).join("checkpoint.bin")).expect("checkpoint");
    assert_eq!(
        study
            .run_member(&root, std1, &flag, &mut |_| {})
            .expect("again"),
        MemberEnd::AlreadyFinished
    );
    assert_eq!(
        std::fs::read(std1.dir(&root).join("checkpoint.bin")).expect("read"),
        checkpoint
    );
    assert_eq!(
        study
            .run_member(&root, sphere, &flag, &mut |_| {})
            .expect("sphere"),
        MemberEnd::Finished
    );
    assert_eq!(study.status(&root, sphere).state, MemberState::Finished);

    // The same study with another length cannot be run into the same directory.
    let options = StudyOptions {
        length: Some(200),
        ..StudyOptions::default()
    };
    let changed = Study::load(&studies().join("smoke.toml"), &options).expect("load");
    match changed.store(&root) {
        Err(StudyError::MemberChanged { member, keys, .. }) => {
            assert_eq!(member, "STD/seed-1");
            assert_eq!(keys, vec!["training.iterations"]);
        }
        other => panic!("expected MemberChanged, got {other:?}"),
    }
    // More seeds join the stored study.
    let more = StudyOptions {
        seeds: Some(3),
        ..StudyOptions::default()
    };
    let joined = Study::load(&studies().join("smoke.toml"), &more)
        .expect("load")
        .store(&root)
        .expect("join");
    assert_eq!(joined.members.len(), 9);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_evaluation_of_the_unchanged_world_repeats_the_last_test_point() {
    let dir = scratch("evaluate");
    let root = dir.join("out");
    let study = Study::load(&studies().join("smoke.toml"), &StudyOptions::default())
        .expect("smoke")
        .store(&root)
        .expect("store");
    let flag = Arc::new(AtomicBool::new(false));
    let trained = study.member("CAS/seed-2").expect("CAS");
    study
        .run_member(&root, trained, &flag, &mut |_| {})
        .expect("train");
    let out = dir.join("same-world");
    let config =
        evaluation::evaluation_config(&trained.config, &toml::Table::new(), "no overrides")
            .expect("config");
    let EvaluationEnd::Finished(record) =
        evaluation::evaluate(&trained.dir(&root), config.clone(), &out, &flag).expect("evaluate")
    else {
        panic!("interrupted");
    };
    let run = RunResults::open(&trained.dir(&root)).expect("run");
    let evaluated = RunResults::open(&out).expect("evaluation reads as a run");
    let last = run.tests.last();
    assert_eq!(record.source_iteration, 160);
    assert_eq!(record.trials, last.len());
    assert_eq!(
        evaluated.tests.at(160),
        last,
        "same model, world and trials"
    );
    // Finished: a second call changes nothing; another configuration is refused.
    let before = std::fs::read(out.join("tests.csv")).expect("tests");
    assert!(matches!(
        evaluation::evaluate(&trained.dir(&root), config.clone(), &out, &flag),
        Ok(EvaluationEnd::Finished(_))
    ));
    assert_eq!(std::fs::read(out.join("tests.csv")).expect("tests"), before);
    let mut sphere = config.into_config();
    sphere.world.stimulus.shape =
        toml::from_str::<toml::Table>("shape = { kind = \"sphere\", diameter = 1.5 }")
            .ok()
            .and_then(|t| t.get("shape").cloned())
            .and_then(|v| v.try_into().ok())
            .expect("shape");
    let err = evaluation::evaluate(
        &trained.dir(&root),
        sphere.check().expect("valid"),
        &out,
        &flag,
    )
    .unwrap_err();
    assert!(err.to_string().contains("world.stimulus.shape"), "{err}");
    // Overrides outside the testing conditions are refused, naming the key.
    let overrides: toml::Table = toml::from_str("[sparse]\nlearning_rate = 0.1\n").expect("toml");
    let err = evaluation::evaluation_config(&trained.config, &overrides, "o.toml").unwrap_err();
    assert!(err.to_string().contains("sparse.learning_rate"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 28 item 4: a run copied into a member's directory (another seed, or another
/// condition) is never counted as the finished member: running it names the difference.
#[test]
fn a_foreign_run_in_a_members_directory_is_refused_naming_the_difference() {
    let dir = scratch("foreign");
    let root = dir.join("out");
    let study = Study::load(&studies().join("smoke.toml"), &StudyOptions::default())
        .expect("smoke")
        .store(&root)
        .expect("store");
    let flag = Arc::new(AtomicBool::new(false));
    let std2 = study.member("STD/seed-2").expect("STD 2");
    study
        .run_member(&root, std2, &flag, &mut |_| {})
        .expect("train");
    assert_eq!(study.status(&root, std2).state, MemberState::Finished);
    let copy = |from: &aec_experiment::study::Member, to: &aec_experiment::study::Member| {
        let target = to.dir(&root);
        let _ = std::fs::remove_dir_all(&target);
        std::fs::create_dir_all(&target).expect("dir");
        for entry in std::fs::read_dir(from.dir(&root)).expect("read") {
            let path = entry.expect("entry").path();
            if path.is_file() {
                std::fs::copy(&path, target.join(path.file_name().expect("name"))).expect("copy");
            }
        }
    };
    for (to, difference) in [("STD/seed-1", "its seed is 2"), ("CAS/seed-2", "differs")] {
        let member = study.member(to).expect("member");
        copy(std2, member);
        assert_ne!(
            study.status(&root, member).state,
            MemberState::Finished,
            "{to}"
        );
        let err = study
            .run_member(&root, member, &flag, &mut |_| {})
            .expect_err("a foreign run must be refused");
        assert!(
            matches!(&err, StudyError::MemberForeign { member, .. } if member == to),
            "{err}"
        );
        assert!(err.to_string().contains(difference), "{to}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn too_many_seeds_and_endless_files_are_refused_before_any_work() {
    let dir = scratch("bounds");
    // 100000 seeds: refused by the bound before a member is built (it took minutes of quadratic
    // member building before the message).
    for (name, seeds) in [
        ("count", "seeds = 100000".to_string()),
        (
            "list",
            format!(
                "seeds = [{}]",
                (1..=20_000)
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            ),
        ),
    ] {
        let path = study_file(
            &dir,
            name,
            &format!("{seeds}\n[[conditions]]\nname = \"A\"\n"),
        );
        let start = std::time::Instant::now();
        let err = Study::load(&path, &StudyOptions::default()).unwrap_err();
        assert!(err.to_string().contains("10000"), "{name}: {err}");
        assert!(
            start.elapsed() < std::time::Duration::from_secs(5),
            "{name}: refused after {:?}",
            start.elapsed()
        );
    }
    // The bound itself builds in linear time (10000 members took 2.5 s, 20000 10.5 s before).
    let path = study_file(
        &dir,
        "bound",
        "seeds = 10000\n[[conditions]]\nname = \"A\"\n",
    );
    let start = std::time::Instant::now();
    let study = Study::load(&path, &StudyOptions::default()).expect("10000 members");
    assert_eq!(study.members_of_kind(true).len(), 10_000);
    assert!(
        start.elapsed() < std::time::Duration::from_secs(20),
        "10000 members took {:?}",
        start.elapsed()
    );
    // A device as an included study or a preset is read up to the bound, not without end.
    #[cfg(unix)]
    for (name, text, needle) in [
        ("include", "include = [\"/dev/zero\"]\n", "/dev/zero"),
        (
            "zero_preset",
            "[[conditions]]\nname = \"A\"\npresets = [\"/dev/zero\"]\n",
            "/dev/zero",
        ),
    ] {
        let path = study_file(&dir, name, text);
        let err = Study::load(&path, &StudyOptions::default()).unwrap_err();
        let message = format!("{err:#}");
        assert!(
            message.contains(needle) && message.contains("bytes or more"),
            "{name}: {message}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Issue 30: a `continue = "X"` condition trains on from X's final model of the same seed
/// (waiting until X is finished), with the study's length and its own changes.
#[test]
fn a_continued_condition_trains_on_from_its_sources_model() {
    let dir = scratch("continue");
    let path = study_file(
        &dir,
        "recovery",
        "seeds = 1\n\
         [config]\n\
         training = { iterations = 80, interval = 20, metrics_window = 20, checkpoint_every = 40, test_points = 1 }\n\
         testing = { velocity_fractions = [1.0], iterations = 3 }\n\
         textures = { train = 3, test = 1, size = 128 }\n\
         scales = [\n\
         { name = \"coarse\", window = 128, reductions = 2, patch = 8, stride = 4, atoms = 40 },\n\
         { name = \"fine\", window = 64, reductions = 0, patch = 8, stride = 4, atoms = 40 },\n\
         ]\n\
         [[conditions]]\nname = \"MD\"\nconfig = { world = { optics = { right = { blur_sigma_x_px = 8.0, blur_sigma_y_px = 8.0 } } } }\n\
         [[conditions]]\nname = \"MD-frozen\"\ncontinue = \"MD\"\nconfig = { world = { optics = { right = { blur_sigma_x_px = 0.1, blur_sigma_y_px = 0.1 } } }, dictionary = { frozen = true } }\n",
    );
    let root = dir.join("out");
    let study = Study::load(&path, &StudyOptions::default())
        .expect("load")
        .store(&root)
        .expect("store");
    let md = study.member("MD/seed-1").expect("MD");
    let frozen = study.member("MD-frozen/seed-1").expect("continued");
    assert_eq!(
        frozen.kind,
        MemberKind::Continue {
            source: "MD".into()
        }
    );
    assert!(frozen.trains());
    assert_eq!(frozen.source_id().as_deref(), Some("MD/seed-1"));
    assert!(frozen.config.config().dictionary.frozen);
    assert_eq!(
        frozen.config.config().world.optics.right.blur_sigma_x_px,
        0.1
    );
    assert_eq!(frozen.config.config().training.iterations, 80);
    // The second SLURM array: it starts from a member of the first.
    assert_eq!(study.members_of_kind(false), vec![frozen]);

    let flag = Arc::new(AtomicBool::new(false));
    assert_eq!(study.status(&root, frozen).state, MemberState::Blocked);
    assert!(matches!(
        study.run_member(&root, frozen, &flag, &mut |_| {}),
        Err(StudyError::SourceNotFinished { .. })
    ));
    study.run_member(&root, md, &flag, &mut |_| {}).expect("MD");
    assert_eq!(
        study
            .run_member(&root, frozen, &flag, &mut |_| {})
            .expect("continued"),
        MemberEnd::Finished
    );
    assert_eq!(study.status(&root, frozen).state, MemberState::Finished);
    let record = aec_experiment::continuation::read_record(&frozen.dir(&root))
        .expect("read")
        .expect("continued_from.json");
    assert_eq!(record.source_iteration, 80);
    let results = RunResults::open(&frozen.dir(&root)).expect("a run");
    assert_eq!(results.tests.iterations(), vec![0, 80]);
    let source = RunResults::open(&md.dir(&root)).expect("source");
    // The optics are off at test: the same model on the same trials (rows name their run's
    // iteration, 0 here and 80 in the source).
    let mut first = results.tests.at(0);
    first.iter_mut().for_each(|row| row.iteration = 80);
    assert_eq!(first, source.tests.last());
    std::fs::remove_dir_all(&dir).ok();
}
