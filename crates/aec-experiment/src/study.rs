//! Studies: an experiment of the paper as conditions x seeds of runs, defined in one TOML file
//! (`studies/` holds the paper's), run as members into one directory.
//!
//! ```toml
//! description = "Figure 8: the ablations against the standard agent"
//! paper = "NFS and CAS track worse than STD ..."   # what the paper reports, shown in the report
//! base = "../configs/paper.toml"   # optional: a configuration file under every condition
//! config = { testing = { iterations = 10 } }        # optional: inline keys on top of it
//! seeds = 3                        # 1, 2, 3 (or a list: [1, 5, 9])
//! length = 500000                  # optional: training.iterations of every trained member
//! include = ["paper-figure5a.toml"]  # optional: other studies whose members this one holds
//!
//! [[conditions]]
//! name = "STD"                     # the directory OUT/STD/seed-<n>
//!
//! [[conditions]]
//! name = "NFS"
//! presets = ["../configs/nfs.toml"]   # layers, relative to this file, in order
//! config = { sparse = { atoms_per_patch = 10 } }   # inline keys on top of the presets
//!
//! [[conditions]]
//! name = "sphere"
//! evaluate = "STD"                 # test-only: STD's trained model of the same seed, tested
//! presets = ["../configs/sphere.toml"]   # with these changes (world.stimulus, textures, ...)
//!
//! [[conditions]]
//! name = "STD-then-NFS"
//! continue = "STD"                 # continued training: STD's final model of the same seed,
//! presets = ["../configs/nfs.toml"]   # trained on with these changes (`aec continue`)
//! ```
//!
//! A condition's configuration is the paper's defaults, then `base`, `config`, its presets,
//! its own `config`, the study options' `--set` keys and the length; tables merge key by key,
//! arrays (`[[scales]]`) are replaced whole. Every member's configuration is built and checked
//! when the study is loaded, so a bad preset or key is reported, naming the file and the
//! condition, before anything runs. A test-only (`evaluate`) or continued (`continue`)
//! condition lays its presets and `config` on its source's configuration instead of the base:
//! what the source changed stays changed unless the condition sets it back (a recovery from
//! monocular deprivation must take the blur off). Conditions of the same name in included studies must be the
//! same experiment; their seeds are pooled, so a union of studies runs every member once.
//!
//! A study directory holds `study.json` (the resolved members, written before anything runs)
//! and a run directory per member. Running a member is idempotent: a finished member is left
//! as it is, an interrupted one resumes from its checkpoint (the exact resume of
//! [`Trainer::resume`]), a new one starts; so a study can be killed and run again at any
//! moment, here or as a SLURM job array.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::config::{ExperimentConfig, ValidConfig, assignment_layer, merge_layer, read_layer};
use crate::continuation;
use crate::error::{ConfigError, ExperimentError};
use crate::evaluation::{self, EvaluationEnd};
use crate::run_dir::{RunDir, RunDirError};
use crate::training::{Progress, RunEnd, Trainer, test_iterations};

/// Most members a study may have.
pub const MAX_MEMBERS: usize = 10_000;
/// Largest study file (the paper's are about 2 KiB).
pub const MAX_STUDY_BYTES: u64 = 1 << 20;
/// The resolved study in a study directory.
pub const STUDY_FILE: &str = "study.json";

