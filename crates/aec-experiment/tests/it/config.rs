//! Configuration files: defaults are the paper's, bad keys and values are typed errors that name
//! the key, and the shipped presets are valid.

use aec_experiment::{ConfigError, ExperimentConfig};

#[test]
fn the_default_is_the_paper_and_survives_a_round_trip() {
    let config = ExperimentConfig::default();
    assert_eq!(config.training.iterations, 500_000);
    assert_eq!(config.training.interval, 40);
    assert_eq!(config.textures.train, 100);
    assert_eq!(config.textures.test, 50);
    assert_eq!(config.scales.len(), 2);
    assert_eq!(config.scales[0].atoms, 600);
    assert_eq!(config.actions.vergence.len(), 13);
    let text = config.to_toml().expect("to toml");
    assert_eq!(
        ExperimentConfig::from_toml(&text, "round trip")
            .expect("parse")
            .into_config(),
        config
    );
    assert_eq!(
        ExperimentConfig::from_toml("", "empty")
            .expect("parse")
            .into_config(),
        config
    );
}

#[test]
fn an_unknown_key_is_an_error_naming_it() {
    let err = ExperimentConfig::from_toml("[training]\niteratoins = 5\n", "test").unwrap_err();
    assert!(matches!(err, ConfigError::Parse { .. }), "{err}");
    assert!(err.to_string().contains("iteratoins"), "{err}");
}

#[test]
fn out_of_range_values_are_errors_naming_the_key() {
    let cases = [
        ("[learner]\ncritic_rate = -1.0\n", "learner"),
        (
            "[training]\nmetrics_window = 30\n",
            "training.metrics_window",
        ),
        (
            "[[scales]]\nname = \"big\"\nwindow = 512\nreductions = 0\npatch = 8\nstride = 4\natoms = 10\n",
            "scales[0]",
        ),
        ("[sparse]\natoms_per_patch = 0\n", "sparse"),
        ("[world.rig]\nbaseline = -0.1\n", "world"),
        ("[agent]\njoints = [\"pan\", \"pan\"]\n", "agent.joints"),
        ("[actions]\npan = []\n", "actions.pan"),
        (
            "[agent]\nfeature_centering = 1.5\n",
            "agent.feature_centering",
        ),
        ("[learner]\nactor_decay = -0.5\n", "learner"),
        (
            "[agent]\nactor_delays = { tilt = 5000 }\n",
            "agent.actor_delays.tilt",
        ),
        (
            "[training]\nlearner_annealing = { start = 500000, final_scale = 0.1 }\n",
            "training.learner_annealing.start",
        ),
        (
            "[training]\nlearner_annealing = { start = 1000, final_scale = 0.0 }\n",
            "training.learner_annealing.final_scale",
        ),
        (
            "[training]\nlearner_annealing = { start = 1000, final_scale = 1.5 }\n",
            "training.learner_annealing.final_scale",
        ),
    ];
    for (text, key) in cases {
        match ExperimentConfig::from_toml(text, "test") {
            Err(ConfigError::Invalid { key: k, .. }) => {
                assert!(k.starts_with(key), "{text}: key {k}, want {key}")
            }
            other => panic!("{text}: expected an invalid-value error for {key}, got {other:?}"),
        }
    }
}

#[test]
fn a_bad_section_keeps_the_crates_own_error() {
    use aec_experiment::error::InvalidValue;
    use std::error::Error as _;
    let reason = |text: &str| match ExperimentConfig::from_toml(text, "test") {
        Err(ConfigError::Invalid { key, reason }) => (key, reason),
        other => panic!("{text}: expected an invalid value, got {other:?}"),
    };
    let (key, r) = reason("[sparse]\natoms_per_patch = 0\n");
    assert_eq!(key, "sparse");
    assert!(matches!(
        r,
        InvalidValue::Sparse(aec_sparse::SparseCoderParamsError::ZeroAtomsPerPatch)
    ));
    let (key, r) = reason("[learner]\ndiscount = 1.5\n");
    assert_eq!(key, "learner");
    assert!(matches!(r, InvalidValue::Learner(_)), "{r:?}");
    let (key, r) = reason("[training]\ninterval = 0\n");
    assert_eq!(key, "training.interval");
    assert!(matches!(r, InvalidValue::Rule(_)), "{r:?}");
    // The crate's error is the source: the message says the key, then the reason once.
    let err = ExperimentConfig::from_toml("[sparse]\natoms_per_patch = 0\n", "t").unwrap_err();
    let source = err.source().expect("a source").to_string();
    assert!(err.to_string().ends_with(&source), "{err} / {source}");
}

