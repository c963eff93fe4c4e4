//! Mutated user input (issue 15): the config parser, the checkpoint reader and the CSV readers
//! answer every damaged input with an `Err`, never a panic, and the checkpoint reader never
//! allocates much more than its payload limit.
//!
//! Each property starts from real, valid input and damages it byte-wise (flip, overwrite,
//! insert, delete, truncate, duplicate, splice random bytes); the TOML property also swaps
//! numbers for huge, negative and non-finite values and duplicates sections and lines. The
//! seeds: every file of `configs/`, and the `config.toml`, `checkpoint.bin`, `metrics.csv` and
//! `tests.csv` of a tiny training run made at test time (so a new checkpoint format version is
//! picked up; no binary seed is committed).
//!
//! `aec_testkit::PeakAllocator` measures the peak of the bytes live on the calling thread during
//! each call. `PROPTEST_CASES` raises the case counts for a longer campaign; the cargo-fuzz
//! targets in `fuzz/` run the same entry points (`docs/fuzzing.md`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use aec_experiment::ExperimentConfig;
use aec_experiment::checkpoint::{self, MAX_PAYLOAD};
use aec_experiment::run_data::{NumericTable, TestTable};
use aec_experiment::run_dir::CsvLog;
use aec_experiment::training::{Trainer, TrainingState};
use aec_testkit::{PeakAllocator, peak_allocation};
use proptest::prelude::*;
use proptest::sample::Index;
use serde::{Deserialize, Serialize};

#[global_allocator]
static GLOBAL: PeakAllocator = PeakAllocator;

/// The bound the checkpoint reader promises: the payload buffer plus at most as much again.
const CHECKPOINT_PEAK_LIMIT: usize = 2 * MAX_PAYLOAD;
/// A config file is a few KB; parsing and validating it needs well under this.
const CONFIG_PEAK_LIMIT: usize = 64 << 20;

// ---------------------------------------------------------------------------------------------
// Seeds.

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("aec-input-mutation-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The files of a tiny training run, made once per test binary.
struct SeedRun {
    config: String,
    checkpoint: Vec<u8>,
    metrics: String,
    tests: String,
}

fn seed_run() -> &'static SeedRun {
    static RUN: OnceLock<SeedRun> = OnceLock::new();
    RUN.get_or_init(|| {
        let root = scratch_dir("seed-run").join("run");
        let mut trainer =
            Trainer::start(&root, ExperimentConfig::tiny().check().expect("valid"), 3)
                .expect("start");
        trainer.run(None, &mut |_| {}).expect("run");
        let read = |file: &str| std::fs::read(root.join(file)).expect(file);
        let text = |file: &str| String::from_utf8(read(file)).expect(file);
        SeedRun {
            config: text("config.toml"),
            checkpoint: read("checkpoint.bin"),
            metrics: text("metrics.csv"),
            tests: text("tests.csv"),
        }
    })
}

/// Every preset of `configs/`, the tiny run's resolved `config.toml` (every key written out)
/// and the default configuration as TOML.
fn config_seeds() -> &'static [String] {
    static SEEDS: OnceLock<Vec<String>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(configs_dir())
            .expect("configs/")
            .map(|entry| entry.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        paths.sort();
        assert!(paths.len() >= 5, "the presets of configs/ are the seeds");
        let mut seeds: Vec<String> = paths
            .iter()
            .map(|p| std::fs::read_to_string(p).expect("preset"))
            .collect();
        seeds.push(seed_run().config.clone());
        seeds.push(
            ExperimentConfig::default()
                .to_toml()
                .expect("default as TOML"),
        );
        seeds
    })
}

/// A small state of its own, with the container shapes a checkpoint can hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SmallState {
    step: u64,
    name: String,
    weights: Vec<f32>,
    counts: Vec<usize>,
    nested: Vec<Vec<u8>>,
    flag: Option<bool>,
    kind: SmallKind,
    pairs: Vec<(u32, f64)>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum SmallKind {
    Plain,
    Scaled(f64),
    Named { label: String, order: i16 },
}

