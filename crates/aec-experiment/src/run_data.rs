//! A run directory read back for analysis: its configuration, seed, training metrics, test
//! table and checkpoint (see [`crate::run_dir`] for the format).
//!
//! Every error names the file it comes from: a missing `metrics.csv`, a damaged checkpoint or a
//! malformed row of `tests.csv` each say which file (and which line) is at fault.
//!
//! Every reader checks what `aec resume` checks: the checkpoint's seed and configuration against
//! `seed` and `config.toml`, and the CSV rows against the checkpoint's digests (only the rows the
//! checkpoint covers are read, so a run being written is read as it was at its checkpoint). An
//! evaluation directory ([`crate::evaluation`]) is read as a run whose model is its source
//! run's: its `evaluation.json` holds the digest of its `tests.csv` and its fingerprint.

use std::fs;
use std::path::{Path, PathBuf};

use crate::checkpoint::CheckpointError;
use crate::config::{ExperimentConfig, ValidConfig};
use crate::error::ConfigError;
use crate::evaluation::{self, EvaluationRecord};
use crate::run_dir::{FileDigest, RunDir, RunDirError};
use crate::slurm::shell_quote;
use crate::summary::{QuartilesError, quartiles};
use crate::testing::{CSV_COLUMNS, TestSummary};
use crate::training::TrainingState;

/// Why a run could not be read for analysis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunDataError {
    /// The directory does not hold a run, or its seed file is unreadable.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
    /// A file the analysis needs is missing (the run may not have reached its first checkpoint).
    #[error("{path} is missing (has the run reached its first checkpoint?)")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// A file exists but cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A CSV file is not in the format of this version.
    #[error("{path}: line {line}: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The run's `config.toml` is not a valid configuration.
    #[error("{path}: {source}")]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: ConfigError,
    },
    /// The checkpoint is damaged or of another version (the error names the file).
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint's model does not have the shapes of the run's configuration.
    #[error("{path} does not hold a model of this run's configuration: {reason}")]
    ModelMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// A dictionary snapshot cannot be read.
    #[error(transparent)]
    Npy(#[from] crate::npy::NpyError),
    /// The run's `config.toml` is not the configuration its checkpoint was written with.
    #[error(
        "{path} is not the configuration this run was written with: {} changed (every reader \
         checks it, as `aec resume` does: undo the edit)",
        keys.join(", ")
    )]
    ConfigChanged {
        /// The run's configuration file.
        path: PathBuf,
        /// The dotted keys whose values differ.
        keys: Vec<String>,
    },
    /// An evaluation's `config.toml` is not the configuration its `evaluation.json` records.
    #[error(
        "{path} was edited after the evaluation was written (fingerprint {found}, \
         evaluation.json records {stored}): undo the edit, or evaluate again into a new directory"
    )]
    EvaluationEdited {
        /// The evaluation's configuration file.
        path: PathBuf,
        /// The fingerprint in `evaluation.json`.
        stored: String,
        /// The fingerprint of `config.toml` now.
        found: String,
    },
    /// An evaluation directory without its `evaluation.json`: its trials have not all run.
    #[error(
        "{} is an evaluation that has not finished (no evaluation.json yet): finish it with \
         `aec evaluate {} --config {} --out {}` (or the command that started it)",
        path.display(),
        shell_quote(&source_run.to_string_lossy()),
        shell_quote(&path.join("config.toml").to_string_lossy()),
        shell_quote(&path.to_string_lossy())
    )]
    EvaluationUnfinished {
        /// The evaluation directory.
        path: PathBuf,
        /// The run whose model it tests.
        source_run: PathBuf,
    },
    /// The model an evaluation tested is no longer in its source run.
    #[error(
        "{path} tested the model of {source_run} at iteration {iteration}, but {reason}: its \
         dictionaries cannot be read (its test results can: `aec test`, `aec figures --compare`)"
    )]
    SourceMoved {
        /// The evaluation directory.
        path: PathBuf,
        /// The source run.
        source_run: PathBuf,
        /// The source iteration the evaluation tested.
        iteration: u64,
        /// What happened to the source.
        reason: String,
    },
    /// `evaluation.json` cannot be read, or the run's identity cannot be compared with its
    /// configuration.
    #[error("{0}")]
    Evaluation(#[source] Box<crate::ExperimentError>),
    /// The checkpoint belongs to another seed than the run's `seed` file.
    #[error("{path} holds seed {found}, the run's seed file says {expected}")]
    SeedMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// Seed in the checkpoint.
        found: u64,
        /// Seed in the `seed` file.
        expected: u64,
    },
}

