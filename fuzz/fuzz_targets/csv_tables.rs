//! `NumericTable::parse`, `TestTable::parse` and `CsvLog::truncate_after` on any text: an
//! `Err` or a table whose rows fit its columns, a log cut to the rows up to the iteration;
//! never a panic, and an allocation in proportion to the text.
#![no_main]

use std::path::Path;

use aec_experiment::run_data::{NumericTable, TestTable};
use aec_experiment::run_dir::CsvLog;
use aec_experiment::testing::CSV_COLUMNS;
use aec_fuzz::{PeakAllocator, peak_allocation, scratch_file};
use libfuzzer_sys::fuzz_target;

#[global_allocator]
static GLOBAL: PeakAllocator = PeakAllocator;

fuzz_target!(|data: &[u8]| {
    if data.len() < 9 {
        return;
    }
    let mode = data[0];
    let iteration = u64::from_le_bytes(data[1..9].try_into().expect("8 bytes"));
    let bytes = &data[9..];
    let text = String::from_utf8_lossy(bytes);
    let limit = 64 * bytes.len() + (1 << 20);

    let path = Path::new("fuzz.csv");
    let (table, peak) = peak_allocation(|| NumericTable::parse(&text, path));
    assert!(peak < limit, "NumericTable::parse had {peak} bytes live");
    if let Ok(table) = table {
        assert!(table.rows.iter().all(|r| r.len() == table.columns.len()));
    }
    let (tests, peak) = peak_allocation(|| TestTable::parse(&text, path));
    assert!(peak < limit, "TestTable::parse had {peak} bytes live");
    if let Ok(tests) = tests {
        assert_eq!(tests.flat().len(), 12 * tests.rows.len());
        let _ = tests.last();
    }

    let header: String = if mode & 1 == 1 {
        CSV_COLUMNS.join(",")
    } else {
        text.lines().next().unwrap_or_default().to_owned()
    };
    let columns: Vec<&str> = header.split(',').collect();
    let file = scratch_file("log.csv");
    std::fs::write(&file, bytes).expect("write");
    let log = CsvLog::new(file.clone(), &columns);
    if log.truncate_after(iteration).is_ok() && file.exists() {
        let kept = std::fs::read_to_string(&file).expect("a kept log is text");
        let mut lines = kept.lines();
        assert_eq!(lines.next(), Some(header.as_str()), "the header is kept");
        for line in lines {
            let first: u64 = line
                .split(',')
                .next()
                .unwrap_or_default()
                .parse()
                .expect("a kept row has an iteration");
            assert!(first <= iteration, "row {first} kept after {iteration}");
        }
    }
});
