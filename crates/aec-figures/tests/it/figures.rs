//! `aec figures` on a tiny synthetic run: every figure is a non-empty PNG of the size its
//! builder asks for, the numbers files are written, and runs can be compared and pooled. (The
//! `.npy` export and the errors of damaged run directories are tested with the core, in
//! `aec-experiment/tests/run_export.rs`.)

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use aec_analysis::GaborFitParams;
use aec_analysis::stats::quantile;
use aec_experiment::ExperimentConfig;
use aec_experiment::run_data::{RunDataError, RunResults, TrainedRun};
use aec_experiment::summary::quartiles;
use aec_experiment::training::Trainer;
use aec_figures::probe::{ProbeParams, TrajectoryParams};
use aec_figures::{
    FigureError, FigureOptions, draw_comparison, draw_run_figures, each_run, pool_by_config,
};

pub(crate) fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-figures-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A run of [`ExperimentConfig::tiny`] (40 atoms per scale, 160 iterations, test points at 0
/// and 160), trained once for all tests of this file.
pub(crate) fn tiny_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = temp("run");
        let mut trainer = Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 3)
            .expect("start");
        trainer.run(None, &mut |_| {}).expect("train");
        dir
    })
}

/// Width, height and number of distinct colours of a PNG.
fn png_stats(path: &Path) -> (u32, u32, usize) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    (img.width(), img.height(), colours.len())
}

fn quick_options() -> FigureOptions {
    FigureOptions {
        fit: GaborFitParams {
            starts: 1,
            max_iterations: 30,
            ..GaborFitParams::default()
        }
        .check()
        .expect("fit options"),
        probe: ProbeParams {
            pan_errors: vec![-4.0, 0.0, 4.0],
            tilt_errors: vec![-4.0, 0.0, 4.0],
            vergence_errors: vec![-2.0, 0.0, 1.0],
            textures: Some(1),
        },
        trajectory: TrajectoryParams {
            speeds: vec![4.0, -4.0],
            vergence_errors: vec![-1.0, 1.0],
            segment: 3,
            ..TrajectoryParams::default()
        },
        reconstruction_texture: 0,
        rearing: Default::default(),
    }
}