/// A CSV table of numbers with named columns (`metrics.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct NumericTable {
    /// Column names, from the header.
    pub columns: Vec<String>,
    /// Rows, each with one value per column (`NaN` where the file says `NaN`).
    pub rows: Vec<Vec<f64>>,
}

impl NumericTable {
    /// Parses CSV text whose first line is the header; `path` names the file in errors.
    ///
    /// # Errors
    /// [`RunDataError::Malformed`] for an empty file, a row of the wrong width or a value that
    /// is not a number.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RunDataError> {
        let malformed = |line: usize, reason: String| RunDataError::Malformed {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let mut lines = text.lines();
        let header = lines
            .next()
            .ok_or_else(|| malformed(1, "empty file, no header".into()))?;
        let columns: Vec<String> = header.split(',').map(str::to_owned).collect();
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let row = line
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<Vec<f64>, _>>()
                .map_err(|e| malformed(i + 2, format!("not a number ({e})")))?;
            if row.len() != columns.len() {
                return Err(malformed(
                    i + 2,
                    format!("{} values for {} columns", row.len(), columns.len()),
                ));
            }
            rows.push(row);
        }
        Ok(Self { columns, rows })
    }

    /// Index of a column.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of a column, `None` if there is no such column.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.index(name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    /// All values row-major (`rows x columns`), e.g. for an `.npy` export.
    pub fn flat(&self) -> Vec<f64> {
        self.rows.iter().flatten().copied().collect()
    }
}

/// One row of `tests.csv`: a test trial at one test point (columns [`CSV_COLUMNS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestRow {
    /// Training iteration of the test point.
    pub iteration: u64,
    /// Trial index.
    pub trial: usize,
    /// Test texture index.
    pub texture: usize,
    /// Initial stimulus distance (m).
    pub stimulus_distance: f64,
    /// Initial fixation distance (m).
    pub fixation_distance: f64,
    /// Stimulus azimuth velocity (deg/s).
    pub azimuth_velocity: f64,
    /// Stimulus elevation velocity (deg/s).
    pub elevation_velocity: f64,
    /// Stimulus depth velocity (m/s).
    pub depth_velocity: f64,
    /// Pan velocity error at the last iteration (deg/iteration).
    pub pan_error: f64,
    /// Tilt velocity error at the last iteration (deg/iteration).
    pub tilt_error: f64,
    /// Vergence error at the last iteration (deg).
    pub vergence_error: f64,
    /// Reconstruction error summed over the scales at the last iteration.
    pub reconstruction_error: f64,
}

/// The test table of a run: every trial of every test point.
#[derive(Debug, Clone, PartialEq)]
pub struct TestTable {
    /// The rows in file order.
    pub rows: Vec<TestRow>,
}

