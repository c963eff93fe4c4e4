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
//! Every command that writes a run holds [`RunLock`], an OS lock (`flock`) on the run directory
//! itself that a killed process releases, so two writers never share a run (a requeued cluster
//! job finds the lock of its killed predecessor gone) and no file a user deletes releases it;
//! `.aec-run` only names the writer's PID for the message of a second one. A run directory
//! holding a symlink is refused, and run files are opened for writing without following one.
//!
//! A new run starts only in a new or empty directory, or in one that holds exactly what a start
//! killed before its `config.toml` leaves (`.aec-run`, `seed`, `*.tmp` of those).
//!
//! Rows of `metrics.csv` and `tests.csv` are appended only just before a checkpoint is written;
//! rows are keyed by iteration, and [`CsvLog::truncate_after`] drops the rows past the
//! checkpoint a resumed run starts from, so a run killed at any moment resumes into the same
//! files it would have written uninterrupted.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// What a start killed before writing `config.toml` can leave in a run directory: the lock's
/// PID file, the seed, and the temporary files of the seed and the config.
const LEFT_BY_A_START: [&str; 4] = [".aec-run", "seed", "seed.tmp", "config.toml.tmp"];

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
    /// `train` was asked to start a run in a directory that holds other files than an aborted
    /// start leaves.
    #[error(
        "{path} is not empty and holds no run: it has {} (a run starts only in a new or empty \
         directory: choose another --out, or move those files away)",
        list_entries(entries)
    )]
    NotEmpty {
        /// The directory.
        path: PathBuf,
        /// Its entries (names), sorted.
        entries: Vec<String>,
    },
    /// A run directory holds a symlink, which a write would follow out of the run.
    #[error(
        "{path} is a symlink: a run directory holds its own files only (replace the link by \
         the file it points to, or remove it)"
    )]
    Symlink {
        /// The link.
        path: PathBuf,
    },
    /// A CSV file's rows up to the checkpoint are not those the run wrote (the checkpoint holds
    /// a digest of them).
    #[error(
        "{path} is not the file this run wrote up to iteration {iteration} ({reason}): a value \
         was edited, or the file or the checkpoint comes from another run; restore the run's own \
         file (the rows cannot be rebuilt from the checkpoint) or start a new run"
    )]
    RowsChanged {
        /// The file.
        path: PathBuf,
        /// The checkpoint's iteration.
        iteration: u64,
        /// What differs.
        reason: String,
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

/// `a, b and 3 more` for an error message.
fn list_entries(entries: &[String]) -> String {
    const SHOWN: usize = 5;
    let mut text = entries
        .iter()
        .take(SHOWN)
        .map(|e| format!("`{e}`"))
        .collect::<Vec<_>>()
        .join(", ");
    if entries.len() > SHOWN {
        text.push_str(&format!(" and {} more", entries.len() - SHOWN));
    }
    text
}

/// A running digest of a file's bytes (64-bit FNV-1a, and the length): what a checkpoint
/// records of the CSV rows written up to it, so that an edited value is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileDigest {
    /// Bytes digested.
    pub bytes: u64,
    /// FNV-1a of those bytes.
    pub hash: u64,
}

impl Default for FileDigest {
    fn default() -> Self {
        Self {
            bytes: 0,
            hash: 0xcbf2_9ce4_8422_2325,
        }
    }
}

impl FileDigest {
    /// The digest of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        let mut digest = Self::default();
        digest.update(bytes);
        digest
    }

    /// Extends the digest by `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.hash ^= u64::from(b);
            self.hash = self.hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self.bytes += bytes.len() as u64;
    }

    /// Checks that `text` (a file's contents) starts with the bytes this digest covers, and
    /// returns that part; `path` and `iteration` name the file and the checkpoint in errors.
    ///
    /// # Errors
    /// [`RunDirError::RowsChanged`] saying whether the file is shorter or differs.
    pub fn covered<'t>(
        &self,
        text: &'t str,
        path: &Path,
        iteration: u64,
    ) -> Result<&'t str, RunDirError> {
        let changed = |reason: String| RunDirError::RowsChanged {
            path: path.to_path_buf(),
            iteration,
            reason,
        };
        let len = usize::try_from(self.bytes).unwrap_or(usize::MAX);
        let Some(prefix) = text.get(..len) else {
            return Err(changed(format!(
                "the checkpoint covers {} bytes, the file has {}",
                self.bytes,
                text.len()
            )));
        };
        let found = Self::of(prefix.as_bytes());
        if found != *self {
            return Err(changed(format!(
                "digest {:016x} where the checkpoint records {:016x}",
                found.hash, self.hash
            )));
        }
        Ok(prefix)
    }
}