#[test]
fn every_shipped_preset_is_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("configs/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            ExperimentConfig::load(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                .into_config();
            seen += 1;
        }
    }
    assert!(seen >= 2, "expected the presets in {}", dir.display());
}

/// The schedule: the configured rates up to `start`, then a straight line to `final_scale` at
/// the last iteration.
#[test]
fn learner_annealing_is_linear_after_its_start() {
    let annealing = aec_experiment::config::LearnerAnnealing {
        start: 100,
        final_scale: 0.1,
    };
    for (iteration, want) in [(0, 1.0), (100, 1.0), (150, 0.55), (200, 0.1), (250, 0.1)] {
        let got = annealing.scale_at(iteration, 200);
        assert!(
            (got - want).abs() < 1e-12,
            "{iteration}: {got}, want {want}"
        );
    }
}

#[test]
fn an_empty_texture_folder_is_the_procedural_textures() {
    // A layer can switch an image folder back to the procedural textures (e.g. an evaluation
    // of a photograph-trained agent on the procedural test textures).
    let mut base = ExperimentConfig::default();
    base.textures.folder = Some("/some/images".into());
    let mut table = base.to_table().expect("table");
    let over: toml::Table = toml::from_str("[textures]\nfolder = \"\"\n").expect("toml");
    aec_experiment::config::merge_layer(&mut table, &over);
    let config = ExperimentConfig::from_table(table, "layers")
        .expect("valid")
        .into_config();
    assert_eq!(config.textures.folder, None);
    let direct = ExperimentConfig::from_toml("[textures]\nfolder = \"\"\n", "t")
        .expect("valid")
        .into_config();
    assert_eq!(direct, ExperimentConfig::default());
}

/// `[world.optics]`: a bad value is an error whose message names the key, a config that keeps
/// the defaults writes no optics (so a default run's `config.toml`, and the identity its
/// checkpoint holds, are what they were before the optics existed), and one that sets them
/// round-trips.
#[test]
fn optics_keys_are_checked_and_stay_out_of_a_default_config() {
    for (text, key) in [
        (
            "[world.optics.right]\nblur_sigma_y_px = -1.0\n",
            "optics.right.blur_sigma_y_px",
        ),
        (
            "[world.optics.left]\nblur_probability = 1.5\n",
            "optics.left.blur_probability",
        ),
        (
            "[world.optics.right]\nmagnification = 0.0\n",
            "optics.right.magnification",
        ),
        (
            "[world.optics.right]\ninward_deg = 60.0\n",
            "optics.right.inward_deg",
        ),
        (
            "[world.optics]\nschedule = \"alternating\"\n[world.optics.left]\nblur_probability = 0.5\n",
            "optics.left.blur_probability",
        ),
    ] {
        match ExperimentConfig::from_toml(text, "test") {
            Err(err @ ConfigError::Invalid { .. }) => {
                assert!(err.to_string().contains(key), "{text}: {err}");
            }
            other => panic!("{text}: expected an invalid value naming {key}, got {other:?}"),
        }
    }
    let err = ExperimentConfig::from_toml("[world.optics.right]\nblur_sigma = 3.0\n", "test")
        .unwrap_err();
    assert!(matches!(err, ConfigError::Parse { .. }), "{err}");
    assert!(
        !ExperimentConfig::default()
            .to_toml()
            .expect("toml")
            .contains("optics")
    );
    let paper = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper.toml");
    let paper = ExperimentConfig::load(&paper)
        .expect("paper.toml")
        .into_config();
    assert_eq!(
        paper.world.optics,
        Default::default(),
        "paper.toml lists the defaults"
    );
    let text = "[world.optics]\nschedule = \"alternating\"\nin_testing = true\n\
                [world.optics.right]\nblur_sigma_x_px = 33.0\nblur_sigma_y_px = 33.0\n\
                inward_deg = 10.0\nmagnification = 1.25\n";
    let config = ExperimentConfig::from_toml(text, "test")
        .expect("valid")
        .into_config();
    assert_eq!(config.world.optics.right.blur_sigma_x_px, 33.0);
    let again = ExperimentConfig::from_toml(&config.to_toml().expect("toml"), "again")
        .expect("parse")
        .into_config();
    assert_eq!(again, config);
}