/// A study that cannot be loaded, stored or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A study file could not be read.
    #[error("cannot read study {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A study file is not a valid study (syntax, unknown key, wrong type, include cycle).
    #[error("study {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong (names the key and line).
        message: String,
    },
    /// A condition is not well formed (its name, its seeds, its source).
    #[error("study {path}, condition `{condition}`: {message}")]
    Condition {
        /// The study file that defines it.
        path: PathBuf,
        /// The condition.
        condition: String,
        /// What is wrong.
        message: String,
    },
    /// A condition's configuration is not valid.
    #[error("study {path}, condition `{condition}`: {source}")]
    Config {
        /// The study file that defines it.
        path: PathBuf,
        /// The condition.
        condition: String,
        /// The configuration's error (names the key).
        source: Box<ExperimentError>,
    },
    /// A study option (`--set`, `--length`, `--seeds`) that cannot be used.
    #[error("study option {option}: {message}")]
    Option {
        /// The option as given.
        option: String,
        /// What is wrong.
        message: String,
    },
    /// The study directory holds a member of the same name with another configuration.
    #[error(
        "{path} already holds member {member} with another configuration ({} differ): run the \
         changed study into a new directory",
        keys.join(", ")
    )]
    MemberChanged {
        /// The study directory.
        path: PathBuf,
        /// The member.
        member: String,
        /// The keys that differ.
        keys: Vec<String>,
    },
    /// A member's directory holds a run that is not the member (another configuration or
    /// seed: copied in, or left by another study).
    #[error(
        "{path} holds a run that is not member {member} of this study: {reason} (move it away; \
         the study then runs the member anew)"
    )]
    MemberForeign {
        /// The member's directory.
        path: PathBuf,
        /// The member.
        member: String,
        /// What differs.
        reason: String,
    },
    /// The directory holds no study.
    #[error("{path} is not a study directory (it has no {STUDY_FILE}; `aec study run` makes one)")]
    NotAStudy {
        /// The directory.
        path: PathBuf,
    },
    /// `study.json` cannot be read back.
    #[error("{path}: {message}")]
    Stored {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// No member of that name, or index out of range.
    #[error("study {path} has no member {member}")]
    NoSuchMember {
        /// The study directory.
        path: PathBuf,
        /// The name or index asked for.
        member: String,
    },
    /// A member pattern (`aec study run --only`) that no member matches.
    #[error(
        "no member of the study matches `{pattern}` (members are named condition/seed-n, e.g. {example}; `*` matches any characters)"
    )]
    NoMatchingMember {
        /// The pattern.
        pattern: String,
        /// The first member's name.
        example: String,
    },
    /// A test-only member whose trained member has not finished.
    #[error("member {member} tests {source_member}, which has not finished training")]
    SourceNotFinished {
        /// The test-only member.
        member: String,
        /// The trained member it needs.
        source_member: String,
    },
    /// From running a member.
    #[error("member {member}: {source}")]
    Run {
        /// The member.
        member: String,
        /// What went wrong.
        source: Box<ExperimentError>,
    },
    /// Writing `study.json`.
    #[error(transparent)]
    RunDir(#[from] RunDirError),
}

/// How the command line changes a study: the short form of an experiment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StudyOptions {
    /// `training.iterations` of every trained member (`--length`).
    pub length: Option<u64>,
    /// Seeds 1..=n for every condition (`--seeds`).
    pub seeds: Option<u64>,
    /// Keys set in every condition, after its presets (`--set key=value`).
    pub set: toml::Table,
}

impl StudyOptions {
    /// Adds `key=value` (a dotted key, a TOML value; a bare word is a string) to [`Self::set`].
    ///
    /// # Errors
    /// [`StudyError::Option`] for a missing `=`, an empty key or a value that is not TOML.
    pub fn set_key(&mut self, assignment: &str) -> Result<(), StudyError> {
        let layer = assignment_layer(assignment).map_err(|e| StudyError::Option {
            option: format!("--set {assignment}"),
            message: match e {
                ConfigError::Assignment { problem, .. } => problem.to_owned(),
                other => other.to_string(),
            },
        })?;
        merge_layer(&mut self.set, &layer);
        Ok(())
    }
}

/// Seeds as a study file gives them: a count (1..=n) or a list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum SeedsFile {
    Count(u64),
    List(Vec<u64>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    description: Option<String>,
    paper: Option<String>,
    #[serde(default)]
    include: Vec<PathBuf>,
    base: Option<PathBuf>,
    #[serde(default)]
    config: toml::Table,
    seeds: Option<SeedsFile>,
    length: Option<u64>,
    #[serde(default)]
    conditions: Vec<ConditionFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConditionFile {
    name: String,
    label: Option<String>,
    paper: Option<String>,
    #[serde(default)]
    presets: Vec<PathBuf>,
    #[serde(default)]
    config: toml::Table,
    seeds: Option<SeedsFile>,
    evaluate: Option<String>,
    #[serde(rename = "continue")]
    continues: Option<String>,
}

/// A resolved study: its sections (the study files it is made of) and its members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// The study's name (its file's stem).
    pub name: String,
    /// One section per study file with conditions, the including file's own last.
    pub sections: Vec<Section>,
    /// Every member once, in the order of the sections.
    pub members: Vec<Member>,
}

/// The conditions of one study file, for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// The study file's stem (`paper-figure8`).
    pub study: String,
    /// Its description.
    pub description: Option<String>,
    /// What the paper reports for it.
    pub paper: Option<String>,
    /// Its conditions, in the file's order (the first is the reference of the comparisons).
    pub conditions: Vec<Condition>,
}

/// A condition of a section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// The name (its members' directory).
    pub name: String,
    /// The label in figures (the name if none).
    pub label: String,
    /// What the paper reports for it.
    pub paper: Option<String>,
    /// The trained condition a test-only condition tests.
    pub evaluate: Option<String>,
    /// The trained condition a continued condition trains on from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continues: Option<String>,
    /// Its seeds.
    pub seeds: Vec<u64>,
}