fn small_state() -> SmallState {
    SmallState {
        step: 1234,
        name: "small".into(),
        weights: (0..64).map(|i| i as f32 * 0.25 - 3.0).collect(),
        counts: vec![3, 13, 13, 13, 300, 70_000],
        nested: vec![vec![], vec![1, 2, 3], vec![255; 20]],
        flag: Some(true),
        kind: SmallKind::Named {
            label: "n".into(),
            order: -7,
        },
        pairs: vec![(1, 0.5), (u32::MAX, f64::MAX)],
    }
}

fn small_checkpoint() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let path = scratch_dir("small-seed").join("small.bin");
        checkpoint::save(&path, &small_state()).expect("save");
        std::fs::read(&path).expect("read")
    })
}

// ---------------------------------------------------------------------------------------------
// Mutations.

/// Byte patterns that make interesting lengths and numbers: bincode varint markers (251: u16,
/// 252: u32, 253: u64, 254: u128 follow), extreme integers, non-finite floats.
const INTERESTING: &[&[u8]] = &[
    &[0],
    &[0xff],
    &[0x7f],
    &[0x80],
    &[250],
    &[251, 0xff, 0xff],
    &[252, 0xff, 0xff, 0xff, 0xff],
    &[252, 0x00, 0x00, 0x00, 0x04],
    &[253, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    &[253, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10],
    &[
        254, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff,
    ],
    &[0xff, 0xff, 0xff, 0xff],
    &[0x00, 0x00, 0x00, 0x80],
    &[0x00, 0x00, 0xc0, 0x7f],                         // f32 NaN
    &[0x00, 0x00, 0x80, 0x7f],                         // f32 +inf
    &[0, 0, 0, 0, 0, 0, 0xf8, 0x7f],                   // f64 NaN
    &[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xef, 0x7f], // f64 MAX
    b"\n",
    b",",
    b"[",
    b"]]",
    b"\"",
    b"=",
    b"#",
    b"\\u",
    b"\r\n",
    &[0xc3],
    &[0xf0, 0x9f, 0x98],
];

#[derive(Debug, Clone)]
enum ByteMutation {
    Flip(Index, u8),
    Set(Index, u8),
    Insert(Index, Vec<u8>),
    Delete(Index, usize),
    Truncate(Index),
    /// Copies a chunk of the input to another place (duplicates a record).
    Duplicate(Index, Index, usize),
    /// Replaces a chunk with random bytes.
    Splice(Index, Vec<u8>),
    /// Overwrites with one of [`INTERESTING`].
    Interesting(Index, Index),
}

fn byte_mutation() -> impl Strategy<Value = ByteMutation> {
    prop_oneof![
        (any::<Index>(), 0u8..8).prop_map(|(i, bit)| ByteMutation::Flip(i, bit)),
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| ByteMutation::Set(i, b)),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| ByteMutation::Insert(i, b)),
        (any::<Index>(), 1usize..64).prop_map(|(i, n)| ByteMutation::Delete(i, n)),
        any::<Index>().prop_map(ByteMutation::Truncate),
        (any::<Index>(), any::<Index>(), 1usize..256)
            .prop_map(|(from, to, n)| ByteMutation::Duplicate(from, to, n)),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..32))
            .prop_map(|(i, b)| ByteMutation::Splice(i, b)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, v)| ByteMutation::Interesting(i, v)),
    ]
}

