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
//!   dictionaries/      each scale's dictionary at every test point, `<scale>_<iteration>.npy`
//! ```
//!
//! Every command that writes a run holds [`RunLock`], an OS file lock on `.aec-run` that a killed
//! process releases, so two writers never share a run (a requeued cluster job finds the lock of
//! its killed predecessor gone).
//!
//! Rows of `metrics.csv` and `tests.csv` are appended only just before a checkpoint is written;
//! rows are keyed by iteration, and [`CsvLog::truncate_after`] drops the rows past the
//! checkpoint a resumed run starts from, so a run killed at any moment resumes into the same
//! files it would have written uninterrupted.

use std::fs;
use std::io::{self, Write};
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
    /// Another process writes the run.
    #[error(
        "{path} is in use by another aec process{} (a run has one writer at a time: wait for it \
         to end, or stop it first)",
        pid.map(|p| format!(" (PID {p})")).unwrap_or_default()
    )]
    Locked {
        /// The run directory.
        path: PathBuf,
        /// The process holding the lock, as it wrote it into the lock file.
        pid: Option<u32>,
    },
    /// `--out` names a file, not a directory.
    #[error("{path} is a file, not a directory: choose another --out")]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// The directory does not hold a run.
    #[error("{path} is not a run directory (no config.toml)")]
    NotARun {
        /// The directory.
        path: PathBuf,
    },
    /// A CSV file has fewer (or more) rows up to the checkpoint than the run wrote.
    #[error(
        "{path} has {found} rows up to iteration {iteration} where the checkpoint expects \
         {expected}: the file was truncated, deleted or edited after the run wrote it; restore \
         it (the rows cannot be rebuilt from the checkpoint) or start a new run"
    )]
    RowsMissing {
        /// The file.
        path: PathBuf,
        /// The checkpoint's iteration.
        iteration: u64,
        /// Rows found up to it.
        found: u64,
        /// Rows the run wrote up to it.
        expected: u64,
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
    /// Creates a new run directory and locks it; fails if `root` already holds a run or another
    /// process is making it one (the lock file `.aec-run` claims a directory atomically). A claim
    /// left by a start that died before writing `config.toml` is taken over.
    ///
    /// # Errors
    /// [`RunDirError::Exists`], [`RunDirError::Locked`], [`RunDirError::NotADirectory`] or
    /// [`RunDirError::Io`].
    pub fn create(root: &Path) -> Result<NewRun, RunDirError> {
        Self::check_free(root)?;
        let dir = Self {
            root: root.to_path_buf(),
        };
        let created_root = !root.exists();
        fs::create_dir_all(root).map_err(|source| RunDirError::Io {
            path: dir.root.clone(),
            source,
        })?;
        // Claim the directory atomically, so that of two runs started at once into the same
        // place only one gets it; a claim without a config whose lock is free is a dead start.
        let claim = dir.lock_file();
        let fresh_claim = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&claim);
        let lock = match fresh_claim {
            Ok(file) => RunLock::acquire(file, &dir)?,
            Err(source) if source.kind() == io::ErrorKind::AlreadyExists => {
                let lock = dir.lock().map_err(|e| match e {
                    RunDirError::Locked { .. } => RunDirError::Exists {
                        path: dir.root.clone(),
                    },
                    other => other,
                })?;
                if dir.config().exists() {
                    return Err(RunDirError::Exists { path: dir.root });
                }
                lock
            }
            Err(source) => {
                return Err(RunDirError::Io {
                    path: claim,
                    source,
                });
            }
        };
        Ok(NewRun {
            dir,
            lock,
            created_root,
        })
    }

    /// Creates a new run directory ([`RunDir::create`]) and writes its `seed`, then its
    /// `config.toml`: the config is what marks a run, so a start killed between the two leaves a
    /// dead claim that the next start takes over. A failed write removes what was written.
    ///
    /// # Errors
    /// Those of [`RunDir::create`] and of the writes.
    pub fn start(root: &Path, seed: u64, config_toml: &str) -> Result<NewRun, RunDirError> {
        let new = Self::create(root)?;
        let written = Self::write_atomic(&new.dir.seed(), format!("{seed}\n").as_bytes())
            .and_then(|()| Self::write_atomic(&new.dir.config(), config_toml.as_bytes()));
        match written {
            Ok(()) => Ok(new),
            Err(e) => {
                new.abandon();
                Err(e)
            }
        }
    }

    /// Checks, without changing anything, that a new run could be created in `root`: it is no
    /// file and holds no run yet ([`RunDir::create`] checks again, atomically).
    ///
    /// # Errors
    /// [`RunDirError::Exists`] or [`RunDirError::NotADirectory`].
    pub fn check_free(root: &Path) -> Result<(), RunDirError> {
        if root.exists() && !root.is_dir() {
            return Err(RunDirError::NotADirectory {
                path: root.to_path_buf(),
            });
        }
        if root.join("config.toml").exists() {
            return Err(RunDirError::Exists {
                path: root.to_path_buf(),
            });
        }
        Ok(())
    }

    /// Takes the writer's lock of an existing run (`aec resume`).
    ///
    /// # Errors
    /// [`RunDirError::Locked`] naming the holder's PID when another process writes the run,
    /// [`RunDirError::Io`].
    pub fn lock(&self) -> Result<RunLock, RunDirError> {
        let path = self.lock_file();
        let file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|source| RunDirError::Io { path, source })?;
        RunLock::acquire(file, self)
    }

    /// Removes the temporary files (`*.tmp`, in the run and in `dictionaries/`) that a write
    /// interrupted by a kill or a full disk left behind. Call it holding the run's lock.
    ///
    /// # Errors
    /// [`RunDirError::Io`].
    pub fn remove_stale_temporaries(&self, _lock: &RunLock) -> Result<Vec<PathBuf>, RunDirError> {
        let io_err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RunDirError::Io { path, source }
        };
        let mut removed = Vec::new();
        for folder in [self.root.clone(), self.dictionaries()] {
            if folder != self.root && !folder.is_dir() {
                continue;
            }
            for entry in fs::read_dir(&folder).map_err(io_err(&folder))? {
                let path = entry.map_err(io_err(&folder))?.path();
                if path.is_file() && path.extension().is_some_and(|e| e == "tmp") {
                    fs::remove_file(&path).map_err(io_err(&path))?;
                    removed.push(path);
                }
            }
        }
        Ok(removed)
    }

    /// The lock file that claims the directory for one writer.
    pub fn lock_file(&self) -> PathBuf {
        self.root.join(".aec-run")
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
    /// The dictionary snapshots: each scale's atoms at every test point.
    pub fn dictionaries(&self) -> PathBuf {
        self.root.join("dictionaries")
    }
    /// The snapshot of `scale`'s dictionary at `iteration` (`<scale>_<iteration>.npy`, the
    /// iteration zero-padded to 12 digits so that the names sort by iteration).
    pub fn dictionary_snapshot(&self, scale: &str, iteration: u64) -> PathBuf {
        self.dictionaries()
            .join(format!("{scale}_{iteration:012}.npy"))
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

/// The exclusive writer's lock of a run: an OS lock on `.aec-run` (released when this value is
/// dropped or the process dies), with the holder's PID written in the file for the error message
/// of a second writer.
#[derive(Debug)]
pub struct RunLock {
    _file: fs::File,
}

impl RunLock {
    fn acquire(mut file: fs::File, dir: &RunDir) -> Result<Self, RunDirError> {
        let path = dir.lock_file();
        match file.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => {
                let pid = fs::read_to_string(&path)
                    .ok()
                    .and_then(|text| text.trim().parse().ok());
                return Err(RunDirError::Locked {
                    path: dir.root.clone(),
                    pid,
                });
            }
            Err(fs::TryLockError::Error(source)) => return Err(RunDirError::Io { path, source }),
        }
        let io_err = |source| RunDirError::Io {
            path: path.clone(),
            source,
        };
        file.set_len(0).map_err(io_err)?;
        file.write_all(format!("{}\n", std::process::id()).as_bytes())
            .map_err(io_err)?;
        Ok(Self { _file: file })
    }
}

/// A run directory just made by [`RunDir::create`], locked; [`NewRun::abandon`] removes it again
/// if the start fails before the run exists.
#[derive(Debug)]
pub struct NewRun {
    /// The directory.
    pub dir: RunDir,
    /// Its writer's lock.
    pub lock: RunLock,
    created_root: bool,
}

impl NewRun {
    /// Removes what the failed start created: the run's files, and the directory itself if the
    /// start made it and it is empty then. Errors are ignored: this runs on an error path.
    pub fn abandon(self) {
        let root = self.dir.root.clone();
        for path in [self.dir.config(), self.dir.seed()] {
            let _ = fs::remove_file(path);
        }
        let claim = self.dir.lock_file();
        drop(self.lock);
        let _ = fs::remove_file(claim);
        if self.created_root {
            let _ = fs::remove_dir(root);
        }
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
    /// after its last checkpoint), and a last line without its newline (a write cut short), and
    /// returns how many rows are kept. A missing file keeps none.
    ///
    /// # Errors
    /// [`RunDirError::Malformed`] when the header differs or a complete row has no numeric
    /// iteration or the wrong number of columns.
    pub fn truncate_after(&self, iteration: u64) -> Result<u64, RunDirError> {
        self.retain(|row| row <= iteration)
    }

    /// Keeps the rows whose iteration `keep` accepts (and drops a last line without its
    /// newline), and returns how many rows are kept. A missing file keeps none.
    ///
    /// # Errors
    /// As [`CsvLog::truncate_after`].
    pub fn retain(&self, keep: impl Fn(u64) -> bool) -> Result<u64, RunDirError> {
        if !self.path.exists() {
            return Ok(0);
        }
        let io_err = |source| RunDirError::Io {
            path: self.path.clone(),
            source,
        };
        let text = fs::read_to_string(&self.path).map_err(io_err)?;
        // Only lines that end in a newline were written whole.
        let complete = match text.rfind('\n') {
            Some(end) => &text[..=end],
            None => "",
        };
        let width = self.header.split(',').count();
        let mut kept = String::new();
        let mut rows = 0;
        for (index, line) in complete.lines().enumerate() {
            let malformed = |reason: String| RunDirError::Malformed {
                path: self.path.clone(),
                line: index + 1,
                reason,
            };
            if index == 0 {
                if line != self.header {
                    return Err(malformed(
                        "header differs from this version's columns".into(),
                    ));
                }
            } else {
                let first = line.split(',').next().unwrap_or_default();
                let row_iteration: u64 = first
                    .parse()
                    .map_err(|_| malformed("no iteration in the first column".into()))?;
                if !keep(row_iteration) {
                    continue;
                }
                let fields = line.split(',').count();
                if fields != width {
                    return Err(malformed(format!("{fields} values for {width} columns")));
                }
                rows += 1;
            }
            kept.push_str(line);
            kept.push('\n');
        }
        if kept.is_empty() {
            // Not even the header was written whole: the next append starts the file anew.
            fs::remove_file(&self.path).map_err(io_err)?;
            return Ok(0);
        }
        if kept != text {
            RunDir::write_atomic(&self.path, kept.as_bytes())?;
        }
        Ok(rows)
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
        let dir = RunDir::create(&root).expect("create").dir;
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
            // Every result is kept until all are in: a winner holds its lock while it starts.
            let results: Vec<_> = handles
                .into_iter()
                .map(|h| h.join().expect("thread"))
                .collect();
            results.iter().filter(|r| r.is_ok()).count()
        });
        assert_eq!(claimed, 1);
    }

    #[test]
    fn a_second_writer_is_refused_with_the_holders_pid_until_the_lock_is_dropped() {
        let root = temp("lock");
        let new = RunDir::create(&root).expect("create");
        fs::write(new.dir.config(), "x").expect("write");
        let err = new.dir.lock().unwrap_err();
        assert!(
            matches!(err, RunDirError::Locked { pid: Some(p), .. } if p == std::process::id()),
            "{err}"
        );
        assert!(
            err.to_string()
                .contains(&format!("PID {}", std::process::id()))
        );
        drop(new.lock);
        let lock = new.dir.lock().expect("free after drop");
        assert!(matches!(new.dir.lock(), Err(RunDirError::Locked { .. })));
        drop(lock);
    }

    #[test]
    fn a_failed_start_leaves_nothing_and_a_dead_claim_is_taken_over() {
        let root = temp("abandon");
        let new = RunDir::create(&root).expect("create");
        fs::write(new.dir.seed(), "1").expect("write");
        new.abandon();
        assert!(!root.exists(), "the directory the start made is gone");
        // A start killed between the claim and the config leaves only `.aec-run`.
        fs::create_dir_all(&root).expect("dir");
        fs::write(root.join(".aec-run"), "999999\n").expect("claim");
        let new = RunDir::create(&root).expect("a dead claim is taken over");
        assert!(matches!(
            RunDir::create(&root),
            Err(RunDirError::Exists { .. })
        ));
        drop(new);
    }

    #[test]
    fn out_naming_a_file_is_a_clear_error() {
        let root = temp("file");
        fs::write(&root, "not a directory").expect("write");
        let err = RunDir::create(&root).unwrap_err();
        assert!(matches!(err, RunDirError::NotADirectory { .. }), "{err}");
        let _ = fs::remove_file(&root);
    }

    #[test]
    fn stale_temporaries_are_removed() {
        let root = temp("stale");
        let new = RunDir::create(&root).expect("create");
        fs::write(root.join("checkpoint.bin.tmp"), "half").expect("write");
        let removed = new.dir.remove_stale_temporaries(&new.lock).expect("clean");
        assert_eq!(removed, vec![root.join("checkpoint.bin.tmp")]);
        assert!(root.join(".aec-run").exists());
        let snapshot = new.dir.dictionary_snapshot("fine", 40);
        fs::create_dir_all(new.dir.dictionaries()).expect("dir");
        fs::write(&snapshot, "whole").expect("write");
        let half = root.join("dictionaries/fine_000000000080.npy.tmp");
        fs::write(&half, "half").expect("write");
        let removed = new.dir.remove_stale_temporaries(&new.lock).expect("clean");
        assert_eq!(removed, vec![half]);
        assert!(snapshot.exists());
    }

    #[test]
    fn truncate_after_keeps_rows_up_to_the_checkpoint() {
        let root = temp("truncate");
        fs::create_dir_all(&root).expect("dir");
        let log = CsvLog::new(root.join("m.csv"), &["iteration", "value"]);
        log.append(&["10,1".into(), "20,2".into()]).expect("append");
        log.append(&["30,3".into()]).expect("append");
        assert_eq!(log.truncate_after(20).expect("truncate"), 2);
        assert_eq!(
            fs::read_to_string(log.path()).expect("read"),
            "iteration,value\n10,1\n20,2\n"
        );
        // A row cut short by a kill is dropped; a header cut short leaves no file.
        fs::write(log.path(), "iteration,value\n10,1\n20,2\n3").expect("write");
        assert_eq!(log.truncate_after(30).expect("truncate"), 2);
        fs::write(log.path(), "iteration,va").expect("write");
        assert_eq!(log.truncate_after(30).expect("truncate"), 0);
        assert!(!log.path().exists());
        fs::write(log.path(), "iteration,value\n10\n").expect("write");
        assert!(matches!(
            log.truncate_after(30),
            Err(RunDirError::Malformed { line: 2, .. })
        ));
        let other = CsvLog::new(root.join("m.csv"), &["iteration", "other"]);
        assert!(matches!(
            other.truncate_after(0),
            Err(RunDirError::Malformed { line: 1, .. })
        ));
    }
}
