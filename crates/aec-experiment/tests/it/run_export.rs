//! `aec export` and reading a run back on a tiny synthetic run: the `.npy` files parse and
//! hold the dictionaries bit for bit, and a damaged run directory gives an error naming the
//! file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use aec_experiment::export::export_run;
use aec_experiment::run_data::{RunDataError, RunResults, TrainedRun};
use aec_experiment::run_dir::RunDirError;
use aec_experiment::training::Trainer;
use aec_experiment::{ExperimentConfig, Model};

/// The error opening `dir` gives; a run that opens fails the test without printing it (its
/// Debug form is megabytes).
fn refusal(dir: &Path, what: &str) -> RunDataError {
    match TrainedRun::open(dir) {
        Ok(_) => panic!("{what}: the run opened"),
        Err(e) => e,
    }
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-run-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A run of [`ExperimentConfig::tiny`] (40 atoms per scale, 160 iterations, test points at 0
/// and 160), trained once for all tests of this file.
fn tiny_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = temp("run");
        let mut trainer = Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 3)
            .expect("start");
        trainer.run(None, &mut |_| {}).expect("train");
        dir
    })
}

/// Parses an `.npy` v1.0 header: returns (descr, fortran_order, shape, data offset).
fn parse_npy_header(bytes: &[u8]) -> (String, bool, Vec<usize>, usize) {
    assert_eq!(&bytes[..6], b"\x93NUMPY", "magic");
    assert_eq!(&bytes[6..8], &[1, 0], "version 1.0");
    let len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let offset = 10 + len;
    assert_eq!(offset % 64, 0, "data aligned to 64 bytes");
    let dict = std::str::from_utf8(&bytes[10..offset]).expect("ascii header");
    assert!(dict.ends_with('\n'));
    let field = |key: &str| -> &str {
        let start = dict.find(&format!("'{key}': ")).expect(key) + key.len() + 4;
        &dict[start..]
    };
    let descr = field("descr")[1..4].to_owned();
    let fortran = field("fortran_order").starts_with("True");
    let shape_text = field("shape");
    let shape_text = &shape_text[1..shape_text.find(')').expect("shape end")];
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().expect("dimension"))
        .collect();
    (descr, fortran, shape, offset)
}

#[test]
fn export_writes_npy_files_that_hold_the_run_exactly() {
    let run = TrainedRun::open(tiny_run()).expect("open");
    let out = temp("export");
    let arrays = export_run(&run, &out).expect("export");
    assert_eq!(arrays.len(), 2 * 2 + 2, "4 dictionaries, tests, metrics");
    let initial = Model::new(&run.config, run.seed).expect("initial model");
    for (stage, model) in [("init", &initial), ("final", &run.state.model)] {
        for (k, scale) in ["coarse", "fine"].iter().enumerate() {
            let bytes =
                std::fs::read(out.join(format!("dictionary_{scale}_{stage}.npy"))).expect("npy");
            let (descr, fortran, shape, offset) = parse_npy_header(&bytes);
            assert_eq!((descr.as_str(), fortran), ("<f4", false));
            assert_eq!(shape, vec![40, 256]);
            assert_eq!(bytes.len(), offset + 40 * 256 * 4);
            let values: Vec<f32> = bytes[offset..]
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            assert_eq!(
                values,
                model.coders[k].dictionary().as_slice(),
                "{scale} {stage}"
            );
        }
    }
    assert_ne!(
        initial.coders[0].dictionary().as_slice(),
        run.state.model.coders[0].dictionary().as_slice(),
        "training changed the dictionary"
    );
    let bytes = std::fs::read(out.join("tests.npy")).expect("tests.npy");
    let (descr, _, shape, offset) = parse_npy_header(&bytes);
    assert_eq!((descr.as_str(), shape.clone()), ("<f8", vec![16, 12]));
    let first: Vec<f64> = bytes[offset..offset + 12 * 8]
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    let row = run.tests.rows[0];
    assert_eq!(first[0], row.iteration as f64);
    assert_eq!(first[10], row.vergence_error);
    let bytes = std::fs::read(out.join("metrics.npy")).expect("metrics.npy");
    let (_, _, shape, _) = parse_npy_header(&bytes);
    // A metrics row per window: 160 iterations / 20.
    assert_eq!(shape, vec![8, run.metrics.columns.len()]);
    let manifest = std::fs::read_to_string(out.join("manifest.json")).expect("manifest");
    assert!(manifest.contains("vergence_error") && manifest.contains("dictionary_fine_init.npy"));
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

#[test]
fn damaged_run_directories_give_errors_naming_the_file() {
    let empty = temp("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    assert!(matches!(
        TrainedRun::open(&empty),
        Err(RunDataError::RunDir(RunDirError::NotARun { .. }))
    ));

    let dir = copy_run("no-tests");
    std::fs::remove_file(dir.join("tests.csv")).expect("rm");
    let err = refusal(&dir, "no tests.csv");
    assert!(
        matches!(&err, RunDataError::Missing { path } if path.ends_with("tests.csv")),
        "{err}"
    );

    // A row the checkpoint covers is checked against its digest (issue 28 item 5): a value
    // that no longer parses is refused, naming the file.
    let dir = copy_run("bad-metrics");
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).expect("read");
    let (header, rows) = metrics.split_once('\n').expect("header");
    let (_, rest) = rows.split_once(',').expect("a value");
    std::fs::write(dir.join("metrics.csv"), format!("{header}\noops,{rest}")).expect("write");
    let err = refusal(&dir, "an edited metrics.csv is refused");
    assert!(
        matches!(&err, RunDataError::RunDir(RunDirError::RowsChanged { path, iteration: 160, .. })
            if path.ends_with("metrics.csv")),
        "{err}"
    );
    // What follows the rows the checkpoint covers is what a writer appends before its next
    // checkpoint (here a half-written row): the run reads as it was at its checkpoint.
    let dir = copy_run("appended-metrics");
    std::fs::write(dir.join("metrics.csv"), format!("{metrics}180,3")).expect("write");
    let run = TrainedRun::open(&dir).expect("rows past the checkpoint are not read");
    assert_eq!(run.metrics.rows.len(), 8);

    let dir = copy_run("bad-checkpoint");
    let bytes = std::fs::read(dir.join("checkpoint.bin")).expect("read");
    std::fs::write(dir.join("checkpoint.bin"), &bytes[..bytes.len() / 2]).expect("write");
    let err = refusal(&dir, "a truncated checkpoint");
    assert!(matches!(err, RunDataError::Checkpoint(_)), "{err}");
    assert!(err.to_string().contains("checkpoint.bin"), "{err}");
    // The results alone are not read past a damaged checkpoint either: it cannot vouch for
    // the rows (only a checkpoint of another format version leaves them unchecked).
    assert!(matches!(
        RunResults::open(&dir),
        Err(RunDataError::Checkpoint(_))
    ));

    let dir = copy_run("bad-config");
    std::fs::write(dir.join("config.toml"), "[training]\ninterval = 0\n").expect("write");
    let err = refusal(&dir, "an invalid config.toml");
    assert!(
        matches!(&err, RunDataError::Config { path, .. } if path.ends_with("config.toml")),
        "{err}"
    );
}