impl TestTable {
    /// Parses `tests.csv` text; `path` names the file in errors.
    ///
    /// # Errors
    /// [`RunDataError::Malformed`] when the header is not [`CSV_COLUMNS`] or a row is not
    /// numeric.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RunDataError> {
        let table = NumericTable::parse(text, path)?;
        if table.columns != CSV_COLUMNS {
            return Err(RunDataError::Malformed {
                path: path.to_path_buf(),
                line: 1,
                reason: format!(
                    "header {:?} is not this version's {:?}",
                    table.columns.join(","),
                    CSV_COLUMNS.join(",")
                ),
            });
        }
        let rows = table
            .rows
            .iter()
            .map(|r| TestRow {
                iteration: r[0] as u64,
                trial: r[1] as usize,
                texture: r[2] as usize,
                stimulus_distance: r[3],
                fixation_distance: r[4],
                azimuth_velocity: r[5],
                elevation_velocity: r[6],
                depth_velocity: r[7],
                pan_error: r[8],
                tilt_error: r[9],
                vergence_error: r[10],
                reconstruction_error: r[11],
            })
            .collect();
        Ok(Self { rows })
    }

    /// The test points (training iterations), ascending, without repeats.
    pub fn iterations(&self) -> Vec<u64> {
        let mut its: Vec<u64> = self.rows.iter().map(|r| r.iteration).collect();
        its.sort_unstable();
        its.dedup();
        its
    }

    /// The rows of one test point.
    pub fn at(&self, iteration: u64) -> Vec<TestRow> {
        self.rows
            .iter()
            .filter(|r| r.iteration == iteration)
            .copied()
            .collect()
    }

    /// The rows of the last test point (empty for an empty table).
    pub fn last(&self) -> Vec<TestRow> {
        self.iterations()
            .last()
            .map_or_else(Vec::new, |&it| self.at(it))
    }

    /// The medians and quartiles of the absolute errors of one test point's trials, as
    /// [`crate::testing::summarize`] computes them when the trials run.
    ///
    /// # Errors
    /// [`QuartilesError`] for a test point without trials or with a non-finite error.
    pub fn summary(&self, iteration: u64) -> Result<TestSummary, QuartilesError> {
        let rows = self.at(iteration);
        let q = |f: fn(&TestRow) -> f64| {
            let values: Vec<f64> = rows.iter().map(|r| f(r).abs()).collect();
            quartiles(&values)
        };
        Ok(TestSummary {
            iteration,
            pan: q(|r| r.pan_error)?,
            tilt: q(|r| r.tilt_error)?,
            vergence: q(|r| r.vergence_error)?,
            reconstruction: q(|r| r.reconstruction_error)?,
        })
    }

    /// All values row-major in [`CSV_COLUMNS`] order (`rows x 12`).
    pub fn flat(&self) -> Vec<f64> {
        self.rows
            .iter()
            .flat_map(|r| {
                [
                    r.iteration as f64,
                    r.trial as f64,
                    r.texture as f64,
                    r.stimulus_distance,
                    r.fixation_distance,
                    r.azimuth_velocity,
                    r.elevation_velocity,
                    r.depth_velocity,
                    r.pan_error,
                    r.tilt_error,
                    r.vergence_error,
                    r.reconstruction_error,
                ]
            })
            .collect()
    }
}

/// A run's results without its model: what a comparison of runs needs. Opens runs whose
/// checkpoint another version of aec wrote (or that has none yet).
#[derive(Debug, Clone)]
pub struct RunResults {
    /// The run's name: its directory's last component.
    pub name: String,
    /// The run directory.
    pub dir: RunDir,
    /// The resolved configuration, checked.
    pub config: ValidConfig,
    /// The run seed.
    pub seed: u64,
    /// `metrics.csv`.
    pub metrics: NumericTable,
    /// `tests.csv`.
    pub tests: TestTable,
    /// `evaluation.json` when the directory holds an evaluation (the model tested is that of
    /// `evaluation.source`), `None` for a run.
    pub evaluation: Option<EvaluationRecord>,
}