/// What a member does.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MemberKind {
    /// Trains a run (with its test points).
    Train,
    /// Tests the trained model of `source` (a condition) of the same seed.
    Evaluate {
        /// The trained condition.
        source: String,
    },
    /// Trains on from the final model of `source` (a trained condition) of the same seed
    /// ([`Trainer::continue_from`]).
    Continue {
        /// The trained condition.
        source: String,
    },
}

/// One condition x seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    /// The condition.
    pub condition: String,
    /// The run seed.
    pub seed: u64,
    /// Train or test only.
    pub kind: MemberKind,
    /// The resolved configuration, checked.
    pub config: ValidConfig,
}

impl Member {
    /// `condition/seed-n`.
    pub fn id(&self) -> String {
        member_id(&self.condition, self.seed)
    }

    /// The member's run directory in the study directory `root`.
    pub fn dir(&self, root: &Path) -> PathBuf {
        root.join(&self.condition)
            .join(format!("seed-{}", self.seed))
    }

    /// The trained member a test-only or continued member starts from (`None` for a member
    /// trained from scratch).
    pub fn source_id(&self) -> Option<String> {
        match &self.kind {
            MemberKind::Train => None,
            MemberKind::Evaluate { source } | MemberKind::Continue { source } => {
                Some(member_id(source, self.seed))
            }
        }
    }

    /// Whether the member trains (from scratch or continued).
    pub fn trains(&self) -> bool {
        !matches!(self.kind, MemberKind::Evaluate { .. })
    }
}

/// Sets `training.iterations` of the layer `table` to the study's length.
fn set_length(table: &mut toml::Table, length: u64) -> Result<(), StudyError> {
    let training = table
        .entry("training")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(training) = training {
        let length = i64::try_from(length).map_err(|_| StudyError::Option {
            option: format!("length {length}"),
            message: "too large".into(),
        })?;
        training.insert("iterations".into(), toml::Value::Integer(length));
    }
    Ok(())
}

fn member_id(condition: &str, seed: u64) -> String {
    format!("{condition}/seed-{seed}")
}

/// Whether `text` matches `pattern`, in which `*` stands for any run of characters (none too).
fn matches_glob(pattern: &str, text: &str) -> bool {
    let mut parts = pattern.split('*');
    let first = parts.next().unwrap_or_default();
    let Some(mut rest) = text.strip_prefix(first) else {
        return false;
    };
    let parts: Vec<&str> = parts.collect();
    let Some((last, middle)) = parts.split_last() else {
        return rest.is_empty();
    };
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    rest.ends_with(last)
}

/// Where a member is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemberState {
    /// Not started.
    Waiting,
    /// A test-only member whose trained member has not finished.
    Blocked,
    /// Started, not finished (interrupted, or running now: [`Study::is_running`]).
    Partial,
    /// Done.
    Finished,
}

impl MemberState {
    /// A word for tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Waiting => "waiting",
            Self::Blocked => "blocked",
            Self::Partial => "partial",
            Self::Finished => "finished",
        }
    }
}

/// A member's state and how far it got.
#[derive(Debug, Clone, PartialEq)]
pub struct MemberStatus {
    /// Where it is.
    pub state: MemberState,
    /// Training iterations of its last checkpoint (0 for a test-only member).
    pub iteration: u64,
    /// Training iterations of the whole member.
    pub total: u64,
    /// Median |vergence error| (deg) of its last test point, if any.
    pub vergence: Option<f64>,
}

/// How [`Study::run_member`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemberEnd {
    /// The member was already finished; nothing was run.
    AlreadyFinished,
    /// The member ran to its end.
    Finished,
    /// The interrupt flag stopped it (a checkpoint is written; running it again resumes).
    Interrupted,
}

