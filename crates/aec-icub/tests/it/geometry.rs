//! Rendered geometry: what the cameras handed to `aec-render` see. Each test would fail if the
//! eye kinematics, the camera poses or the stimulus placement were wrong.

use std::sync::Arc;

use aec_icub::{
    Eye, EyeCommand, IntervalSetup, RigState, StimulusState, World, WorldParams, WorldValidParams,
    direction, fixation_vergence_deg,
};
use aec_render::{Roi, Texture};
use glam::{DVec2, DVec3};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::{noise_texture, shift, world};

const ROI: Roi = Roi {
    x0: 80,
    y0: 40,
    width: 160,
    height: 160,
};

fn render(world: &mut World) -> (Vec<f32>, Vec<f32>) {
    let mut left = vec![0.0; ROI.len()];
    let mut right = vec![0.0; ROI.len()];
    world.render_roi(&mut left, &mut right, ROI).unwrap();
    (left, right)
}

fn straight(world: &mut World, distance: f64, vergence_error: f64) {
    world
        .set_stimulus_state(StimulusState::at(0.0, 0.0, distance.clamp(1.0, 2.5)))
        .unwrap();
    world
        .set_rig_state(RigState {
            pan: 0.0,
            tilt: 0.0,
            vergence: fixation_vergence_deg(0.068, distance) + vergence_error,
            pan_velocity: 0.0,
            tilt_velocity: 0.0,
        })
        .unwrap();
}

