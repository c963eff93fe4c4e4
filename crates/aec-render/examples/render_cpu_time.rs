//! Thread CPU time of one training iteration's rendering (both eyes' 160 x 160 ROI of the
//! benchmark scene of `benches/render.rs`), read with `clock_gettime(CLOCK_THREAD_CPUTIME_ID)`
//! (Linux), so that time spent preempted on a loaded machine does not count. (Not
//! `/proc/thread-self/schedstat`: on this VM it advances in scheduler ticks of 4 ms, which made
//! the "best batch" of 50 iterations a multiple of 80 us.)
//!
//! `cargo run --release -p aec-render --example render_cpu_time -- [iterations] [fast]
//! [portable|avx2|avx512]` (`fast`: skip the ray-cast reference, e.g. under
//! `valgrind --tool=callgrind`; the last argument caps the fast path's kernels, default: the
//! widest the CPU has)
#![allow(missing_docs)]

use std::sync::Arc;

use aec_render::{Camera, DeadLeavesParams, Level, Pose, Roi, Scene, TexturedRect};
use glam::{DQuat, DVec3};

fn two_eye_scene() -> (Scene, [Camera; 2]) {
    let stimulus_tex = Arc::new(DeadLeavesParams::man_made().seed(1).generate().unwrap());
    let background_tex = Arc::new(DeadLeavesParams::natural().seed(2).generate().unwrap());
    let mut scene = Scene::new();
    let centre = DVec3::new(0.1, -0.05, 1.5);
    let pose = Pose::look_at(centre, centre + centre.normalize(), DVec3::NEG_Y).unwrap();
    scene.push(TexturedRect::from_pose(pose, 1.5, 1.5, stimulus_tex).unwrap());
    let wall = Pose::new(DVec3::new(0.0, 0.0, 6.0), DQuat::IDENTITY);
    scene.push(
        TexturedRect::from_pose(wall, 30.0, 30.0, background_tex)
            .unwrap()
            .with_tile_size(1.5)
            .unwrap(),
    );
    let fixation = DVec3::new(0.0, 0.0, 1.2);
    let eye = |x: f64| {
        let pos = DVec3::new(x, 0.0, 0.0);
        Camera::new(
            320,
            240,
            90f64.to_radians(),
            Pose::look_at(pos, fixation, DVec3::NEG_Y).unwrap(),
        )
        .unwrap()
    };
    (scene, [eye(-0.034), eye(0.034)])
}

/// `struct timespec` of 64-bit Linux.
#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}

unsafe extern "C" {
    /// POSIX `clock_gettime` (libc, which std links).
    fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
}

/// Linux's `CLOCK_THREAD_CPUTIME_ID`.
const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

/// Nanoseconds this thread has run on a CPU.
fn thread_cpu_ns() -> u64 {
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable `struct timespec`.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(300, |a| a.parse().expect("iterations"));
    let kernels = match std::env::args().nth(3).as_deref() {
        None => Level::detected(),
        Some("portable") => Level::Portable,
        Some("avx2") => Level::Avx2,
        Some("avx512") => Level::Avx512,
        Some(other) => panic!("unknown kernels {other:?}: portable, avx2 or avx512"),
    };
    let (scene, eyes) = two_eye_scene();
    let roi = Roi::centred(&eyes[0], 160, 160);
    let mut img = vec![0.0f32; roi.len()];
    // Batches of 50 iterations: the best batch is the estimate least disturbed by the other
    // processes (cache sharing, the sibling hyperthread), the mean the typical cost.
    const BATCH: usize = 50;
    let used = scene
        .render_roi_with(&eyes[0], roi, &mut img, kernels)
        .unwrap();
    let mut run = |reference: bool| {
        let mut best = f64::INFINITY;
        let mut total = 0;
        for _ in 0..n.div_ceil(BATCH) {
            let t0 = thread_cpu_ns();
            for _ in 0..BATCH {
                for eye in &eyes {
                    if reference {
                        scene.render_roi_raycast(eye, roi, &mut img).unwrap();
                    } else {
                        scene.render_roi_with(eye, roi, &mut img, kernels).unwrap();
                    }
                }
                std::hint::black_box(&img);
            }
            let dt = thread_cpu_ns() - t0;
            best = best.min(dt as f64 / BATCH as f64);
            total += dt;
        }
        let iters = n.div_ceil(BATCH) * BATCH;
        (total as f64 / iters as f64 / 1e3, best / 1e3)
    };
    let (mean, best) = run(false);
    println!(
        "render_roi both eyes ({used:?} kernels): thread CPU mean {mean:.1} us, best batch {best:.1} us"
    );
    if std::env::args().nth(2).as_deref() == Some("fast") {
        return;
    }
    let (mean, best) = run(true);
    println!("render_roi_raycast both eyes: thread CPU mean {mean:.1} us, best batch {best:.1} us");
}
