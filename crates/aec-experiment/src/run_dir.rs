//! The run directory: where a run keeps its resolved config, metrics, test results,
//! checkpoints and summary.
//!
//! ```text
//! runs/NAME/
//!   config.toml        the resolved configuration (every value, defaults filled in)
//!   seed               the run seed
//!   metrics.csv        training metrics, one row per metrics window
//!   tests.csv          one row per test trial, for every test point
//!   checkpoint.bin     the latest checkpoint (atomically replaced)
//!   summary.json       medians and IQRs of every test point, wall times
//! ```
//!
//! Rows of `metrics.csv` and `tests.csv` are appended only just before a checkpoint is written;
//! rows are keyed by iteration, and [`CsvLog::truncate_after`] drops the rows past the
//! checkpoint a resumed run starts from, so a run killed at any moment resumes into the same
//! files it would have written uninterrupted.

use std::fs;
use std::io::{self, BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// Why a run directory could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunDirError {
    /// A file of the run could not be read or written.
    #[error("run file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// `train` was asked to start a run in a directory that already holds one.
    #[error(
        "{path} already holds a run (use `aec resume` to continue it, or choose another --out)"
    )]
    Exists {
        /// The directory.
        path: PathBuf,
    },
    /// The directory does not hold a run.
    #[error("{path} is not a run directory (no config.toml)")]
    NotARun {
        /// The directory.
        path: PathBuf,
    },
    /// A CSV file of the run is not in the expected format.
    #[error("{path}: line {line} is not a row of this run ({reason})")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// The files of one run.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// Creates a new run directory; fails if `root` already holds a run (or is being made one:
    /// the empty file `.aec-run` claims a directory atomically).
    ///
    /// # Errors
    /// [`RunDirError::Exists`] or [`RunDirError::Io`].
    pub fn create(root: &Path) -> Result<Self, RunDirError> {
        let dir = Self {
            root: root.to_path_buf(),
        };
        if dir.config().exists() {
            return Err(RunDirError::Exists { path: dir.root });
        }
        fs::create_dir_all(root).map_err(|source| RunDirError::Io {
            path: dir.root.clone(),
            source,
        })?;
        // Claim the directory atomically, so that of two runs started at once into the same
        // place only one gets it.
        let claim = root.join(".aec-run");
        fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&claim)
            .map_err(|source| match source.kind() {
                std::io::ErrorKind::AlreadyExists => RunDirError::Exists {
                    path: dir.root.clone(),
                },
                _ => RunDirError::Io {
                    path: claim.clone(),
                    source,
                },
            })?;
        Ok(dir)
    }

    /// Opens an existing run directory.
    ///
    /// # Errors
    /// [`RunDirError::NotARun`] when `root` has no `config.toml`.
    pub fn open(root: &Path) -> Result<Self, RunDirError> {
        let dir = Self {
            root: root.to_path_buf(),
        };
        if !dir.config().is_file() {
            return Err(RunDirError::NotARun { path: dir.root });
        }
        Ok(dir)
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// The resolved configuration.
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }
    /// The run seed.
    pub fn seed(&self) -> PathBuf {
        self.root.join("seed")
    }

    /// Reads the run seed.
    ///
    /// # Errors
    /// [`RunDirError::Io`], or [`RunDirError::Malformed`] if the file holds no integer.
    pub fn read_seed(&self) -> Result<u64, RunDirError> {
        let path = self.seed();
        let text = fs::read_to_string(&path).map_err(|source| RunDirError::Io {
            path: path.clone(),
            source,
        })?;
        text.trim().parse().map_err(|_| RunDirError::Malformed {
            path,
            line: 1,
            reason: format!("not a seed: {:?}", text.trim()),
        })
    }

    /// Training metrics.
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }
    /// Test results, one row per trial.
    pub fn tests(&self) -> PathBuf {
        self.root.join("tests.csv")
    }
    /// The latest checkpoint.
    pub fn checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint.bin")
    }
    /// Summary of the run.
    pub fn summary(&self) -> PathBuf {
        self.root.join("summary.json")
    }
    /// Default folder for figures.
    pub fn figures(&self) -> PathBuf {
        self.root.join("figures")
    }

    /// Writes `contents` to `path` atomically (temporary file + rename).
    ///
    /// # Errors
    /// [`RunDirError::Io`].
    pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), RunDirError> {
        let io_err = |source| RunDirError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut tmp = path.as_os_str().to_os_string();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let mut file = fs::File::create(&tmp).map_err(io_err)?;
        file.write_all(contents).map_err(io_err)?;
        file.sync_all().map_err(io_err)?;
        fs::rename(&tmp, path).map_err(io_err)
    }
}

