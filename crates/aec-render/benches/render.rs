//! Rendering benchmark: one training iteration's images, i.e. the 160 x 160 region of interest
//! (coarse window 128 + 16 px margin on every side) of both 320 x 240 iCub eyes, looking at a
//! 1.5 m textured plane in front of a large textured background.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::Arc;

use aec_render::{Camera, DeadLeavesParams, Level, Pose, Roi, Scene, TexturedRect};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DQuat, DVec3};

fn two_eye_scene() -> (Scene, [Camera; 2]) {
    let stimulus_tex = Arc::new(DeadLeavesParams::man_made().seed(1).generate().unwrap());
    let background_tex = Arc::new(DeadLeavesParams::natural().seed(2).generate().unwrap());
    let mut scene = Scene::new();
    // Stimulus 1.5 m ahead, slightly off-centre; background wall at 6 m tiled every 1.5 m.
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
    let half_baseline = 0.034;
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
    (scene, [eye(-half_baseline), eye(half_baseline)])
}

fn bench_render(c: &mut Criterion) {
    let (scene, eyes) = two_eye_scene();
    let roi = Roi::centred(&eyes[0], 160, 160);
    let mut left = vec![0.0f32; roi.len()];
    let mut right = vec![0.0f32; roi.len()];
    c.bench_function("two_eye_roi_160x160_plane_and_background", |b| {
        b.iter(|| {
            scene
                .render_roi(black_box(&eyes[0]), roi, &mut left)
                .unwrap();
            scene
                .render_roi(black_box(&eyes[1]), roi, &mut right)
                .unwrap();
            black_box((&left, &right));
        })
    });
    // The same with each kernel level this CPU has (same bits, different speed).
    let mut group = c.benchmark_group("two_eye_roi_160x160_kernels");
    for (name, k) in [
        ("portable", Level::Portable),
        ("avx2", Level::Avx2),
        ("avx512", Level::Avx512),
    ] {
        if k > Level::detected() {
            continue;
        }
        group.bench_function(name, |b| {
            b.iter(|| {
                for (eye, out) in eyes.iter().zip([&mut left, &mut right]) {
                    scene.render_roi_with(black_box(eye), roi, out, k).unwrap();
                }
                black_box((&left, &right));
            })
        });
    }
    group.finish();
    c.bench_function("two_eye_roi_160x160_raycast_reference", |b| {
        b.iter(|| {
            scene
                .render_roi_raycast(black_box(&eyes[0]), roi, &mut left)
                .unwrap();
            scene
                .render_roi_raycast(black_box(&eyes[1]), roi, &mut right)
                .unwrap();
            black_box((&left, &right));
        })
    });
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