#[test]
fn the_render_cameras_fixate_a_point_straight_ahead_at_the_image_centre() {
    let mut world = world(0);
    for k in 0..=27 {
        let d = 0.3 + 0.1 * f64::from(k);
        straight(&mut world, d, 0.0);
        let target = DVec3::new(0.0, 0.0, d);
        for eye in [Eye::Left, Eye::Right] {
            let camera = world.camera(eye);
            let p = camera.project(target).unwrap();
            assert!(
                (p - camera.principal_point()).length() < 0.01,
                "{d} {eye:?} {p}"
            );
            // The ray through the principal point passes through the target.
            let ray = camera.ray_through(camera.principal_point());
            let t = ray.dir.dot(target - ray.origin) / ray.dir.length_squared();
            assert!((ray.at(t) - target).length() < 1e-9);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn the_render_cameras_fixate_an_aimed_point_at_the_image_centre(
        azimuth in -14.0..14.0f64, elevation in -14.0..14.0f64, distance in 0.3..3.0f64,
    ) {
        let mut world = world(0);
        let target = distance * direction(azimuth, elevation);
        let (pan, tilt, vergence) = world.rig().fixation_angles(target).unwrap();
        world.set_rig_state(RigState { pan, tilt, vergence, pan_velocity: 0.0, tilt_velocity: 0.0 }).unwrap();
        for eye in [Eye::Left, Eye::Right] {
            let camera = world.camera(eye);
            let p = camera.project(target).unwrap();
            prop_assert!((p - DVec2::new(160.0, 120.0)).length() < 0.01, "{eye:?}: {p}");
        }
    }
}

#[test]
fn the_stimulus_appears_upright_unmirrored_and_centred_where_the_eyes_fixate_it() {
    // A texture dark in its top-left quadrant only.
    let n = 64;
    let px = (0..n * n)
        .map(|i| {
            if i % n < n / 2 && i / n < n / 2 {
                0.1
            } else {
                0.9
            }
        })
        .collect();
    let quadrant = Arc::new(Texture::from_pixels(n, n, px).unwrap());
    let mut world = World::new(
        WorldValidParams::default(),
        quadrant,
        Arc::new(Texture::constant(8, 8, 0.5).unwrap()),
        ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    for (az, el) in [(0.0, 0.0), (12.0, -8.0), (-10.0, 10.0)] {
        world
            .set_stimulus_state(StimulusState::at(az, el, 2.0))
            .unwrap();
        world.fixate_stimulus().unwrap();
        let (left, right) = render(&mut world);
        for img in [&left, &right] {
            // Frame (x, y) = ROI (x - 80, y - 40); the plane centre is at the image centre, so
            // the four pixels around it sample the four quadrants.
            let at = |x: usize, y: usize| img[(y - 40) * 160 + (x - 80)];
            assert_eq!(at(150, 110), 0.1, "top-left dark at ({az}, {el})");
            assert_eq!(at(170, 110), 0.9);
            assert_eq!(at(150, 130), 0.9);
            assert_eq!(at(170, 130), 0.9);
        }
    }
}

/// The pinhole model's horizontal disparity (right minus left image column) of the plane
/// `z = d`, averaged over the central `window` x `window` pixels of the left frame: each
/// pixel's ray is intersected with the plane and the hit projected into the right camera.
/// Away from the centre a fronto-parallel plane is not on the horopter, so the mean differs
/// slightly from the centre's `2 f tan(e / 2)`.
fn window_disparity(world: &World, d: f64, window: usize) -> f64 {
    let (left, right) = (world.camera(Eye::Left), world.camera(Eye::Right));
    let x0 = (320 - window) / 2;
    let y0 = (240 - window) / 2;
    let mut sum = 0.0;
    for y in y0..y0 + window {
        for x in x0..x0 + window {
            let ray = left.pixel_ray(x, y);
            let hit = ray.at((d - ray.origin.z) / ray.dir.z);
            sum += right.project(hit).unwrap().x - (x as f64 + 0.5);
        }
    }
    sum / (window * window) as f64
}

#[test]
fn zero_vergence_error_gives_zero_disparity_and_errors_give_the_pinhole_disparity() {
    let mut world = world(0);
    for d in [1.0, 1.7, 2.5] {
        for e in [-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 2.0, 3.0] {
            straight(&mut world, d, e);
            // At the plane centre the disparity is 2 f tan(e / 2): the left eye turned e/2 too
            // far right sees the centre e/2 to the left, the right eye e/2 to the right.
            let target = DVec3::new(0.0, 0.0, d);
            let ul = world.camera(Eye::Left).project(target).unwrap();
            let ur = world.camera(Eye::Right).project(target).unwrap();
            let centre = 2.0 * 160.0 * (0.5 * e).to_radians().tan();
            assert!((ur.x - ul.x - centre).abs() < 1e-9 && (ur.y - ul.y).abs() < 1e-9);
            let predicted = window_disparity(&world, d, 64);
            let (left, right) = render(&mut world);
            let (dx, dy) = shift(&left, &right, 160, 160, 64, 8);
            assert!(
                (dx - predicted).abs() < 0.5 && dy.abs() < 0.5,
                "d {d} e {e}: measured ({dx:.3}, {dy:.3}), predicted {predicted:.3}"
            );
        }
    }
}

/// Measures the image motion of the left eye over one step (frame t to frame t+1).
fn motion_over_one_step(world: &mut World) -> (DVec2, DVec2) {
    let target = world.stimulus().target_point();
    let before = world.camera(Eye::Left).project(target).unwrap();
    let (l0, _) = render(world);
    let outcome = world.step(EyeCommand::default());
    assert!(!outcome.gaze_reset);
    let target = world.stimulus().target_point();
    let after = world.camera(Eye::Left).project(target).unwrap();
    let (l1, _) = render(world);
    let (dx, dy) = shift(&l0, &l1, 160, 160, 64, 8);
    (DVec2::new(dx, dy), after - before)
}

#[test]
fn a_moving_stimulus_shifts_its_image_by_the_predicted_pixels() {
    let mut world = world(0);
    for (w_az, w_el) in [
        (7.5, 0.0),
        (-7.5, 0.0),
        (0.0, 7.5),
        (0.0, -3.0),
        (15.0, 10.0),
    ] {
        world
            .set_stimulus_state(StimulusState {
                azimuth_velocity: w_az,
                elevation_velocity: w_el,
                ..StimulusState::at(0.0, 0.0, 1.5)
            })
            .unwrap();
        world.fixate_stimulus().unwrap();
        let (measured, predicted) = motion_over_one_step(&mut world);
        // 0.75 deg of azimuth at the image centre is 160 tan(0.75 deg) = 2.09 px; the image of
        // a rightward (upward) motion moves right (up, i.e. towards row 0).
        assert!((predicted.x - 160.0 * (0.1 * w_az).to_radians().tan()).abs() < 0.05);
        assert!(predicted.y * w_el <= 0.0);
        assert!(
            (measured - predicted).length() < 0.25,
            "w ({w_az}, {w_el}): measured {measured}, predicted {predicted}"
        );
    }
}

#[test]
fn eyes_moving_with_the_stimulus_keep_its_image_still() {
    let mut world = world(0);
    for (w_az, w_el) in [(7.5, 0.0), (-7.5, 0.0), (0.0, 7.5), (5.0, -5.0)] {
        world
            .set_stimulus_state(StimulusState {
                azimuth_velocity: w_az,
                elevation_velocity: w_el,
                ..StimulusState::at(0.0, 0.0, 1.5)
            })
            .unwrap();
        world.fixate_stimulus().unwrap();
        let mut rig = world.rig().state();
        rig.pan_velocity = w_az;
        rig.tilt_velocity = w_el;
        world.set_rig_state(rig).unwrap();
        let (measured, predicted) = motion_over_one_step(&mut world);
        assert!(predicted.length() < 0.05, "{predicted}");
        assert!(measured.length() < 0.25, "w ({w_az}, {w_el}): {measured}");
        let gt = world.ground_truth();
        assert!(gt.pan_velocity_error.abs() < 1e-12 && gt.tilt_velocity_error.abs() < 1e-12);
    }
}

#[test]
fn begin_interval_places_the_stimulus_and_the_eyes() {
    let mut world = world(0);
    let setup = IntervalSetup {
        texture: 0,
        stimulus: StimulusState {
            azimuth_velocity: 3.0,
            ..StimulusState::at(0.0, 0.0, 2.0)
        },
        fixation_distance: 2.0,
        interval: 0,
    };
    world
        .begin_interval(&setup, noise_texture(5, 600, 2))
        .unwrap();
    let rig = world.rig().state();
    assert_eq!(
        (rig.pan, rig.tilt, rig.pan_velocity, rig.tilt_velocity),
        (0.0, 0.0, 0.0, 0.0)
    );
    let gt = world.ground_truth();
    assert!(gt.vergence_error_deg.abs() < 1e-12);
    assert!((gt.pan_velocity_error - 0.3).abs() < 1e-12);
    let (left, right) = render(&mut world);
    let (dx, dy) = shift(&left, &right, 160, 160, 64, 8);
    assert!(dx.abs() < 0.5 && dy.abs() < 0.5, "({dx}, {dy})");
    // A set-up outside the ranges is an error and changes nothing.
    let before = world.snapshot();
    let bad = IntervalSetup {
        fixation_distance: 0.1,
        ..setup
    };
    assert!(world.begin_interval(&bad, noise_texture(6, 64, 1)).is_err());
    assert_eq!(world.snapshot(), before);
}

#[test]
fn the_same_seed_gives_bit_identical_images_through_resets() {
    let run = |seed: u64| {
        let mut world = world(seed);
        let mut frames = Vec::new();
        let mut resets = 0;
        for i in 0..30 {
            // Accelerate right until the pan limit forces a gaze reset.
            let cmd = EyeCommand {
                pan: 16.0,
                tilt: if i % 2 == 0 { 1.0 } else { -1.0 },
                vergence: 0.5,
            };
            resets += usize::from(world.step(cmd).gaze_reset);
            let (l, r) = render(&mut world);
            frames.push((l, r));
        }
        (frames, resets, world.snapshot())
    };
    let (a, resets, state_a) = run(42);
    let (b, _, state_b) = run(42);
    assert!(resets >= 2, "the run exercises resets");
    assert!(a == b, "bit-identical frames");
    assert_eq!(state_a, state_b);
    let (c, _, _) = run(43);
    assert!(a != c, "another seed draws other reset fixations");
}

#[test]
fn the_background_fills_every_pixel_at_every_joint_extreme() {
    let mut world = World::new(
        WorldValidParams::default(),
        Arc::new(Texture::constant(8, 8, 0.75).unwrap()),
        Arc::new(Texture::constant(8, 8, 0.25).unwrap()),
        ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    let mut left = vec![0.0; 320 * 240];
    let mut right = vec![0.0; 320 * 240];
    for pan in [-15.0, 15.0] {
        for tilt in [-15.0, 15.0] {
            for vergence in [0.2, 16.3] {
                world
                    .set_rig_state(RigState {
                        pan,
                        tilt,
                        vergence,
                        pan_velocity: 0.0,
                        tilt_velocity: 0.0,
                    })
                    .unwrap();
                world.render(&mut left, &mut right).unwrap();
                for v in left.iter().chain(&right) {
                    assert!(*v == 0.25 || *v == 0.75, "a ray missed: {v}");
                }
            }
        }
    }
    // Too small a background is rejected by the check.
    let mut params = WorldParams::default();
    params.background.width = 50.0;
    assert!(params.check().is_err());
    let mut params = WorldParams::default();
    params.background.distance = 2.0;
    assert!(params.check().is_err());
}

#[test]
fn a_sphere_stimulus_renders_and_is_fixated_at_its_nearest_point() {
    let mut params = WorldParams::default();
    params.stimulus.shape = aec_icub::StimulusShape::Sphere { diameter: 0.5 };
    let mut world = World::new(
        params.check().unwrap(),
        noise_texture(1, 256, 2),
        Arc::new(Texture::constant(8, 8, 0.25).unwrap()),
        ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    world
        .set_stimulus_state(StimulusState::at(5.0, 3.0, 1.2))
        .unwrap();
    world.fixate_stimulus().unwrap();
    let fixation = world.rig().fixation_point().unwrap();
    assert!((fixation - world.stimulus().target_point()).length() < 1e-9);
    assert!((fixation.length() - 1.2).abs() < 1e-9);
    let (left, right) = render(&mut world);
    // The centre of both views is on the sphere (not the 0.25 background) and the two views
    // agree there (zero disparity at the fixated point).
    let c = 80 * 160 + 80;
    assert!(left[c] != 0.25 && right[c] != 0.25);
    let (dx, dy) = shift(&left, &right, 160, 160, 16, 4);
    assert!(dx.abs() < 0.5 && dy.abs() < 0.5, "({dx}, {dy})");
}
