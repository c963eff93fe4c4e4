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

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// A global allocator that counts the bytes live on the measuring thread.
pub struct Counting;

thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn account(delta: isize) {
    let _ = MEASURING.try_with(|measuring| {
        if measuring.get() {
            let live = LIVE.with(|l| {
                l.set(l.get() + delta);
                l.get()
            });
            PEAK.with(|p| p.set(p.get().max(live)));
        }
    });
}

// SAFETY: delegates to the system allocator unchanged; only counts sizes in thread-locals
// whose access does not allocate (const-initialised `Cell`s without destructors).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        account(layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        account(layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        account(-(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // The old and the new block are counted as live together for a moment.
        account(new_size as isize);
        account(-(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f`; returns its result and the peak of the bytes it had live at once on this thread.
pub fn peak_allocation<R>(f: impl FnOnce() -> R) -> (R, usize) {
    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    MEASURING.with(|m| m.set(true));
    let result = f();
    MEASURING.with(|m| m.set(false));
    (result, PEAK.with(Cell::get).max(0) as usize)
}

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