#[test]
fn run_figures_are_pngs_of_the_expected_size_with_their_numbers() {
    let run = TrainedRun::open(tiny_run()).expect("open");
    assert_eq!(run.tests.iterations(), vec![0, 160]);
    let out = temp("out");
    let mut stages = Vec::new();
    let files = draw_run_figures(&run, Some(&run), &out, &quick_options(), &mut |p| {
        stages.push(p)
    })
    .expect("figures");
    assert!(stages.len() > 5, "progress reported: {stages:?}");
    let expected = [
        ("figure3a.png", 1000, 650),
        ("entropy.png", 1000, 650),
        ("figure3b.png", 1400, 840),
        ("figure4.png", 1500, 880),
        ("figure5a.png", 1650, 520),
        ("figure6.png", 1860, 560),
        ("reward_landscape.png", 1400, 520),
        ("figure7.png", 1860, 520),
        ("figure9.png", 1749, 540),
        ("figure10.png", 1750, 1120),
        ("binocularity.png", 1600, 540),
        ("orientation-left.png", 1000, 540),
        ("development.png", 1720, 800),
        ("development-joint.png", 1720, 800),
    ];
    for (name, w, h) in expected {
        let path = out.join(name);
        assert!(files.contains(&path), "{name} not reported");
        let (pw, ph, colours) = png_stats(&path);
        assert_eq!((pw, ph), (w, h), "{name} size");
        // Text, axes and data: far more than a blank canvas.
        assert!(colours > 20, "{name} has only {colours} colours");
    }
    for name in [
        "tuning.json",
        "tuning.csv",
        "atoms_coarse_initial.csv",
        "atoms_fine_trained.csv",
        "probes.json",
        "reward_landscape.json",
        "trajectories.json",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let csv = std::fs::read_to_string(out.join("tuning.csv")).expect("tuning.csv");
    // Header + coarse/fine x initial/trained.
    assert_eq!(csv.lines().count(), 5, "{csv}");
    let atoms = std::fs::read_to_string(out.join("atoms_coarse_trained.csv")).expect("atoms");
    assert_eq!(atoms.lines().count(), 1 + 40);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tuning.json")).expect("json"))
            .expect("parse");
    let residual = json["scales"][0]["initial"]["residual_mean"]
        .as_f64()
        .expect("residual_mean");
    // Gabor-initialised atoms are fitted almost exactly even with one start.
    assert!(residual < 0.01, "initial residual mean {residual}");
    // The rearing measures: every atom of a scale is binned or accounted for, in 7 bins.
    for scale in 0..2 {
        for stage in ["initial", "trained"] {
            let r = &json["scales"][scale]["rearing"][stage];
            let count = |v: &serde_json::Value| v.as_u64().expect("count");
            for form in ["binocularity_t", "norm_binocularity_t", "binocularity_prev"] {
                let h = &r[form];
                let counts = h["counts"].as_array().expect("counts");
                assert_eq!(counts.len(), 7, "{form}");
                let all = counts.iter().map(count).sum::<u64>()
                    + count(&h["excluded"])
                    + count(&h["undefined"]);
                assert_eq!(all, 40, "{stage} {form}");
            }
        }
    }
    let pooled = json["orientation_left_pooled"]["trained"]
        .as_array()
        .expect("pooled");
    assert_eq!(pooled.len(), 12);
    let header_columns = atoms.lines().next().expect("header").split(',').count();
    assert!(
        atoms
            .lines()
            .all(|l| l.split(',').count() == header_columns)
    );
    // The snapshots of the two test points are the initial and the trained dictionaries: their
    // summaries over training are those of tuning.json.
    let training = std::fs::read_to_string(out.join("tuning-training.csv")).expect("csv");
    let rows: Vec<Vec<&str>> = training
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2 * 2, "{training}");
    for (row, (iteration, scale, stage)) in rows.iter().zip([
        ("0", 0, "initial"),
        ("0", 1, "initial"),
        ("160", 0, "trained"),
        ("160", 1, "trained"),
    ]) {
        assert_eq!(row[2], iteration);
        let want = json["scales"][scale][stage]["residual_mean"]
            .as_f64()
            .expect("residual_mean");
        let got: f64 = row[4].parse().expect("residual");
        assert_eq!(got, want, "{stage} {scale}");
    }
    let probes: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("probes.json")).expect("json"))
            .expect("parse");
    for probe in probes.as_array().expect("array") {
        // Every column is a distribution over the actions.
        let errors = probe["errors"].as_array().expect("errors").len();
        let p: Vec<f64> = probe["probabilities"]
            .as_array()
            .expect("p")
            .iter()
            .map(|v| v.as_f64().expect("f64"))
            .collect();
        for e in 0..errors {
            let sum: f64 = p.iter().skip(e).step_by(errors).sum();
            assert!((sum - 1.0).abs() < 1e-12, "column {e} sums to {sum}");
        }
    }
}

/// Regression: `--no-joint-fits` drew the joint development figure from no values and failed.
#[test]
fn without_the_joint_fits_there_is_no_joint_figure_and_no_error() {
    let run = TrainedRun::open(tiny_run()).expect("open");
    let out = temp("out-no-joint");
    let mut options = quick_options();
    options.fit = GaborFitParams {
        starts: 1,
        max_iterations: 30,
        joint: false,
        ..GaborFitParams::default()
    }
    .check()
    .expect("fit options");
    let files = draw_run_figures(&run, Some(&run), &out, &options, &mut |_| {}).expect("figures");
    assert!(files.contains(&out.join("development.png")));
    assert!(!out.join("development-joint.png").exists());
}

