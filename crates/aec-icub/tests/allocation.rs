//! `World::step` and `World::render_roi` allocate nothing (a counting global allocator).

#[path = "it/common/mod.rs"]
mod common;

use aec_testkit::{CountingAllocator, allocations};

use aec_icub::EyeCommand;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn stepping_and_rendering_the_roi_allocate_nothing() {
    let mut world = common::world(9);
    let roi = world.centred_roi(160, 160);
    let mut left = vec![0.0f32; roi.len()];
    let mut right = vec![0.0f32; roi.len()];
    world.render_roi(&mut left, &mut right, roi).unwrap();
    let before = allocations();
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
    assert_eq!(allocations(), before);
    assert!(resets > 0, "the loop exercises gaze resets");
}