fn apply_bytes(bytes: &mut Vec<u8>, mutation: &ByteMutation) {
    let len = bytes.len();
    let at = |i: &Index| if len == 0 { 0 } else { i.index(len) };
    let at_or_end = |i: &Index| i.index(len + 1);
    match mutation {
        ByteMutation::Flip(i, bit) if len > 0 => bytes[at(i)] ^= 1 << bit,
        ByteMutation::Set(i, b) if len > 0 => bytes[at(i)] = *b,
        ByteMutation::Insert(i, b) => {
            let p = at_or_end(i);
            bytes.splice(p..p, b.iter().copied());
        }
        ByteMutation::Delete(i, n) if len > 0 => {
            let p = at(i);
            bytes.drain(p..(p + n).min(len));
        }
        ByteMutation::Truncate(i) => bytes.truncate(at_or_end(i)),
        ByteMutation::Duplicate(from, to, n) if len > 0 => {
            let p = at(from);
            let chunk = bytes[p..(p + n).min(len)].to_vec();
            let q = at_or_end(to);
            bytes.splice(q..q, chunk);
        }
        ByteMutation::Splice(i, b) if len > 0 => {
            let p = at(i);
            let end = (p + b.len()).min(len);
            bytes.splice(p..end, b.iter().copied());
        }
        ByteMutation::Interesting(i, v) if len > 0 => {
            let pattern = INTERESTING[v.index(INTERESTING.len())];
            let p = at(i);
            let end = (p + pattern.len()).min(len);
            bytes.splice(p..end, pattern.iter().copied());
        }
        _ => {}
    }
}

fn mutate_bytes(seed: &[u8], mutations: &[ByteMutation]) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for m in mutations {
        apply_bytes(&mut bytes, m);
    }
    bytes
}

/// Replacement values for a number in a TOML file.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "2",
    "0.0",
    "-0.0",
    "-1.5",
    "1e308",
    "-1e308",
    "1e-320",
    "5e-324",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "255",
    "65536",
    "4294967295",
    "4294967296",
    "1000000000",
    "9007199254740993",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "0x7fffffffffffffff",
    "1e999",
    "1_000_000",
    "\"12\"",
    "true",
    "[]",
    "{}",
];

#[derive(Debug, Clone)]
enum TextMutation {
    /// Replaces the n-th number of the text with one of [`NUMBERS`].
    Number(Index, Index),
    /// Copies a section (`[x]` or `[[x]]` up to the next header) after itself or to the end.
    DuplicateSection(Index, bool),
    DuplicateLine(Index),
    DeleteLine(Index),
    SwapLines(Index, Index),
}

fn text_mutation() -> impl Strategy<Value = TextMutation> {
    prop_oneof![
        4 => (any::<Index>(), any::<Index>()).prop_map(|(n, v)| TextMutation::Number(n, v)),
        2 => (any::<Index>(), any::<bool>()).prop_map(|(s, e)| TextMutation::DuplicateSection(s, e)),
        1 => any::<Index>().prop_map(TextMutation::DuplicateLine),
        1 => any::<Index>().prop_map(TextMutation::DeleteLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| TextMutation::SwapLines(a, b)),
    ]
}

/// Byte spans of the numbers in `text`: a digit not preceded by a word character, with a sign
/// before it, up to the end of the token.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'.';
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() && (i == 0 || !word(b[i - 1])) {
            let start = if i > 0 && (b[i - 1] == b'-' || b[i - 1] == b'+') {
                i - 1
            } else {
                i
            };
            let mut end = i;
            while end < b.len()
                && (word(b[end])
                    || ((b[end] == b'-' || b[end] == b'+') && matches!(b[end - 1], b'e' | b'E')))
            {
                end += 1;
            }
            spans.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

fn apply_text(text: &mut String, mutation: &TextMutation) {
    match mutation {
        TextMutation::Number(n, v) => {
            let spans = number_spans(text);
            if !spans.is_empty() {
                let (start, end) = spans[n.index(spans.len())];
                text.replace_range(start..end, NUMBERS[v.index(NUMBERS.len())]);
            }
        }
        TextMutation::DuplicateSection(s, to_end) => {
            let lines: Vec<&str> = text.split_inclusive('\n').collect();
            let headers: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].trim_start().starts_with('['))
                .collect();
            if headers.is_empty() {
                return;
            }
            let k = s.index(headers.len());
            let (first, next) = (headers[k], headers.get(k + 1).copied());
            let last = next.unwrap_or(lines.len());
            let mut section: String = lines[first..last].concat();
            if !section.ends_with('\n') {
                section.push('\n');
            }
            let mut out: String = if *to_end {
                let mut all = text.clone();
                if !all.ends_with('\n') {
                    all.push('\n');
                }
                all.push_str(&section);
                all
            } else {
                let mut all = lines[..last].concat();
                if !all.ends_with('\n') {
                    all.push('\n');
                }
                all.push_str(&section);
                all.push_str(&lines[last..].concat());
                all
            };
            std::mem::swap(text, &mut out);
        }
        TextMutation::DuplicateLine(i) | TextMutation::DeleteLine(i) => {
            let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_owned).collect();
            if lines.is_empty() {
                return;
            }
            let k = i.index(lines.len());
            if matches!(mutation, TextMutation::DeleteLine(_)) {
                lines.remove(k);
            } else {
                let mut line = lines[k].clone();
                if !line.ends_with('\n') {
                    line.push('\n');
                }
                lines.insert(k, line);
            }
            *text = lines.concat();
        }
        TextMutation::SwapLines(a, b) => {
            let mut lines: Vec<String> = text.split_inclusive('\n').map(str::to_owned).collect();
            if lines.len() < 2 {
                return;
            }
            let (a, b) = (a.index(lines.len()), b.index(lines.len()));
            for line in &mut lines {
                if !line.ends_with('\n') {
                    line.push('\n');
                }
            }
            lines.swap(a, b);
            *text = lines.concat();
        }
    }
}

