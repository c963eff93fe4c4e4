//! `World::step` and `World::render_roi` allocate nothing (a counting global allocator).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use aec_icub::EyeCommand;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: delegates to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_and_rendering_the_roi_allocate_nothing() {
    let mut world = common::world(9);
    let roi = world.centred_roi(160, 160);
    let mut left = vec![0.0f32; roi.len()];
    let mut right = vec![0.0f32; roi.len()];
    world.render_roi(&mut left, &mut right, roi).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut resets = 0;
    for i in 0..20 {
        // Large pan actions force gaze resets too.
        let outcome = world.step(EyeCommand {
            pan: if i % 5 == 4 { 16.0 } else { 1.0 },
            tilt: -0.5,
            vergence: 0.5,
        });
        world.render_roi(&mut left, &mut right, roi).unwrap();
        resets += usize::from(outcome.gaze_reset);
    }
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), before);
    assert!(resets > 0, "the loop exercises gaze resets");
}