/// A run read back for analysis: its results and its latest checkpoint. Dereferences to its
/// [`RunResults`] (`run.config`, `run.tests`, ...).
#[derive(Debug, Clone)]
pub struct TrainedRun {
    /// Configuration, seed, metrics and test results.
    pub results: RunResults,
    /// The latest checkpoint (the trained model is `state.model`); of an evaluation, its
    /// source run's.
    pub state: TrainingState,
    /// The directory whose checkpoint and dictionary snapshots `state` is: the run itself, or
    /// an evaluation's source run.
    pub model_dir: RunDir,
}

impl std::ops::Deref for TrainedRun {
    type Target = RunResults;

    fn deref(&self) -> &RunResults {
        &self.results
    }
}

fn read_text(path: &Path) -> Result<String, RunDataError> {
    fs::read_to_string(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            RunDataError::Missing {
                path: path.to_path_buf(),
            }
        } else {
            RunDataError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    })
}

impl RunResults {
    /// Reads `config.toml`, `seed`, `metrics.csv` and `tests.csv` of the run (or evaluation) in
    /// `root`. When the run has a checkpoint of this format, its seed, configuration and row
    /// digests are checked and only the rows it covers are read; a checkpoint of another format
    /// version (another version of aec) leaves the files unchecked, a damaged one is an error.
    ///
    /// # Errors
    /// [`RunDataError`], naming the file at fault.
    pub fn open(root: &Path) -> Result<Self, RunDataError> {
        Ok(Self::read(root, false)?.0)
    }