/// Rewrites the length and checksum of a checkpoint header for its (mutated) payload, so that
/// the mutation reaches the decoder instead of the checksum test.
fn reseal(file: &[u8]) -> Vec<u8> {
    const HEADER: usize = 24;
    if file.len() < HEADER {
        return file.to_vec();
    }
    let payload = &file[HEADER..];
    let mut out = file[..12].to_vec();
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// A mutated checkpoint file: most cases mutate the payload and reseal it (the decoder is the
/// target), the others mutate the whole file (the header checks are the target).
fn mutated_checkpoint(seed: &[u8], mutations: &[ByteMutation], whole_file: bool) -> Vec<u8> {
    if whole_file {
        mutate_bytes(seed, mutations)
    } else {
        let mut payload = seed[24..].to_vec();
        for m in mutations {
            apply_bytes(&mut payload, m);
        }
        let mut file = seed[..24].to_vec();
        file.extend_from_slice(&payload);
        reseal(&file)
    }
}

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn config(default_cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases: cases(default_cases),
        max_shrink_iters: 2048,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------------------
// The seeds themselves are valid.

#[test]
fn the_seeds_are_valid_inputs() {
    for (i, text) in config_seeds().iter().enumerate() {
        ExperimentConfig::from_toml(text, "seed")
            .unwrap_or_else(|e| panic!("config seed {i}: {e}"));
    }
    let run = seed_run();
    let dir = scratch_dir("seeds");
    let path = dir.join("checkpoint.bin");
    std::fs::write(&path, &run.checkpoint).expect("write");
    let (state, peak) = peak_allocation(|| checkpoint::load::<TrainingState>(&path));
    let state = state.expect("the seed checkpoint loads");
    assert_eq!(state.seed, 3);
    assert!(peak < CHECKPOINT_PEAK_LIMIT, "{peak} bytes");
    std::fs::write(&path, small_checkpoint()).expect("write");
    assert_eq!(
        checkpoint::load::<SmallState>(&path).expect("small"),
        small_state()
    );
    let metrics = NumericTable::parse(&run.metrics, Path::new("metrics.csv")).expect("metrics");
    assert!(!metrics.rows.is_empty());
    let tests = TestTable::parse(&run.tests, Path::new("tests.csv")).expect("tests");
    assert!(!tests.rows.is_empty());
    assert!(!number_spans(&config_seeds()[0]).is_empty());
}

// ---------------------------------------------------------------------------------------------
// Properties.

proptest! {
    #![proptest_config(config(384))]

    /// Every mutated config is parsed into a valid configuration or refused with an error;
    /// what is accepted is written and read back (a run's `config.toml`, read by `resume`).
    #[test]
    fn mutated_configs_are_errors_or_valid(
        seed in any::<Index>(),
        text_mutations in prop::collection::vec(text_mutation(), 0..4),
        byte_mutations in prop::collection::vec(byte_mutation(), 0..3),
    ) {
        let seeds = config_seeds();
        let mut text = seeds[seed.index(seeds.len())].clone();
        for m in &text_mutations {
            apply_text(&mut text, m);
        }
        let bytes = mutate_bytes(text.as_bytes(), &byte_mutations);
        let text = String::from_utf8_lossy(&bytes);
        let (parsed, peak) = peak_allocation(|| ExperimentConfig::from_toml(&text, "mutated"));
        prop_assert!(peak < CONFIG_PEAK_LIMIT, "parsing allocated {} bytes", peak);
        if let Ok(config) = parsed {
            let written = config.config().to_toml();
            prop_assert!(written.is_ok(), "accepted config cannot be written: {:?}", written);
            let reread = ExperimentConfig::from_toml(&written.unwrap_or_default(), "written");
            prop_assert!(reread.is_ok(), "written config is refused: {:?}", reread);
        }
    }

    /// A mutated training checkpoint is refused with an error (or, where the mutation left it
    /// meaningful, loaded), and loading it never has more than twice the payload limit live.
    #[test]
    fn mutated_training_checkpoints_are_errors_with_bounded_allocation(
        mutations in prop::collection::vec(byte_mutation(), 1..4),
        whole_file in prop::bool::weighted(0.2),
    ) {
        let bytes = mutated_checkpoint(&seed_run().checkpoint, &mutations, whole_file);
        let path = mutation_file("training-checkpoint.bin");
        std::fs::write(&path, &bytes).expect("write");
        let (loaded, peak) = peak_allocation(|| checkpoint::load::<TrainingState>(&path));
        prop_assert!(peak < CHECKPOINT_PEAK_LIMIT, "load had {} bytes live", peak);
        if let Ok(state) = loaded {
            // The stream and the model decoded consistently enough to be encoded again.
            prop_assert!(checkpoint::save(&path, &state).is_ok());
        }
    }

    /// The same for a small state with strings, nested vectors, options and enums.
    #[test]
    fn mutated_small_checkpoints_are_errors_with_bounded_allocation(
        mutations in prop::collection::vec(byte_mutation(), 1..4),
        whole_file in prop::bool::weighted(0.2),
    ) {
        let bytes = mutated_checkpoint(small_checkpoint(), &mutations, whole_file);
        let path = mutation_file("small-checkpoint.bin");
        std::fs::write(&path, &bytes).expect("write");
        let (loaded, peak) = peak_allocation(|| checkpoint::load::<SmallState>(&path));
        prop_assert!(peak < CHECKPOINT_PEAK_LIMIT, "load had {} bytes live", peak);
        drop(loaded);
    }

    /// Mutated `metrics.csv` and `tests.csv` text: every row of an accepted table has one
    /// value per column, and parsing allocates in proportion to the text.
    #[test]
    fn mutated_csv_tables_are_errors_or_rectangular(
        use_tests in any::<bool>(),
        mutations in prop::collection::vec(byte_mutation(), 1..5),
    ) {
        let run = seed_run();
        let seed = if use_tests { &run.tests } else { &run.metrics };
        let bytes = mutate_bytes(seed.as_bytes(), &mutations);
        let text = String::from_utf8_lossy(&bytes);
        let limit = 64 * text.len() + (1 << 20);
        let path = Path::new("mutated.csv");
        let (table, peak) = peak_allocation(|| NumericTable::parse(&text, path));
        prop_assert!(peak < limit, "NumericTable::parse allocated {} bytes", peak);
        if let Ok(table) = table {
            prop_assert!(table.rows.iter().all(|r| r.len() == table.columns.len()));
        }
        let (tests, peak) = peak_allocation(|| TestTable::parse(&text, path));
        prop_assert!(peak < limit, "TestTable::parse allocated {} bytes", peak);
        if let Ok(tests) = tests {
            prop_assert_eq!(tests.flat().len(), 12 * tests.rows.len());
            let _ = tests.last();
        }
    }

    /// `CsvLog::truncate_after` on a mutated file (raw bytes, invalid UTF-8 included) either
    /// refuses it or leaves the header and exactly the rows up to the iteration.
    #[test]
    fn truncating_a_mutated_log_is_an_error_or_a_clean_prefix(
        use_tests in any::<bool>(),
        mutations in prop::collection::vec(byte_mutation(), 1..5),
        iteration in prop_oneof![Just(0u64), Just(40), Just(80), Just(159), Just(u64::MAX), any::<u64>()],
    ) {
        let run = seed_run();
        let seed = if use_tests { &run.tests } else { &run.metrics };
        let header = seed.lines().next().expect("header").to_owned();
        let columns: Vec<&str> = header.split(',').collect();
        let bytes = mutate_bytes(seed.as_bytes(), &mutations);
        let path = mutation_file("log.csv");
        std::fs::write(&path, &bytes).expect("write");
        let log = CsvLog::new(path.clone(), &columns);
        // A file whose header is not even whole may be removed (the next append starts anew).
        if log.truncate_after(iteration).is_ok() && path.exists() {
            let kept = std::fs::read_to_string(&path).expect("kept file is text");
            let mut lines = kept.lines();
            prop_assert_eq!(lines.next(), Some(header.as_str()));
            for line in lines {
                let first: u64 = line.split(',').next().unwrap_or_default().parse().expect("kept row");
                prop_assert!(first <= iteration);
            }
        }
    }
}

/// A file in this test binary's scratch folder, one per thread (each property runs its cases
/// on one thread).
fn mutation_file(name: &str) -> PathBuf {
    thread_local! {
        static DIR: PathBuf = scratch_dir(&format!("cases-{:?}", std::thread::current().id())
            .replace(['(', ')'], ""));
    }
    DIR.with(|d| d.join(name))
}

// ---------------------------------------------------------------------------------------------
// Crafted inputs.

/// TOML nested a hundred thousand levels deep is an error (the parser is not recursive), with
/// an allocation in proportion to the text.
#[test]
fn deeply_nested_toml_is_an_error_not_a_stack_overflow() {
    for text in [
        format!("x = {}", "[".repeat(100_000)),
        format!("x = {}", "{a=".repeat(30_000)),
        format!("{} = 1", "a.".repeat(50_000)),
        format!("[{}]", "a.".repeat(50_000)),
    ] {
        let (parsed, peak) = peak_allocation(|| ExperimentConfig::from_toml(&text, "deep"));
        assert!(parsed.is_err());
        assert!(
            peak < CONFIG_PEAK_LIMIT,
            "{peak} bytes for {} bytes",
            text.len()
        );
    }
}

/// Found by this campaign (docs/fuzzing.md), fixed in e85b4d2: `validate` built the whitening
/// filter for an `agent.view` bounded only by the rig's image size, 16 bytes per pixel of the
/// view. This 6000 px view had 576 MB live while the text was parsed; `width = 400000, height =
/// 300000, view = 300000` aborted the process ("memory allocation of 360000000000 bytes
/// failed").
#[test]
fn a_config_with_a_huge_view_does_not_allocate_it() {
    let text = "[world.rig]\nwidth = 8000\nheight = 6000\n[agent]\nview = 6000\n";
    let (_, peak) = peak_allocation(|| ExperimentConfig::from_toml(text, "huge view"));
    assert!(peak < CONFIG_PEAK_LIMIT, "from_toml had {peak} bytes live");
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(value, bincode::config::standard()).expect("encode")
}

/// A checkpoint of this build's version around `payload`, with its true length and checksum.
fn sealed(payload: &[u8]) -> Vec<u8> {
    let mut file = checkpoint::MAGIC.to_vec();
    file.extend_from_slice(&checkpoint::FORMAT_VERSION.to_le_bytes());
    file.extend_from_slice(&[0; 12]);
    file.extend_from_slice(payload);
    reseal(&file)
}

/// Found by this campaign (docs/fuzzing.md), fixed in e85b4d2: bincode charges the in-memory
/// size of every decoded number against the payload limit, but not the rest of a value's
/// footprint. A `TrainingState` whose model holds a hundred thousand one-atom sparse coders (19
/// bytes encoded, about 1 KiB in memory: workspace, aligned buffers) had 54 times its payload
/// live before the decoder found the payload's end (1.82 GB for 32 MiB); the model now reads at
/// most `MAX_SCALES` coders.
#[test]
fn a_checkpoint_of_many_tiny_coders_stays_within_the_bound() {
    let mut rng = aec_experiment::seed::stream(1, "tiny coder");
    let dictionary = aec_sparse::Dictionary::white_noise(1, 1, &mut rng).expect("dictionary");
    let params = aec_sparse::SparseCoderParams {
        atoms_per_patch: 1,
        learning_rate: 0.5,
        gram_refresh_interval: 1,
    };
    let coder =
        aec_sparse::SparseCoder::new(dictionary, &params.check().expect("params")).expect("coder");
    let one = encode(&coder);
    // `TrainingState` starts with the seed, the iteration and the model's coders; the payload
    // ends after the coders, so without a bound on their number the decoder builds them all
    // before it fails there.
    let mut payload = encode(&(3u64, 0u64));
    let n = (2 << 20) / one.len();
    payload.extend(encode(&(n as u64)));
    for _ in 0..n {
        payload.extend_from_slice(&one);
    }
    let path = scratch_dir("tiny-coders").join("checkpoint.bin");
    std::fs::write(&path, sealed(&payload)).expect("write");
    let (loaded, peak) = peak_allocation(|| checkpoint::load::<TrainingState>(&path));
    let _ = std::fs::remove_file(&path);
    assert!(loaded.is_err());
    assert!(
        peak < CHECKPOINT_PEAK_LIMIT && peak < 2 * payload.len() + (1 << 20),
        "load had {peak} bytes live for a {} byte payload",
        payload.len()
    );
}

// ---------------------------------------------------------------------------------------------
// Seeds for the cargo-fuzz targets.

/// Writes the seed corpus of the cargo-fuzz targets into `$AEC_FUZZ_SEEDS/<target>/` (the
/// input formats are described in `fuzz/src/lib.rs`); does nothing without the variable:
/// `AEC_FUZZ_SEEDS=$PWD/fuzz/corpus cargo test -p aec-experiment --test input_mutation
/// write_fuzz_seeds -- --ignored`.
#[test]
#[ignore = "writes the fuzz corpus seeds when AEC_FUZZ_SEEDS is set"]
fn write_fuzz_seeds() {
    let Some(root) = std::env::var_os("AEC_FUZZ_SEEDS").map(PathBuf::from) else {
        return;
    };
    let write = |target: &str, name: &str, bytes: &[u8]| {
        let dir = root.join(target);
        std::fs::create_dir_all(&dir).expect("corpus folder");
        std::fs::write(dir.join(name), bytes).expect("seed");
    };
    for (i, text) in config_seeds().iter().enumerate() {
        write("config_toml", &format!("seed-{i:02}.toml"), text.as_bytes());
    }
    let run = seed_run();
    let with_mode = |mode: u8, body: &[u8]| [&[mode], body].concat();
    write(
        "checkpoint_load",
        "training-payload",
        &with_mode(0, &run.checkpoint[24..]),
    );
    write(
        "checkpoint_load",
        "training-file",
        &with_mode(1, &run.checkpoint),
    );
    let small = small_checkpoint();
    write(
        "checkpoint_load",
        "small-payload",
        &with_mode(2, &small[24..]),
    );
    write("checkpoint_load", "small-file", &with_mode(3, small));
    for (name, text) in [("metrics", &run.metrics), ("tests", &run.tests)] {
        for (mode, iteration) in [(0u8, 80u64), (1, 40)] {
            let mut bytes = vec![mode];
            bytes.extend_from_slice(&iteration.to_le_bytes());
            bytes.extend_from_slice(text.as_bytes());
            write("csv_tables", &format!("{name}-{mode}"), &bytes);
        }
    }
}