fn read_study_file(path: &Path) -> Result<StudyFile, StudyError> {
    let text = crate::input::read_text(path, MAX_STUDY_BYTES).map_err(|e| match e {
        crate::input::TextError::Io(source) => StudyError::Read {
            path: path.to_path_buf(),
            source,
        },
        crate::input::TextError::TooLarge { bytes, .. } => StudyError::Parse {
            path: path.to_path_buf(),
            message: format!(
                "{bytes} bytes or more, more than the {MAX_STUDY_BYTES} a study may have"
            ),
        },
    })?;
    toml::from_str(&text).map_err(|e| StudyError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn seeds_of(seeds: Option<&SeedsFile>) -> Vec<u64> {
    match seeds {
        None => vec![1],
        Some(SeedsFile::Count(n)) => (1..=*n).collect(),
        Some(SeedsFile::List(list)) => list.clone(),
    }
}

fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// A condition as one file defines it, before the union.
struct Resolved {
    file: PathBuf,
    condition: Condition,
    kind: MemberKind,
    /// `None` until the trained condition it evaluates or continues is resolved.
    config: Option<ValidConfig>,
}

/// The keys in which two resolved conditions' configurations differ (none when either is
/// unresolved).
fn changed_keys(a: Option<&ValidConfig>, b: Option<&ValidConfig>) -> Vec<String> {
    match (a, b) {
        (Some(a), Some(b)) => a.config().changed_keys(b.config()).unwrap_or_default(),
        _ => Vec::new(),
    }
}

/// Loads a study file and what it includes.
struct Loader<'a> {
    options: &'a StudyOptions,
    stack: Vec<PathBuf>,
    sections: Vec<Section>,
    conditions: Vec<Resolved>,
}

impl Loader<'_> {
    fn load(&mut self, path: &Path) -> Result<(), StudyError> {
        let canonical = std::fs::canonicalize(path).map_err(|source| StudyError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if self.stack.contains(&canonical) {
            return Err(StudyError::Parse {
                path: path.to_path_buf(),
                message: "includes itself (an include cycle)".into(),
            });
        }
        let file = read_study_file(path)?;
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        self.stack.push(canonical);
        for include in &file.include {
            self.load(&dir.join(include))?;
        }
        self.stack.pop();
        if file.conditions.is_empty() {
            if file.include.is_empty() {
                return Err(StudyError::Parse {
                    path: path.to_path_buf(),
                    message: "no [[conditions]] and nothing included".into(),
                });
            }
            return Ok(());
        }
        let mut base = toml::Table::new();
        if let Some(b) = &file.base {
            let layer = read_layer(&dir.join(b)).map_err(|e| StudyError::Parse {
                path: path.to_path_buf(),
                message: format!("base: {e}"),
            })?;
            merge_layer(&mut base, &layer);
        }
        merge_layer(&mut base, &file.config);
        let mut section = Section {
            study: stem(path),
            description: file.description.clone(),
            paper: file.paper.clone(),
            conditions: Vec::new(),
        };
        let first = self.conditions.len();
        for c in &file.conditions {
            let resolved = self.condition(path, &dir, &file, &base, c)?;
            if section.conditions.iter().any(|x| x.name == c.name) {
                return Err(StudyError::Condition {
                    path: path.to_path_buf(),
                    condition: c.name.clone(),
                    message: "defined twice in this file".into(),
                });
            }
            section.conditions.push(resolved.condition.clone());
            self.conditions.push(resolved);
        }
        // Test-only and continued conditions take their source's configuration (of this
        // file or an included one).
        for i in first..self.conditions.len() {
            let (source, continued) = match self.conditions[i].kind.clone() {
                MemberKind::Train => continue,
                MemberKind::Evaluate { source } => (source, false),
                MemberKind::Continue { source } => (source, true),
            };
            let key = if continued { "continue" } else { "evaluate" };
            let name = self.conditions[i].condition.name.clone();
            let fail = |message: String| StudyError::Condition {
                path: path.to_path_buf(),
                condition: name.clone(),
                message,
            };
            let Some((trained, Some(trained_config))) = self
                .conditions
                .iter()
                .find(|r| r.condition.name == source && r.kind == MemberKind::Train)
                .map(|r| (r, r.config.as_ref()))
            else {
                return Err(fail(format!(
                    "{key} = \"{source}\" names no trained condition of this study (one trained from scratch)"
                )));
            };
            // Conditions were resolved in the file's order.
            let mut layers = self.layers(path, &dir, &file.conditions[i - first])?;
            let config = if continued {
                if let Some(length) = self.options.length.or(file.length) {
                    set_length(&mut layers, length)?;
                }
                continuation::continuation_config(trained_config, &layers, &name)
            } else {
                evaluation::evaluation_config(trained_config, &layers, &name)
            }
            .map_err(|source| StudyError::Config {
                path: path.to_path_buf(),
                condition: name.clone(),
                source: Box::new(source),
            })?;
            let missing: Vec<u64> = self.conditions[i]
                .condition
                .seeds
                .iter()
                .copied()
                .filter(|s| !trained.condition.seeds.contains(s))
                .collect();
            if !missing.is_empty() {
                return Err(fail(format!(
                    "{} seeds {missing:?} that condition {source} does not train",
                    if continued { "continues" } else { "tests" }
                )));
            }
            self.conditions[i].config = Some(config);
        }
        self.sections.push(section);
        Ok(())
    }

    /// The layers a condition lays on its base (a trained condition) or on its trained
    /// condition's configuration (a test-only one): its presets, its `config` and the options'
    /// keys. A test-only condition's source holds the options' keys already, so those of the
    /// model change nothing there.
    fn layers(
        &self,
        path: &Path,
        dir: &Path,
        c: &ConditionFile,
    ) -> Result<toml::Table, StudyError> {
        let mut table = toml::Table::new();
        for preset in &c.presets {
            let layer = read_layer(&dir.join(preset)).map_err(|e| StudyError::Config {
                path: path.to_path_buf(),
                condition: c.name.clone(),
                source: Box::new(e.into()),
            })?;
            merge_layer(&mut table, &layer);
        }
        merge_layer(&mut table, &c.config);
        merge_layer(&mut table, &self.options.set);
        Ok(table)
    }

    fn condition(
        &self,
        path: &Path,
        dir: &Path,
        file: &StudyFile,
        base: &toml::Table,
        c: &ConditionFile,
    ) -> Result<Resolved, StudyError> {
        let fail = |message: String| StudyError::Condition {
            path: path.to_path_buf(),
            condition: c.name.clone(),
            message,
        };
        let valid_name = !c.name.is_empty()
            && !c.name.starts_with('.')
            && c.name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.+".contains(ch));
        if !valid_name {
            return Err(fail(
                "a condition's name is a directory name: letters, digits and - _ . + only".into(),
            ));
        }
        let count = match (self.options.seeds, c.seeds.as_ref().or(file.seeds.as_ref())) {
            (Some(n), _) => n,
            (None, Some(SeedsFile::Count(n))) => *n,
            (None, Some(SeedsFile::List(list))) => list.len() as u64,
            (None, None) => 1,
        };
        if count > MAX_MEMBERS as u64 {
            return Err(fail(format!(
                "{count} seeds, more than the {MAX_MEMBERS} members a study may have"
            )));
        }
        let mut seeds = match self.options.seeds {
            Some(n) => (1..=n).collect(),
            None => seeds_of(c.seeds.as_ref().or(file.seeds.as_ref())),
        };
        seeds.sort_unstable();
        seeds.dedup();
        if seeds.is_empty() {
            return Err(fail("no seeds".into()));
        }
        let kind = match (&c.evaluate, &c.continues) {
            (Some(_), Some(_)) => {
                return Err(fail(
                    "evaluate and continue exclude each other: a condition tests a trained \
                     model or trains it on"
                        .into(),
                ));
            }
            (Some(source), None) => MemberKind::Evaluate {
                source: source.clone(),
            },
            (None, Some(source)) => MemberKind::Continue {
                source: source.clone(),
            },
            (None, None) => MemberKind::Train,
        };
        let condition = Condition {
            name: c.name.clone(),
            label: c.label.clone().unwrap_or_else(|| c.name.clone()),
            paper: c.paper.clone(),
            evaluate: c.evaluate.clone(),
            continues: c.continues.clone(),
            seeds,
        };
        if !matches!(kind, MemberKind::Train) {
            // Resolved once every condition of the file is known.
            return Ok(Resolved {
                file: path.to_path_buf(),
                condition,
                kind,
                config: None,
            });
        }
        let mut table = base.clone();
        merge_layer(&mut table, &self.layers(path, dir, c)?);
        if let Some(length) = self.options.length.or(file.length) {
            set_length(&mut table, length)?;
        }
        let config =
            ExperimentConfig::from_table(table, &c.name).map_err(|e| StudyError::Config {
                path: path.to_path_buf(),
                condition: c.name.clone(),
                source: Box::new(ExperimentError::Config(e)),
            })?;
        config.check_memory().map_err(|e| StudyError::Config {
            path: path.to_path_buf(),
            condition: c.name.clone(),
            source: Box::new(e.into()),
        })?;
        Ok(Resolved {
            file: path.to_path_buf(),
            condition,
            kind,
            config: Some(config),
        })
    }
}

impl Study {
    /// Loads the study file `path` (and the files it includes), resolving and checking every
    /// member's configuration.
    ///
    /// # Errors
    /// [`StudyError`], naming the file, the condition and the key at fault.
    pub fn load(path: &Path, options: &StudyOptions) -> Result<Self, StudyError> {
        let mut loader = Loader {
            options,
            stack: Vec::new(),
            sections: Vec::new(),
            conditions: Vec::new(),
        };
        loader.load(path)?;
        let mut members: Vec<Member> = Vec::new();
        let mut ids: std::collections::HashSet<(&str, u64)> = std::collections::HashSet::new();
        let mut defined: Vec<&Resolved> = Vec::new();
        for r in &loader.conditions {
            if let Some(other) = defined
                .iter()
                .find(|d| d.condition.name == r.condition.name)
            {
                if other.kind != r.kind || other.config != r.config {
                    let keys = changed_keys(other.config.as_ref(), r.config.as_ref());
                    return Err(StudyError::Condition {
                        path: r.file.clone(),
                        condition: r.condition.name.clone(),
                        message: format!(
                            "defined differently in {} ({}): a condition is one experiment \
                             in every study that names it",
                            other.file.display(),
                            if keys.is_empty() {
                                "trained in one, test-only in the other".to_owned()
                            } else {
                                format!("{} differ", keys.join(", "))
                            }
                        ),
                    });
                }
            } else {
                defined.push(r);
            }
            for &seed in &r.condition.seeds {
                if !ids.insert((r.condition.name.as_str(), seed)) {
                    continue;
                }
                if members.len() == MAX_MEMBERS {
                    return Err(StudyError::Parse {
                        path: path.to_path_buf(),
                        message: format!("more than the {MAX_MEMBERS} members a study may have"),
                    });
                }
                let Some(config) = r.config.clone() else {
                    return Err(StudyError::Condition {
                        path: r.file.clone(),
                        condition: r.condition.name.clone(),
                        message: "its trained condition was never resolved".into(),
                    });
                };
                members.push(Member {
                    condition: r.condition.name.clone(),
                    seed,
                    kind: r.kind.clone(),
                    config,
                });
            }
        }
        Ok(Self {
            name: stem(path),
            sections: loader.sections,
            members,
        })
    }

    /// Reads the study stored in the study directory `root`.
    ///
    /// # Errors
    /// [`StudyError::NotAStudy`] or [`StudyError::Stored`].
    pub fn open(root: &Path) -> Result<Self, StudyError> {
        let path = root.join(STUDY_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                StudyError::NotAStudy {
                    path: root.to_path_buf(),
                }
            } else {
                StudyError::Read {
                    path: path.clone(),
                    source: e,
                }
            }
        })?;
        // Every member's configuration is checked as it is read (`ValidConfig`'s serde form).
        serde_json::from_str(&text).map_err(|e| StudyError::Stored {
            path: path.clone(),
            message: e.to_string(),
        })
    }

    /// Writes the study into the study directory `root` (created if needed). If `root` holds a
    /// study already, the two are joined: members of both must have the same configuration,
    /// new members and sections are added.
    ///
    /// # Errors
    /// [`StudyError::MemberChanged`], or those of [`Study::open`] and the write.
    pub fn store(&self, root: &Path) -> Result<Self, StudyError> {
        std::fs::create_dir_all(root).map_err(|source| RunDirError::Io {
            path: root.to_path_buf(),
            source,
        })?;
        let joined = if root.join(STUDY_FILE).exists() {
            let mut stored = Self::open(root)?;
            for member in &self.members {
                match stored.members.iter().find(|m| m.id() == member.id()) {
                    Some(old) if old.kind != member.kind || old.config != member.config => {
                        let keys = old
                            .config
                            .config()
                            .changed_keys(member.config.config())
                            .unwrap_or_default();
                        return Err(StudyError::MemberChanged {
                            path: root.to_path_buf(),
                            member: member.id(),
                            keys: if keys.is_empty() {
                                vec!["kind".to_owned()]
                            } else {
                                keys
                            },
                        });
                    }
                    Some(_) => {}
                    None => stored.members.push(member.clone()),
                }
            }
            for section in &self.sections {
                match stored
                    .sections
                    .iter_mut()
                    .find(|s| s.study == section.study)
                {
                    Some(old) => *old = section.clone(),
                    None => stored.sections.push(section.clone()),
                }
            }
            stored
        } else {
            self.clone()
        };
        let text = serde_json::to_string_pretty(&joined).map_err(|e| StudyError::Stored {
            path: root.join(STUDY_FILE),
            message: e.to_string(),
        })?;
        RunDir::write_atomic(&root.join(STUDY_FILE), text.as_bytes())?;
        Ok(joined)
    }

    /// The member `condition/seed-n`.
    pub fn member(&self, id: &str) -> Option<&Member> {
        self.members.iter().find(|m| m.id() == id)
    }

    /// The members whose `condition/seed-n` matches one of `patterns` (`*` stands for any run
    /// of characters: `strabismus-*/seed-2`, `normal/*`), with the members they start from (a
    /// continued member's source, a test-only member's trained member), in the order of the
    /// study.
    ///
    /// # Errors
    /// [`StudyError::NoMatchingMember`] for a pattern no member matches.
    pub fn select(&self, patterns: &[String]) -> Result<Vec<&Member>, StudyError> {
        let mut chosen = vec![false; self.members.len()];
        for pattern in patterns {
            let mut any = false;
            for (i, m) in self.members.iter().enumerate() {
                if matches_glob(pattern, &m.id()) {
                    chosen[i] = true;
                    any = true;
                }
            }
            if !any {
                return Err(StudyError::NoMatchingMember {
                    pattern: pattern.clone(),
                    example: self.members.first().map(Member::id).unwrap_or_default(),
                });
            }
        }
        // A source is trained from scratch (a study refuses chains), so one pass brings all.
        for i in 0..chosen.len() {
            if chosen[i]
                && let Some(source) = self.members[i].source_id()
                && let Some(j) = self.members.iter().position(|m| m.id() == source)
            {
                chosen[j] = true;
            }
        }
        Ok(self
            .members
            .iter()
            .zip(chosen)
            .filter_map(|(m, c)| c.then_some(m))
            .collect())
    }

    /// The members trained from scratch (`first`), or those that start from one of them
    /// (test-only and continued members): a SLURM script's two arrays, the second after the
    /// first.
    pub fn members_of_kind(&self, first: bool) -> Vec<&Member> {
        self.members
            .iter()
            .filter(|m| m.source_id().is_none() == first)
            .collect()
    }

    /// The members of the conditions named, in the order of the study.
    pub fn condition_members(&self, condition: &str) -> Vec<&Member> {
        self.members
            .iter()
            .filter(|m| m.condition == condition)
            .collect()
    }

    /// The names of every condition, in the order of the study.
    pub fn condition_names(&self) -> Vec<String> {
        let mut seen = BTreeSet::new();
        self.members
            .iter()
            .filter(|m| seen.insert(m.condition.clone()))
            .map(|m| m.condition.clone())
            .collect()
    }

    /// Where `member` is in the study directory `root`, read from its files without taking
    /// any lock (a member being written by another process is read as it was at its last
    /// checkpoint).
    pub fn status(&self, root: &Path, member: &Member) -> MemberStatus {
        let dir = member.dir(root);
        let total = if member.trains() {
            member.config.config().training.iterations
        } else {
            0
        };
        let mut status = MemberStatus {
            state: MemberState::Waiting,
            iteration: 0,
            total,
            vergence: None,
        };
        if dir.join("config.toml").exists() && self.foreign(root, member).is_some() {
            // Never counted as done: running it names the difference.
            status.state = MemberState::Partial;
            return status;
        }
        if member.source_id().is_some() && !dir.join("config.toml").exists() {
            let source = member
                .source_id()
                .and_then(|id| self.member(&id))
                .map(|s| self.status(root, s).state);
            if source != Some(MemberState::Finished) {
                status.state = MemberState::Blocked;
                return status;
            }
        }
        if !member.trains() {
            if let Ok(Some(record)) = evaluation::read_record(&dir) {
                status.state = MemberState::Finished;
                status.iteration = record.source_iteration;
                status.vergence = Some(record.summary.vergence.median);
                return status;
            }
            let source = member
                .source_id()
                .and_then(|id| self.member(&id))
                .map(|s| self.status(root, s).state);
            if source != Some(MemberState::Finished) {
                status.state = MemberState::Blocked;
                return status;
            }
        }
        if !dir.join("config.toml").exists() {
            return status;
        }
        status.state = MemberState::Partial;
        if let Some(summary) = read_summary(&dir) {
            status.iteration = summary.iterations_done;
            status.vergence = summary.tests.last().map(|t| t.vergence.median);
            let points = test_iterations(&member.config.config().training).len();
            // The summary says so, and the files the readers need are there (a deleted
            // `metrics.csv` leaves the member partial: resuming it names what is missing).
            let files = ["metrics.csv", "tests.csv", "checkpoint.bin"];
            if member.trains()
                && summary.iterations_done >= summary.iterations_total
                && summary.tests.len() >= points
                && files.iter().all(|f| dir.join(f).is_file())
            {
                status.state = MemberState::Finished;
                return status;
            }
        }
        status
    }

    /// Why the run in `member`'s directory is not the member, if it is not: its `config.toml`
    /// differs from the study's resolved configuration of the member, or its seed from the
    /// member's. `None` when it is the member, or the directory holds no run.
    pub fn foreign(&self, root: &Path, member: &Member) -> Option<String> {
        let dir = member.dir(root);
        let run = RunDir::open(&dir).ok()?;
        let stored = match ExperimentConfig::load(&run.config()) {
            Ok(config) => config,
            Err(e) => return Some(format!("its config.toml cannot be read ({e})")),
        };
        match stored.config().changed_keys(member.config.config()) {
            Ok(keys) if !keys.is_empty() => {
                return Some(format!(
                    "its config.toml differs from the study's in {}",
                    keys.join(", ")
                ));
            }
            Ok(_) => {}
            Err(e) => return Some(format!("its config.toml cannot be compared ({e})")),
        }
        match run.read_seed() {
            Ok(seed) if seed != member.seed => Some(format!(
                "its seed is {seed}, the member's is {}",
                member.seed
            )),
            Ok(_) => None,
            Err(e) => Some(format!("its seed cannot be read ({e})")),
        }
    }

    /// Whether another process holds `member`'s lock (runs it now). It takes the lock for an
    /// instant to find out, so a process starting the member in that instant fails with
    /// [`RunDirError::Locked`]: for `aec study status`, not for a process that runs members.
    pub fn is_running(&self, root: &Path, member: &Member) -> bool {
        RunDir::open(&member.dir(root))
            .is_ok_and(|run| matches!(run.lock(), Err(RunDirError::Locked { .. })))
    }

    /// Runs `member` in the study directory `root`: starts it, resumes it, or leaves it if it
    /// is finished. Stops early (with a checkpoint) when `interrupt` is set.
    ///
    /// # Errors
    /// [`StudyError::MemberChanged`] when its directory holds a run of another configuration,
    /// [`StudyError::SourceNotFinished`] for a test-only member whose trained member is not
    /// done, [`StudyError::Run`] for what the run itself reports.
    pub fn run_member(
        &self,
        root: &Path,
        member: &Member,
        interrupt: &Arc<AtomicBool>,
        observer: &mut dyn FnMut(Progress),
    ) -> Result<MemberEnd, StudyError> {
        let dir = member.dir(root);
        let id = member.id();
        let run_err = |source: ExperimentError| StudyError::Run {
            member: id.clone(),
            source: Box::new(source),
        };
        if let Some(reason) = self.foreign(root, member) {
            return Err(StudyError::MemberForeign {
                path: dir,
                member: id,
                reason,
            });
        }
        if self.status(root, member).state == MemberState::Finished {
            return Ok(MemberEnd::AlreadyFinished);
        }
        let source = match member.source_id() {
            None => None,
            Some(source_id) => {
                let source = self
                    .member(&source_id)
                    .ok_or_else(|| StudyError::NoSuchMember {
                        path: root.to_path_buf(),
                        member: source_id.clone(),
                    })?;
                if self.status(root, source).state != MemberState::Finished {
                    return Err(StudyError::SourceNotFinished {
                        member: id,
                        source_member: source_id,
                    });
                }
                if let Some(parent) = dir.parent() {
                    std::fs::create_dir_all(parent).map_err(|source| RunDirError::Io {
                        path: parent.to_path_buf(),
                        source,
                    })?;
                }
                Some(source)
            }
        };
        if let (Some(source), MemberKind::Evaluate { .. }) = (source, &member.kind) {
            observer(Progress::TestStarted {
                iteration: source.config.config().training.iterations,
                trials: crate::testing::trial_count(
                    &member.config,
                    member.config.config().textures.test,
                ),
            });
            let end =
                evaluation::evaluate(&source.dir(root), member.config.clone(), &dir, interrupt)
                    .map_err(run_err)?;
            return Ok(match end {
                EvaluationEnd::Finished(record) => {
                    observer(Progress::TestDone(record.summary));
                    MemberEnd::Finished
                }
                EvaluationEnd::Interrupted => MemberEnd::Interrupted,
            });
        }
        let mut trainer = if dir.join("config.toml").exists() {
            let stored = ExperimentConfig::load(&dir.join("config.toml"))
                .map_err(|e| run_err(ExperimentError::Config(e)))?;
            let keys = stored
                .config()
                .changed_keys(member.config.config())
                .map_err(|e: ConfigError| run_err(e.into()))?;
            if !keys.is_empty() {
                return Err(StudyError::MemberChanged {
                    path: root.to_path_buf(),
                    member: id,
                    keys,
                });
            }
            Trainer::resume(&dir).map_err(run_err)?
        } else if let Some(source) = source {
            Trainer::continue_from(&source.dir(root), &dir, member.config.clone(), member.seed)
                .map_err(run_err)?
        } else {
            Trainer::start(&dir, member.config.clone(), member.seed).map_err(run_err)?
        };
        trainer.set_interrupt_flag(Arc::clone(interrupt));
        Ok(match trainer.run(None, observer).map_err(run_err)? {
            RunEnd::Finished => MemberEnd::Finished,
            RunEnd::Stopped { .. } | RunEnd::Interrupted { .. } => MemberEnd::Interrupted,
        })
    }
}

/// What a run's `summary.json` says of its progress.
#[derive(Debug, Deserialize)]
struct RunSummary {
    iterations_done: u64,
    iterations_total: u64,
    #[serde(default)]
    tests: Vec<crate::testing::TestSummary>,
}

fn read_summary(dir: &Path) -> Option<RunSummary> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}