    /// The results and, if there is one (and it can be read: required with `need_state`), the
    /// checkpoint, checked against each other.
    fn read(root: &Path, need_state: bool) -> Result<(Self, Option<TrainingState>), RunDataError> {
        let dir = RunDir::open(root)?;
        if evaluation::is_unfinished(root) {
            return Err(RunDataError::EvaluationUnfinished {
                path: root.to_path_buf(),
                source_run: evaluation::pending_source(root).unwrap_or_default(),
            });
        }
        let config_path = dir.config();
        let config =
            ExperimentConfig::load(&config_path).map_err(|source| RunDataError::Config {
                path: config_path.clone(),
                source,
            })?;
        let seed = dir.read_seed()?;
        let evaluation =
            evaluation::read_record(root).map_err(|e| RunDataError::Evaluation(Box::new(e)))?;
        // The checkpoint first: a writer appends rows before it replaces the checkpoint, so the
        // files read after it hold at least the rows it covers.
        let checkpoint_path = dir.checkpoint();
        let state = if evaluation.is_some() || !checkpoint_path.exists() {
            None
        } else {
            match TrainingState::load(&checkpoint_path) {
                Ok(state) => Some(state),
                // Another version of aec wrote it: its results are read unchecked. A damaged
                // checkpoint is named, whatever the reader: it cannot vouch for the rows.
                Err(CheckpointError::Version { .. }) if !need_state => None,
                Err(e) => return Err(e.into()),
            }
        };
        let mut digests = None;
        if let Some(state) = &state {
            if state.seed != seed {
                return Err(RunDataError::SeedMismatch {
                    path: checkpoint_path,
                    found: state.seed,
                    expected: seed,
                });
            }
            if let Some(identity) = &state.identity {
                let keys = identity
                    .changed_keys(config.config())
                    .map_err(|e| RunDataError::Evaluation(Box::new(e)))?;
                if !keys.is_empty() {
                    return Err(RunDataError::ConfigChanged {
                        path: config_path,
                        keys,
                    });
                }
            }
            digests = state
                .rows
                .map(|rows| (state.iteration, Some(rows.metrics), rows.tests));
        }
        if let Some(record) = &evaluation {
            let found = format!(
                "{:08x}",
                crc32fast::hash(
                    config
                        .config()
                        .to_toml()
                        .map_err(|e| RunDataError::Evaluation(Box::new(e.into())))?
                        .as_bytes()
                )
            );
            let stored = record.fingerprint.split('-').next().unwrap_or_default();
            if found != stored {
                return Err(RunDataError::EvaluationEdited {
                    path: config_path,
                    stored: stored.to_owned(),
                    found,
                });
            }
            digests = record
                .tests_digest
                .map(|tests| (record.source_iteration, None, tests));
        }
        let covered =
            |path: &Path, text: &str, digest: Option<FileDigest>, iteration: u64| match digest {
                Some(d) => d
                    .covered(text, path, iteration)
                    .map(str::to_owned)
                    .map_err(RunDataError::from),
                None => Ok(text.to_owned()),
            };
        let (iteration, metrics_digest, tests_digest) = match digests {
            Some((it, m, t)) => (it, m, Some(t)),
            None => (0, None, None),
        };
        let metrics_path = dir.metrics();
        let text = covered(
            &metrics_path,
            &read_text(&metrics_path)?,
            metrics_digest,
            iteration,
        )?;
        let metrics = NumericTable::parse(&text, &metrics_path)?;
        let tests_path = dir.tests();
        let text = covered(
            &tests_path,
            &read_text(&tests_path)?,
            tests_digest,
            iteration,
        )?;
        let tests = TestTable::parse(&text, &tests_path)?;
        let name = root.file_name().map_or_else(
            || root.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let results = Self {
            name,
            dir,
            config,
            seed,
            metrics,
            tests,
            evaluation,
        };
        Ok((results, state))
    }
}

impl TrainedRun {
    /// Reads the run in `root`: its [`RunResults`] and `checkpoint.bin`, checked against each
    /// other. For an evaluation directory the model is that of its source run, whose
    /// checkpoint must still be the one the evaluation tested.
    ///
    /// # Errors
    /// [`RunDataError`], naming the file at fault; [`RunDataError::SourceMoved`] for an
    /// evaluation whose source run is gone or has moved on.
    pub fn open(root: &Path) -> Result<Self, RunDataError> {
        let (results, state) = RunResults::read(root, true)?;
        let (state, model_dir) = match &results.evaluation {
            Some(record) => {
                let (state, source) = Self::source_state(root, record)?;
                (state, source)
            }
            None => {
                let checkpoint_path = results.dir.checkpoint();
                let Some(state) = state else {
                    return Err(RunDataError::Missing {
                        path: checkpoint_path,
                    });
                };
                (state, results.dir.clone())
            }
        };
        let checkpoint_path = model_dir.checkpoint();
        if let Err(e) = state.model.check_fits(&results.config) {
            let reason = match e {
                crate::ExperimentError::Mismatch(reason) => reason,
                other => other.to_string(),
            };
            return Err(RunDataError::ModelMismatch {
                path: checkpoint_path,
                reason,
            });
        }
        Ok(Self {
            results,
            state,
            model_dir,
        })
    }

    /// The checkpoint of an evaluation's source run, if it is still the model tested.
    fn source_state(
        root: &Path,
        record: &EvaluationRecord,
    ) -> Result<(TrainingState, RunDir), RunDataError> {
        let moved = |reason: String| RunDataError::SourceMoved {
            path: root.to_path_buf(),
            source_run: record.source.clone(),
            iteration: record.source_iteration,
            reason,
        };
        let source = RunDir::open(&record.source)
            .map_err(|_| moved("it is gone (no config.toml)".into()))?;
        if !source.checkpoint().exists() {
            return Err(moved("it has no checkpoint".into()));
        }
        let (_, state) = RunResults::read(&record.source, true)?;
        let state = state.ok_or_else(|| moved("it has no checkpoint".into()))?;
        if state.iteration != record.source_iteration {
            return Err(moved(format!("it is at iteration {} now", state.iteration)));
        }
        let fingerprint = state
            .identity
            .as_ref()
            .map_or_else(String::new, crate::training::RunIdentity::fingerprint);
        if fingerprint != record.source_fingerprint {
            return Err(moved(format!(
                "its fingerprint is {fingerprint}, the evaluation records {}",
                record.source_fingerprint
            )));
        }
        Ok((state, source))
    }
}

/// Every scale's dictionary at one test point, as [`TrainedRun::dictionary_snapshots`] reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct DictionarySnapshot {
    /// The training iteration of the test point.
    pub iteration: u64,
    /// Per scale (in the configuration's order), the atoms column-major as
    /// `aec_sparse::Dictionary::as_slice` holds them (atom `i` is `[dim i .. dim (i + 1)]`).
    pub dictionaries: Vec<Vec<f32>>,
}