/// Opens `path` for writing without following a symlink (on Unix: `O_NOFOLLOW`, a symlink is
/// an error), so that no run file is written outside the run directory.
pub(crate) fn open_no_follow(options: &mut fs::OpenOptions, path: &Path) -> io::Result<fs::File> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW);
    }
    options.open(path).map_err(|e| {
        if fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
            io::Error::other(format!(
                "a symlink: a run file is never written through one ({e})"
            ))
        } else {
            e
        }
    })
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
        // The lock on the directory claims it atomically: of two runs started at once into the
        // same place only one gets it, the others are told which process has it. What a dead
        // start left is taken over.
        let lock = dir.lock()?;
        // Again under the lock: another start may have made it a run meanwhile.
        Self::check_contents(root)?;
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
    /// file, no other process writes it, it holds no run yet, and is new, empty, or holds only
    /// what a start killed before its `config.toml` leaves (`.aec-run`, a `seed` beside it,
    /// their `*.tmp`); [`RunDir::create`] checks again, holding the lock.
    ///
    /// A directory another process writes is refused as such, naming its PID, before whether it
    /// holds a run: `train` beside a running `train` says who writes it, as `resume` does.
    ///
    /// # Errors
    /// [`RunDirError::Locked`] naming the writer's PID, [`RunDirError::Exists`],
    /// [`RunDirError::NotEmpty`] naming what is in it, [`RunDirError::NotADirectory`] or
    /// [`RunDirError::Io`].
    pub fn check_free(root: &Path) -> Result<(), RunDirError> {
        if root.is_dir() {
            RunLock::check_unlocked(root)?;
        }
        Self::check_contents(root)
    }

    /// [`RunDir::check_free`] without the lock: what `root` holds. [`RunDir::create`] calls it
    /// holding the lock itself (a probe of the lock would find its own).
    fn check_contents(root: &Path) -> Result<(), RunDirError> {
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
        if !root.exists() {
            return Ok(());
        }
        let io_err = |source| RunDirError::Io {
            path: root.to_path_buf(),
            source,
        };
        let mut names = Vec::new();
        for entry in fs::read_dir(root).map_err(io_err)? {
            names.push(
                entry
                    .map_err(io_err)?
                    .file_name()
                    .to_string_lossy()
                    .into_owned(),
            );
        }
        // A seed without the claim beside it is not a start's: `seed` is written after it.
        let claimed = names.iter().any(|n| n == ".aec-run");
        let mut foreign: Vec<String> = names
            .into_iter()
            .filter(|n| !LEFT_BY_A_START.contains(&n.as_str()) || (n == "seed" && !claimed))
            .collect();
        if !foreign.is_empty() {
            foreign.sort();
            return Err(RunDirError::NotEmpty {
                path: root.to_path_buf(),
                entries: foreign,
            });
        }
        Ok(())
    }

    /// Takes the writer's lock of an existing run (`aec resume`).
    ///
    /// # Errors
    /// [`RunDirError::Locked`] naming the holder's PID when another process writes the run,
    /// [`RunDirError::Io`].
    /// A run directory holding a symlink (in it or in `dictionaries/`) is refused.
    ///
    /// # Errors
    /// [`RunDirError::Locked`] naming the holder's PID when another process writes the run,
    /// [`RunDirError::Symlink`], [`RunDirError::Io`].
    pub fn lock(&self) -> Result<RunLock, RunDirError> {
        let lock = RunLock::acquire(self)?;
        self.check_no_symlinks()?;
        Ok(lock)
    }

    /// Refuses a symlink among the run's files (the directory and `dictionaries/`).
    fn check_no_symlinks(&self) -> Result<(), RunDirError> {
        let io_err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RunDirError::Io { path, source }
        };
        for folder in [self.root.clone(), self.dictionaries()] {
            let is_dir = fs::symlink_metadata(&folder).is_ok_and(|m| m.is_dir());
            if !is_dir {
                continue;
            }
            for entry in fs::read_dir(&folder).map_err(io_err(&folder))? {
                let entry = entry.map_err(io_err(&folder))?;
                if entry
                    .file_type()
                    .map_err(io_err(&entry.path()))?
                    .is_symlink()
                {
                    return Err(RunDirError::Symlink { path: entry.path() });
                }
            }
        }
        Ok(())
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
        let mut file = open_no_follow(
            fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true),
            &tmp,
        )
        .map_err(io_err)?;
        file.write_all(contents).map_err(io_err)?;
        file.sync_all().map_err(io_err)?;
        fs::rename(&tmp, path).map_err(io_err)
    }
}

