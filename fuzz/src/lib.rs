//! Shared by the fuzz targets: a counting allocator, the checkpoint framing and a small state.
//!
//! The input formats of the targets (the seed corpus is written by
//! `crates/aec-experiment/tests/input_mutation.rs`, test `write_fuzz_seeds`):
//!
//! - `config_toml`: the bytes are the TOML text (invalid UTF-8 is replaced, as a lossy read).
//! - `checkpoint_load`: byte 0 is a mode, the rest the body. Mode bit 0: the body is a whole
//!   file (`1`) or a payload to which a valid header with its length and checksum is prepended
//!   (`0`, so the decoder is reached). Bit 1: the state is [`SmallState`] (`1`) or
//!   `TrainingState` (`0`).
//! - `csv_tables`: byte 0 is a mode, bytes 1..9 the iteration for `truncate_after` (little
//!   endian), the rest the CSV text. Mode bit 0: the log's columns are those of `tests.csv`
//!   (`1`) or the first line of the text (`0`, so the header matches and the rows are reached).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// The measuring allocator and its measurement, shared with the input-mutation tests.
pub use aec_testkit::{PeakAllocator, peak_allocation};

/// A file of this process's scratch folder (the fuzzers run one input at a time).
pub fn scratch_file(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir.join(name)
}

/// A checkpoint file of this build's format version around `payload`, with its true length
/// and checksum.
pub fn sealed_checkpoint(payload: &[u8]) -> Vec<u8> {
    let mut file = aec_experiment::checkpoint::MAGIC.to_vec();
    file.extend_from_slice(&aec_experiment::checkpoint::FORMAT_VERSION.to_le_bytes());
    file.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    file.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    file.extend_from_slice(payload);
    file
}

/// A small state with the container shapes a checkpoint can hold (the same as in
/// `tests/input_mutation.rs`, whose seeds use it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmallState {
    step: u64,
    name: String,
    weights: Vec<f32>,
    counts: Vec<usize>,
    nested: Vec<Vec<u8>>,
    flag: Option<bool>,
    kind: SmallKind,
    pairs: Vec<(u32, f64)>,
}

/// The enum of [`SmallState`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SmallKind {
    /// A unit variant.
    Plain,
    /// A newtype variant.
    Scaled(f64),
    /// A struct variant.
    Named {
        /// A string.
        label: String,
        /// A signed integer.
        order: i16,
    },
}