#[test]
fn comparison_of_a_run_with_itself_finds_no_difference() {
    let run = RunResults::open(tiny_run()).expect("open");
    let other = RunResults::open(tiny_run()).expect("open");
    let out = temp("compare");
    let runs = [run, other];
    let files = draw_comparison(&each_run(&runs), &out).expect("compare");
    let (w, h, colours) = png_stats(&out.join("comparison.png"));
    assert_eq!((w, h), (3 * 640, 560));
    assert!(colours > 20);
    assert!(files.contains(&out.join("comparison.csv")));
    let csv = std::fs::read_to_string(out.join("comparison.csv")).expect("csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 3, "{csv}");
    // The second run against the first (itself): t = 0, p = 1, d = 0, or empty cells when the
    // errors have no variance.
    for line in lines
        .iter()
        .skip(1)
        .filter(|l| l.contains(",pan,") || l.contains(",tilt,"))
    {
        let cells: Vec<&str> = line.rsplit(',').take(4).collect();
        if let Ok(p) = cells[1].parse::<f64>() {
            assert_eq!(p, 1.0, "{line}");
            assert_eq!(cells[0].parse::<f64>().expect("d"), 0.0, "{line}");
        }
    }
    assert!(matches!(
        draw_comparison(&[], &out),
        Err(FigureError::NoData { .. })
    ));
}

#[test]
fn pooling_joins_the_seeds_of_one_configuration_only() {
    let open = || RunResults::open(tiny_run()).expect("open");
    let (a, mut b, mut c) = (open(), open(), open());
    b.seed += 1;
    b.name = "second-seed".into();
    let mut other = c.config.config().clone();
    other.agent.vergence_mask = !other.agent.vergence_mask;
    c.config = other.check().expect("valid");
    c.name = "other-config".into();
    let runs = [a, b, c];
    let groups = pool_by_config(&runs).expect("pool");
    let labels: Vec<&str> = groups.iter().map(|g| g.label.as_str()).collect();
    let name = runs[0].name.clone();
    assert_eq!(
        labels,
        [format!("{name} (2 seeds)").as_str(), "other-config"]
    );
    let out = temp("pool");
    draw_comparison(&groups, &out).expect("compare");
    let csv = std::fs::read_to_string(out.join("comparison.csv")).expect("csv");
    let trials = |group: &str, joint: &str| -> usize {
        let line = csv
            .lines()
            .find(|l| l.starts_with(&format!("\"{group}\"")) && l.contains(&format!(",{joint},")))
            .unwrap_or_else(|| panic!("no {group} {joint} row in {csv}"));
        // The cell after the unit: trials.
        let cells: Vec<&str> = line.split(',').collect();
        let unit = cells
            .iter()
            .position(|c| *c == "deg" || *c == "deg/s")
            .expect("unit");
        cells[unit + 1].parse().expect("trials")
    };
    // The tiny run has 8 trials per test point: pooled, the two seeds count 16.
    assert_eq!(trials(&format!("{name} (2 seeds)"), "vergence"), 16);
    assert_eq!(trials("other-config", "vergence"), 8);
    // A seed stopped before the last test point cannot be pooled with one that reached it.
    let mut stopped = open();
    stopped.seed += 2;
    let last = *stopped.tests.iterations().last().expect("test points");
    stopped.tests.rows.retain(|r| r.iteration < last);
    let early = [open(), stopped];
    let groups = pool_by_config(&early).expect("pool");
    assert!(matches!(
        draw_comparison(&groups, &temp("pool-early")),
        Err(FigureError::NoData { what, .. }) if what.contains("last test point at iteration")
    ));
    // The same configuration and seed twice is one experiment counted twice: an error.
    let twins = [open(), open()];
    assert!(matches!(
        pool_by_config(&twins),
        Err(FigureError::NoData { what, .. }) if what.contains("same configuration and seed")
    ));
}

/// A comparison needs the test results, not the model: a run whose checkpoint another format
/// version wrote (an older aec) cannot be drawn alone but can be compared.
#[test]
fn runs_with_a_checkpoint_of_another_version_can_still_be_compared() {
    let dir = copy_run("old-checkpoint");
    let checkpoint = dir.join("checkpoint.bin");
    let mut bytes = std::fs::read(&checkpoint).expect("read");
    bytes[8..12].copy_from_slice(&3u32.to_le_bytes());
    std::fs::write(&checkpoint, bytes).expect("write");
    assert!(matches!(
        TrainedRun::open(&dir),
        Err(RunDataError::Checkpoint(_))
    ));
    let runs = [
        RunResults::open(tiny_run()).expect("open"),
        RunResults::open(&dir).expect("results without the model"),
    ];
    let out = temp("compare-old");
    draw_comparison(&each_run(&runs), &out).expect("compare");
    assert!(out.join("comparison.png").is_file());
}

/// Copies the run's files into a new directory, to damage one of them.
fn copy_run(name: &str) -> PathBuf {
    let dir = temp(name);
    std::fs::create_dir_all(&dir).expect("dir");
    for file in [
        "config.toml",
        "seed",
        "metrics.csv",
        "tests.csv",
        "checkpoint.bin",
    ] {
        std::fs::copy(tiny_run().join(file), dir.join(file)).expect("copy");
    }
    dir
}

/// The figures use the core's quartiles (Figure 5A, the comparison) and aec-analysis' quantiles
/// (axis limits): both must be the same interpolation, bit for bit.
#[test]
fn the_cores_quartiles_are_the_analysis_quantiles() {
    let mut x = 0.3f64;
    for n in 1..40 {
        let sample: Vec<f64> = (0..n)
            .map(|_| {
                x = (x * 3.7 + 0.11).fract();
                (x - 0.5) * 10.0
            })
            .collect();
        let q = quartiles(&sample).expect("quartiles");
        let want = [0.25, 0.5, 0.75].map(|p| quantile(&sample, p).expect("quantile"));
        assert_eq!([q.q1, q.median, q.q3], want, "n = {n}");
    }
}

/// "At initialisation" is the dictionaries a run started with: a new model's for a trained
/// run, its source's final ones for a continued run (not the new model its seed would draw).
#[test]
fn the_initial_model_of_a_continued_run_has_its_sources_final_dictionaries() {
    use aec_experiment::agent::Model;
    use aec_experiment::config::assignment_layer;
    use aec_experiment::continuation::continuation_config;
    use aec_figures::paper::initial_model;
    let atoms = |model: &Model| -> Vec<Vec<f32>> {
        model
            .coders
            .iter()
            .map(|c| c.dictionary().as_slice().to_vec())
            .collect()
    };
    let close = |a: &[Vec<f32>], b: &[Vec<f32>]| {
        a.len() == b.len()
            && a.iter().zip(b).all(|(a, b)| {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
            })
    };
    let source = TrainedRun::open(tiny_run()).expect("source");
    let fresh = Model::new(&source.config, source.seed).expect("new model");
    assert!(close(
        &atoms(&initial_model(&source).expect("initial")),
        &atoms(&fresh)
    ));

    let out = temp("continued");
    let config = continuation_config(
        &source.config,
        &assignment_layer("training.iterations=40").expect("assignment"),
        "test",
    )
    .expect("config");
    Trainer::continue_from(tiny_run(), &out, config, 3)
        .expect("continue")
        .run(None, &mut |_| {})
        .expect("run");
    let continued = TrainedRun::open(&out).expect("continued");
    let start = atoms(&initial_model(&continued).expect("initial"));
    assert!(
        close(&start, &atoms(&source.state.model)),
        "not the source's"
    );
    assert!(!close(&start, &atoms(&fresh)), "a new model's");
    std::fs::remove_dir_all(&out).ok();
}

/// A joint no run moves (a vergence-only agent's pan and tilt) gets no panel and no rows: its
/// error is the stimulus's own motion.
#[test]
fn a_comparison_of_vergence_only_runs_shows_vergence_alone() {
    let dir = temp("vergence-only");
    let config = ExperimentConfig::tiny()
        .with_assignments(
            &[
                "agent.joints=[\"vergence\"]",
                "training.iterations=40",
                "training.test_points=1",
            ],
            "test",
        )
        .expect("valid");
    Trainer::start(&dir, config, 3)
        .expect("start")
        .run(None, &mut |_| {})
        .expect("train");
    let runs = [RunResults::open(&dir).expect("open")];
    let out = temp("vergence-only-compare");
    draw_comparison(&each_run(&runs), &out).expect("compare");
    let (w, _, _) = png_stats(&out.join("comparison.png"));
    assert_eq!(w, 600, "one panel");
    let csv = std::fs::read_to_string(out.join("comparison.csv")).expect("csv");
    let joints: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(5).expect("joint"))
        .collect();
    assert_eq!(joints, ["vergence"], "{csv}");
    for d in [&dir, &out] {
        std::fs::remove_dir_all(d).ok();
    }
}