/// The exclusive writer's lock of a run: an OS lock on the run directory itself (released when
/// this value is dropped or the process dies; on other systems than Unix, on `.aec-run`), with
/// the holder's PID written in `.aec-run` for the error message of a second writer. Deleting
/// `.aec-run` releases nothing.
#[derive(Debug)]
pub struct RunLock {
    _file: fs::File,
}

impl RunLock {
    /// What the OS lock is taken on: the directory itself (on other systems than Unix,
    /// `.aec-run`, created if `create`).
    fn lockable(root: &Path, create: bool) -> Result<Option<fs::File>, RunDirError> {
        #[cfg(unix)]
        {
            let _ = create;
            fs::File::open(root)
                .map(Some)
                .map_err(|source| RunDirError::Io {
                    path: root.to_path_buf(),
                    source,
                })
        }
        #[cfg(not(unix))]
        {
            let path = root.join(".aec-run");
            match fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(create)
                .truncate(false)
                .open(&path)
            {
                Ok(file) => Ok(Some(file)),
                Err(e) if !create && e.kind() == io::ErrorKind::NotFound => Ok(None),
                Err(source) => Err(RunDirError::Io { path, source }),
            }
        }
    }

    /// Takes the OS lock of `locked`, or says who holds it.
    fn try_lock(root: &Path, locked: &fs::File) -> Result<(), RunDirError> {
        match locked.try_lock() {
            Ok(()) => Ok(()),
            Err(fs::TryLockError::WouldBlock) => {
                let pid = fs::read_to_string(root.join(".aec-run"))
                    .ok()
                    .and_then(|text| text.trim().parse().ok());
                Err(RunDirError::Locked {
                    path: root.to_path_buf(),
                    pid,
                })
            }
            Err(fs::TryLockError::Error(source)) => Err(RunDirError::Io {
                path: root.join(".aec-run"),
                source,
            }),
        }
    }

    /// Checks, taking the lock and releasing it at once, that no other process writes the run
    /// in `root` (a directory); changes nothing. (A writer that starts in that very instant is
    /// refused as if the directory were in use; flock has no test that takes nothing.)
    ///
    /// # Errors
    /// [`RunDirError::Locked`] naming the holder's PID, [`RunDirError::Io`].
    fn check_unlocked(root: &Path) -> Result<(), RunDirError> {
        match Self::lockable(root, false)? {
            Some(file) => Self::try_lock(root, &file),
            None => Ok(()),
        }
    }

    fn acquire(dir: &RunDir) -> Result<Self, RunDirError> {
        let path = dir.lock_file();
        let locked = Self::lockable(&dir.root, true)?.ok_or_else(|| RunDirError::Io {
            path: path.clone(),
            source: io::ErrorKind::NotFound.into(),
        })?;
        Self::try_lock(&dir.root, &locked)?;
        let io_err = |source| RunDirError::Io {
            path: path.clone(),
            source,
        };
        let mut pid = open_no_follow(
            fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(false),
            &path,
        )
        .map_err(io_err)?;
        pid.set_len(0).map_err(io_err)?;
        pid.write_all(format!("{}\n", std::process::id()).as_bytes())
            .map_err(io_err)?;
        Ok(Self { _file: locked })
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
        self.append_digested(rows, &mut FileDigest::default())
    }

    /// Appends rows as [`CsvLog::append`] does and extends `digest` by the bytes written.
    ///
    /// # Errors
    /// [`RunDirError::Io`] (a symlink in the file's place is one).
    pub fn append_digested(
        &self,
        rows: &[String],
        digest: &mut FileDigest,
    ) -> Result<(), RunDirError> {
        let io_err = |source| RunDirError::Io {
            path: self.path.clone(),
            source,
        };
        let is_new = fs::symlink_metadata(&self.path).is_err();
        let mut file = open_no_follow(fs::OpenOptions::new().create(true).append(true), &self.path)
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
        file.sync_data().map_err(io_err)?;
        digest.update(text.as_bytes());
        Ok(())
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
        // A start beside a live one is told who has the directory.
        let err = RunDir::create(&root).unwrap_err();
        assert!(
            matches!(err, RunDirError::Locked { pid: Some(p), .. } if p == std::process::id()),
            "{err}"
        );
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
