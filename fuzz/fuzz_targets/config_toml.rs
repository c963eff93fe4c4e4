//! `ExperimentConfig::from_toml` on any text: an `Err` or a valid configuration that is
//! written and read back, never a panic, and a bounded allocation.
#![no_main]

use aec_experiment::ExperimentConfig;
use aec_fuzz::{PeakAllocator, peak_allocation};
use libfuzzer_sys::fuzz_target;

#[global_allocator]
static GLOBAL: PeakAllocator = PeakAllocator;

/// Parsing and validating needs well under this plus the TOML parser's ~100 bytes per input
/// byte (measured on deeply nested input).
const BASE_LIMIT: usize = 64 << 20;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let (parsed, peak) = peak_allocation(|| ExperimentConfig::from_toml(&text, "fuzz"));
    let limit = BASE_LIMIT + 256 * data.len();
    assert!(
        peak < limit,
        "from_toml had {peak} bytes live (limit {limit})"
    );
    if let Ok(config) = parsed {
        let written = config
            .config()
            .to_toml()
            .expect("an accepted config can be written");
        ExperimentConfig::from_toml(&written, "written").expect("a written config is read back");
    }
});