/// An append-only CSV file whose first column is the iteration a row belongs to.
#[derive(Debug)]
pub struct CsvLog {
    path: PathBuf,
    header: String,
}

impl CsvLog {
    /// A log at `path` with the given column names (the first must be the iteration).
    pub fn new(path: PathBuf, columns: &[&str]) -> Self {
        Self {
            path,
            header: columns.join(","),
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends rows (each without newline) and syncs the file; writes the header first if the
    /// file is new.
    ///
    /// # Errors
    /// [`RunDirError::Io`].
    pub fn append(&self, rows: &[String]) -> Result<(), RunDirError> {
        let io_err = |source| RunDirError::Io {
            path: self.path.clone(),
            source,
        };
        let is_new = !self.path.exists();
        let mut file = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(io_err)?;
        let mut text = String::new();
        if is_new {
            text.push_str(&self.header);
            text.push('\n');
        }
        for row in rows {
            text.push_str(row);
            text.push('\n');
        }
        file.write_all(text.as_bytes()).map_err(io_err)?;
        file.sync_data().map_err(io_err)
    }

    /// Drops every row whose iteration is greater than `iteration` (the rows a killed run wrote
    /// after its last checkpoint). A missing file is fine.
    ///
    /// # Errors
    /// [`RunDirError::Malformed`] when the header differs or a row has no numeric iteration.
    pub fn truncate_after(&self, iteration: u64) -> Result<(), RunDirError> {
        if !self.path.exists() {
            return Ok(());
        }
        let io_err = |source| RunDirError::Io {
            path: self.path.clone(),
            source,
        };
        let file = fs::File::open(&self.path).map_err(io_err)?;
        let mut kept = String::new();
        for (index, line) in BufReader::new(file).lines().enumerate() {
            let line = line.map_err(io_err)?;
            let malformed = |reason: &str| RunDirError::Malformed {
                path: self.path.clone(),
                line: index + 1,
                reason: reason.to_owned(),
            };
            if index == 0 {
                if line != self.header {
                    return Err(malformed("header differs from this version's columns"));
                }
            } else {
                let first = line.split(',').next().unwrap_or_default();
                let row_iteration: u64 = first
                    .parse()
                    .map_err(|_| malformed("no iteration in the first column"))?;
                if row_iteration > iteration {
                    continue;
                }
            }
            kept.push_str(&line);
            kept.push('\n');
        }
        RunDir::write_atomic(&self.path, kept.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aec-rundir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn create_refuses_an_existing_run_and_open_refuses_a_non_run() {
        let root = temp("create");
        let dir = RunDir::create(&root).expect("create");
        assert!(matches!(
            RunDir::open(&root),
            Err(RunDirError::NotARun { .. })
        ));
        fs::write(dir.config(), "x").expect("write");
        assert!(matches!(
            RunDir::create(&root),
            Err(RunDirError::Exists { .. })
        ));
        assert!(RunDir::open(&root).is_ok());
    }

    #[test]
    fn of_runs_started_at_once_into_one_directory_only_one_gets_it() {
        let root = temp("race");
        let claimed = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4).map(|_| s.spawn(|| RunDir::create(&root))).collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("thread"))
                .filter(Result::is_ok)
                .count()
        });
        assert_eq!(claimed, 1);
    }

    #[test]
    fn truncate_after_keeps_rows_up_to_the_checkpoint() {
        let root = temp("truncate");
        fs::create_dir_all(&root).expect("dir");
        let log = CsvLog::new(root.join("m.csv"), &["iteration", "value"]);
        log.append(&["10,1".into(), "20,2".into()]).expect("append");
        log.append(&["30,3".into()]).expect("append");
        log.truncate_after(20).expect("truncate");
        assert_eq!(
            fs::read_to_string(log.path()).expect("read"),
            "iteration,value\n10,1\n20,2\n"
        );
        let other = CsvLog::new(root.join("m.csv"), &["iteration", "other"]);
        assert!(matches!(
            other.truncate_after(0),
            Err(RunDirError::Malformed { line: 1, .. })
        ));
    }
}
