//! The preprocessing of a frame allocates nothing after its buffers exist: whitening the view
//! (section 2.3), cutting and normalising each scale's patches (with the coarse scale's
//! reductions) and assembling the binocular batch (a counting global allocator).

use aec_testkit::{CountingAllocator, allocations};
use aec_whiten::{ScaleParams, WhiteningParams};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn whitening_cutting_and_assembling_patches_allocate_nothing() {
    let side = 160;
    let image = |shift: f32| -> Vec<f32> {
        (0..side * side)
            .map(|i| {
                let (x, y) = ((i % side) as f32 + shift, (i / side) as f32);
                (0.3 * x).sin() * (0.11 * y).cos() + 0.5 * (0.05 * (x + 2.0 * y)).sin()
            })
            .collect()
    };
    let (left, right) = (image(0.0), image(2.0));
    let mut filter = WhiteningParams::paper().plan(side, side).unwrap();
    let mut white = [vec![0.0; side * side], vec![0.0; side * side]];
    let mut scales =
        [ScaleParams::coarse(), ScaleParams::fine()].map(|p| p.check(side, side).unwrap());
    let mut patches: Vec<_> = scales
        .iter()
        .map(|s| [s.new_patches(), s.new_patches()])
        .collect();
    let mut batches: Vec<_> = scales
        .iter()
        .map(|s| vec![0.0f32; s.layout().dim() * s.patch_count()])
        .collect();
    let mut frame = || {
        filter.apply(&left, &mut white[0]).unwrap();
        filter.apply(&right, &mut white[1]).unwrap();
        for ((scale, [l, r]), batch) in scales.iter_mut().zip(&mut patches).zip(&mut batches) {
            scale.extract(&white[0], l).unwrap();
            scale.extract(&white[1], r).unwrap();
            scale.layout().assemble(l, r, l, r, batch).unwrap();
        }
    };
    frame();
    let before = allocations();
    for _ in 0..5 {
        frame();
    }
    assert_eq!(allocations(), before);
    assert!(
        batches.iter().all(|b| b.iter().any(|&v| v != 0.0)),
        "the batches hold patches"
    );
}
