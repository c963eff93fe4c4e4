//! `Scene::render_roi` allocates nothing: the frame is drawn into the caller's buffer, for a
//! plane, a tiled wall and a sphere seen from moving eyes (a counting global allocator).

use std::sync::Arc;

use aec_render::{Camera, DeadLeavesParams, Pose, Roi, Scene, TexturedRect, TexturedSphere};
use aec_testkit::{CountingAllocator, allocations};
use glam::{DQuat, DVec3};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn rendering_a_region_of_interest_allocates_nothing() {
    let texture = Arc::new(
        DeadLeavesParams::natural()
            .size(128)
            .seed(3)
            .generate()
            .unwrap(),
    );
    let mut scene = Scene::new();
    let centre = DVec3::new(0.1, -0.05, 1.2);
    let facing = Pose::look_at(centre, centre * 2.0, DVec3::NEG_Y).unwrap();
    scene.push(TexturedRect::from_pose(facing, 1.5, 1.2, texture.clone()).unwrap());
    let wall = Pose::new(DVec3::new(0.0, 0.0, 5.0), DQuat::from_rotation_y(0.1));
    scene.push(
        TexturedRect::from_pose(wall, 20.0, 20.0, texture.clone())
            .unwrap()
            .with_tile_size(1.3)
            .unwrap(),
    );
    scene.push(
        TexturedSphere::new(
            Pose::new(DVec3::new(-0.3, 0.2, 1.0), DQuat::IDENTITY),
            0.2,
            texture,
        )
        .unwrap(),
    );
    let camera = |i: u32| {
        let target = DVec3::new(0.02 * f64::from(i), -0.01 * f64::from(i), 1.2);
        let pose = Pose::look_at(DVec3::new(0.034, 0.0, 0.0), target, DVec3::NEG_Y).unwrap();
        Camera::new(320, 240, 90f64.to_radians(), pose).unwrap()
    };
    let roi = Roi::centred(&camera(0), 160, 160);
    let mut out = vec![0.0f32; roi.len()];
    scene.render_roi(&camera(0), roi, &mut out).unwrap();
    let before = allocations();
    for i in 1..10 {
        scene.render_roi(&camera(i), roi, &mut out).unwrap();
    }
    assert_eq!(allocations(), before);
    assert!(out.iter().any(|&v| v > 0.0), "the frame shows the scene");
}