impl TrainedRun {
    /// The dictionary snapshots of the test points up to the checkpoint, oldest first; a test
    /// point whose snapshot is missing (a run of a version before snapshots) is left out.
    ///
    /// # Errors
    /// [`RunDataError::Npy`] for a file that is not a float32 `.npy`;
    /// [`RunDataError::ModelMismatch`] for a snapshot whose shape is not the scale's.
    pub fn dictionary_snapshots(&self) -> Result<Vec<DictionarySnapshot>, RunDataError> {
        let mut snapshots = Vec::new();
        for iteration in crate::training::test_iterations(&self.config.config().training) {
            if iteration > self.state.iteration {
                break;
            }
            let paths: Vec<PathBuf> = self
                .config
                .config()
                .scales
                .iter()
                .map(|scale| self.model_dir.dictionary_snapshot(&scale.name, iteration))
                .collect();
            if !paths.iter().all(|p| p.exists()) {
                continue;
            }
            let mut dictionaries = Vec::with_capacity(paths.len());
            for (path, coder) in paths.iter().zip(&self.state.model.coders) {
                let array = crate::npy::read_npy_f32(path)?;
                let d = coder.dictionary();
                if array.shape != [d.n_atoms(), d.dim()] {
                    return Err(RunDataError::ModelMismatch {
                        path: path.clone(),
                        reason: format!(
                            "shape {:?}, the scale's dictionary is {} x {}",
                            array.shape,
                            d.n_atoms(),
                            d.dim()
                        ),
                    });
                }
                dictionaries.push(array.data);
            }
            snapshots.push(DictionarySnapshot {
                iteration,
                dictionaries,
            });
        }
        Ok(snapshots)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_table_names_the_line_of_a_bad_row() {
        let path = Path::new("m.csv");
        let t = NumericTable::parse("iteration,a\n10,1.5\n20,NaN\n", path).expect("parse");
        assert_eq!(t.column("iteration"), Some(vec![10.0, 20.0]));
        assert!(t.column("a").expect("a")[1].is_nan());
        assert_eq!(t.column("b"), None);
        let err = NumericTable::parse("iteration,a\n10,1.5\n20\n", path).unwrap_err();
        assert!(
            matches!(err, RunDataError::Malformed { line: 3, .. }),
            "{err}"
        );
        let err = NumericTable::parse("iteration,a\n10,x\n", path).unwrap_err();
        assert!(err.to_string().starts_with("m.csv: line 2"), "{err}");
        assert!(matches!(
            NumericTable::parse("", path),
            Err(RunDataError::Malformed { line: 1, .. })
        ));
    }

    #[test]
    fn test_table_checks_its_header_and_groups_points() {
        let path = Path::new("tests.csv");
        let header = CSV_COLUMNS.join(",");
        let text =
            format!("{header}\n0,0,0,1,1,0,0,0,0.1,0.2,0.3,4\n40,0,0,1,1,0,0,0,0.5,0.6,0.7,3\n");
        let t = TestTable::parse(&text, path).expect("parse");
        assert_eq!(t.iterations(), vec![0, 40]);
        assert_eq!(t.last().len(), 1);
        assert_eq!(t.last()[0].vergence_error, 0.7);
        assert_eq!(t.flat().len(), 24);
        assert!(matches!(
            TestTable::parse("iteration,x\n", path),
            Err(RunDataError::Malformed { line: 1, .. })
        ));
    }
}