/// The test trials see the optics only with `world.optics.in_testing`; training always does.
#[test]
fn the_testing_key_decides_whether_test_trials_see_the_optics() {
    use aec_experiment::environment::{EnvironmentFactory, IcubFactory};
    use std::sync::Arc;
    let texture = Arc::new(aec_render::Texture::checkerboard(64, 64, 8).expect("texture"));
    for in_testing in [false, true] {
        let mut config = ExperimentConfig::tiny();
        config.world.optics.right.inward_deg = 10.0;
        config.world.optics.in_testing = in_testing;
        let factory = IcubFactory::new(&config.check().expect("valid"));
        let train = factory
            .training(1, Arc::clone(&texture), &texture)
            .expect("training world");
        let test = factory
            .test_trial(0, Arc::clone(&texture), &texture)
            .expect("test world");
        assert!(train.world().optics().is_active());
        assert_eq!(test.world().optics().is_active(), in_testing);
    }
}

/// Counting a protocol's trials gives the number of trials it draws, for every shape of the
/// protocol: fractions, textures, and the `max_textures` cap.
#[test]
fn the_trial_count_is_the_number_of_trials_drawn() {
    for (fractions, max_textures, textures) in [
        (vec![0.0, 0.5, 1.0], None, 10),
        (vec![1.0], Some(3), 10),
        (vec![0.25, 0.75], Some(20), 4),
        (vec![0.0], None, 0),
    ] {
        let mut config = ExperimentConfig::default();
        config.testing.velocity_fractions = fractions;
        config.testing.max_textures = max_textures;
        let config = config.check().expect("valid");
        assert_eq!(
            aec_experiment::testing::trial_count(&config, textures),
            aec_experiment::testing::test_trials(&config, textures).len(),
            "{:?}",
            config.config().testing
        );
    }
}

#[test]
fn assignments_change_dotted_keys_in_order_and_presets_are_named() {
    let layer = aec_experiment::config::assignment_layer("world.optics.right.inward_deg = 3")
        .expect("layer");
    assert_eq!(
        layer["world"]["optics"]["right"]["inward_deg"].as_integer(),
        Some(3)
    );
    // A bare word is a string (a TOML string would need quotes on a command line).
    let layer = aec_experiment::config::assignment_layer("agent.policy=random").expect("layer");
    assert_eq!(layer["agent"]["policy"].as_str(), Some("random"));
    for bad in ["training.iterations", "=3", "a..b=1", ".a=1"] {
        let err = aec_experiment::config::assignment_layer(bad).unwrap_err();
        assert!(
            matches!(err, ConfigError::Assignment { .. }),
            "{bad}: {err}"
        );
        assert!(
            err.to_string().contains(bad),
            "the error quotes `{bad}`: {err}"
        );
    }

    let tiny = ExperimentConfig::preset("tiny").expect("tiny");
    assert_eq!(tiny, ExperimentConfig::tiny());
    assert_eq!(
        ExperimentConfig::preset("paper").expect("paper"),
        ExperimentConfig::default()
    );
    let err = ExperimentConfig::preset("huge").unwrap_err();
    assert!(
        matches!(&err, ConfigError::UnknownPreset { name } if name == "huge"),
        "{err}"
    );
    assert!(err.to_string().contains("paper, tiny"), "{err}");

    // Later assignments win; the result is checked.
    let changed = tiny
        .with_assignments(
            &["training.iterations=400", "training.iterations=1200"],
            "test",
        )
        .expect("valid");
    assert_eq!(changed.config().training.iterations, 1200);
    let err = tiny
        .with_assignments(&["training.interval=0"], "test")
        .unwrap_err();
    assert!(err.to_string().contains("training.interval"), "{err}");
    let err = tiny
        .with_assignments(&["training.iterationz=5"], "test")
        .unwrap_err();
    assert!(matches!(err, ConfigError::Parse { .. }), "{err}");
}
