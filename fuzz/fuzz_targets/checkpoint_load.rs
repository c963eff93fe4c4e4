//! `checkpoint::load` of any file as `TrainingState` or a small state: an `Err` or a state,
//! never a panic, and never more than twice the payload limit live (nor grossly more than the
//! file).
#![no_main]

use aec_experiment::checkpoint::{self, MAX_PAYLOAD};
use aec_experiment::training::TrainingState;
use aec_fuzz::{PeakAllocator, SmallState, peak_allocation, scratch_file, sealed_checkpoint};
use libfuzzer_sys::fuzz_target;

#[global_allocator]
static GLOBAL: PeakAllocator = PeakAllocator;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, body)) = data.split_first() else {
        return;
    };
    let file = if mode & 1 == 1 {
        body.to_vec()
    } else {
        sealed_checkpoint(body)
    };
    let path = scratch_file("checkpoint.bin");
    std::fs::write(&path, &file).expect("write");
    let peak = if mode & 2 == 2 {
        peak_allocation(|| checkpoint::load::<SmallState>(&path).is_ok()).1
    } else {
        peak_allocation(|| checkpoint::load::<TrainingState>(&path).is_ok()).1
    };
    assert!(
        peak < 2 * MAX_PAYLOAD,
        "load had {peak} bytes live for a {} byte file",
        file.len()
    );
    // A loaded checkpoint holds its payload, and a state about its size, once or twice.
    let proportional = 32 * file.len() + (16 << 20);
    assert!(
        peak < proportional,
        "load had {peak} bytes live for a {} byte file",
        file.len()
    );
});
