//! Rendering behaviour: fast path vs ray-cast reference, ROI vs full frame, anti-aliasing,
//! occlusion, and request errors.

use std::sync::Arc;

use aec_render::{
    Camera, DeadLeavesParams, Pose, RenderError, Roi, Scene, Texture, TexturedRect, TexturedSphere,
};
use glam::{DQuat, DVec3};

fn icub(pose: Pose) -> Camera {
    Camera::new(320, 240, 90f64.to_radians(), pose).unwrap()
}

fn std_dev(v: &[f32]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    (v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// A stimulus plane (slanted and tilted), a tiled background wall, and a sphere in front.
fn mixed_scene() -> Scene {
    let a = Arc::new(
        DeadLeavesParams::man_made()
            .size(256)
            .seed(11)
            .generate()
            .unwrap(),
    );
    let b = Arc::new(
        DeadLeavesParams::natural()
            .size(256)
            .seed(12)
            .generate()
            .unwrap(),
    );
    let mut scene = Scene::new();
    let centre = DVec3::new(0.15, -0.1, 1.4);
    let facing = Pose::look_at(centre, centre * 2.0, DVec3::NEG_Y).unwrap();
    let slanted = Pose::new(
        centre,
        facing.rotation * DQuat::from_rotation_y(0.5) * DQuat::from_rotation_x(-0.3),
    );
    scene.push(TexturedRect::from_pose(slanted, 1.5, 1.2, a.clone()).unwrap());
    let wall = Pose::new(DVec3::new(0.0, 0.0, 5.0), DQuat::from_rotation_y(0.1));
    scene.push(
        TexturedRect::from_pose(wall, 20.0, 20.0, b.clone())
            .unwrap()
            .with_tile_size(1.3)
            .unwrap(),
    );
    let sphere_pose = Pose::new(DVec3::new(-0.35, 0.2, 1.0), DQuat::from_rotation_z(0.4));
    scene.push(TexturedSphere::new(sphere_pose, 0.25, a).unwrap());
    scene
}

fn eye_poses() -> Vec<Pose> {
    let target = DVec3::new(0.05, -0.05, 1.3);
    vec![
        Pose::default(),
        Pose::look_at(DVec3::new(-0.034, 0.0, 0.0), target, DVec3::NEG_Y).unwrap(),
        Pose::look_at(DVec3::new(0.034, 0.0, 0.0), target, DVec3::NEG_Y).unwrap(),
        Pose::new(
            DVec3::new(0.1, 0.05, -0.2),
            DQuat::from_rotation_y(-0.2)
                * DQuat::from_rotation_x(0.15)
                * DQuat::from_rotation_z(0.05),
        ),
    ]
}

#[test]
fn homography_fast_path_equals_the_ray_cast_reference() {
    let scene = mixed_scene();
    for pose in eye_poses() {
        let cam = icub(pose);
        let roi = Roi::full(&cam);
        let mut fast = vec![0.0f32; roi.len()];
        let mut reference = vec![0.0f32; roi.len()];
        scene.render_roi(&cam, roi, &mut fast).unwrap();
        scene.render_roi_raycast(&cam, roi, &mut reference).unwrap();
        let mut max_err = 0.0f32;
        let mut edge_flips = 0;
        for (a, b) in fast.iter().zip(&reference) {
            let e = (a - b).abs();
            if e > 1e-4 {
                // A pixel centre within rounding of a surface edge may see the other surface.
                edge_flips += 1;
            } else {
                max_err = max_err.max(e);
            }
        }
        assert!(max_err < 1e-4, "max error {max_err}");
        assert!(edge_flips <= 2, "{edge_flips} pixels differ");
    }
}

#[test]
fn roi_equals_the_crop_of_the_full_frame() {
    let scene = mixed_scene();
    for pose in eye_poses() {
        let cam = icub(pose);
        let mut full = vec![0.0f32; 320 * 240];
        scene.render(&cam, &mut full).unwrap();
        for roi in [
            Roi::centred(&cam, 160, 160),
            Roi::new(0, 0, 1, 1),
            Roi::new(317, 201, 3, 39),
            Roi::new(13, 7, 101, 57),
        ] {
            let mut part = vec![0.0f32; roi.len()];
            scene.render_roi(&cam, roi, &mut part).unwrap();
            for row in 0..roi.height {
                let want = &full[(roi.y0 + row) * 320 + roi.x0..][..roi.width];
                assert_eq!(
                    &part[row * roi.width..][..roi.width],
                    want,
                    "{roi:?} row {row}"
                );
            }
            let mut part_rc = vec![0.0f32; roi.len()];
            scene.render_roi_raycast(&cam, roi, &mut part_rc).unwrap();
            let mut full_rc = vec![0.0f32; 320 * 240];
            scene
                .render_roi_raycast(&cam, Roi::full(&cam), &mut full_rc)
                .unwrap();
            for row in 0..roi.height {
                let want = &full_rc[(roi.y0 + row) * 320 + roi.x0..][..roi.width];
                assert_eq!(&part_rc[row * roi.width..][..roi.width], want);
            }
        }
    }
}

/// Renders a 1-texel 600 x 600 checkerboard on a 1.5 m plane at `distance`, optionally slanted,
/// and returns the central `half`-pixel-radius window (inside the plane).
fn checker_window(distance: f64, slant: f64, half: usize) -> Vec<f32> {
    let tex = Arc::new(Texture::checkerboard(600, 600, 1).unwrap());
    let pose = Pose::new(
        DVec3::new(0.0, 0.0, distance),
        DQuat::from_rotation_y(slant),
    );
    let mut scene = Scene::new();
    scene.set_miss_value(0.0);
    scene.push(TexturedRect::from_pose(pose, 1.5, 1.5, tex).unwrap());
    let cam = icub(Pose::default());
    let roi = Roi::centred(&cam, 2 * half, 2 * half);
    let mut out = vec![0.0f32; roi.len()];
    scene.render_roi(&cam, roi, &mut out).unwrap();
    out
}

#[test]
fn one_texel_checkerboard_at_2_5_m_renders_uniform_gray() {
    // 1.5 m / 600 texels at 2.5 m: about 6 texels per pixel. The plane covers +-48 px.
    let w = checker_window(2.5, 0.0, 40);
    let sd = std_dev(&w);
    assert!(sd < 0.02, "std {sd} (checker contrast 1)");
    let mean = w.iter().map(|&v| v as f64).sum::<f64>() / w.len() as f64;
    assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    // Between (1.0 to 2.0 m: 1.5 to 3.4 texels per pixel) no moire either; slanted too.
    for (d, slant) in [(1.0, 0.0), (1.5, 0.0), (2.0, 0.0), (2.5, 0.8), (1.5, -1.0)] {
        let w = checker_window(d, slant, 20);
        let sd = std_dev(&w);
        assert!(sd < 0.02, "distance {d} slant {slant}: std {sd}");
    }
}

#[test]
fn one_texel_checkerboard_at_0_3_m_is_resolved() {
    // At 0.3 m one pixel covers 0.75 texel: magnification (level 0, bilinear). The bilinear
    // reconstruction of a 1-texel checker is 0.5 +- 0.5 |1 - 2 fx| |1 - 2 fy| (fx, fy the
    // fractional texel position), whose standard deviation over uniform positions is 1/6:
    // the checker is shown at full resolution, against < 0.02 when it is filtered away.
    for d in [0.3, 0.15] {
        let sd = std_dev(&checker_window(d, 0.0, 60));
        assert!((sd - 1.0 / 6.0).abs() < 0.015, "distance {d}: std {sd}");
    }
}

#[test]
fn nearest_surface_occludes_the_ones_behind() {
    let black = Arc::new(Texture::constant(8, 8, 0.0).unwrap());
    let white = Arc::new(Texture::constant(8, 8, 1.0).unwrap());
    let gray = Arc::new(Texture::constant(8, 8, 0.25).unwrap());
    let mut scene = Scene::new();
    scene.set_miss_value(0.75);
    // Pushed back to front and front to back: the order must not matter.
    let wall = Pose::new(DVec3::new(0.0, 0.0, 4.0), DQuat::IDENTITY);
    let wall_id = scene.push(TexturedRect::from_pose(wall, 6.0, 6.0, black).unwrap());
    let sphere = Pose::new(DVec3::new(0.0, 0.0, 1.0), DQuat::IDENTITY);
    scene.push(TexturedSphere::new(sphere, 0.1, gray).unwrap());
    let plane = Pose::new(DVec3::new(0.0, 0.0, 2.0), DQuat::IDENTITY);
    let plane_id = scene.push(TexturedRect::from_pose(plane, 1.0, 1.0, white).unwrap());
    let cam = icub(Pose::default());
    let mut img = vec![0.0f32; 320 * 240];
    for render_fast in [true, false] {
        if render_fast {
            scene.render(&cam, &mut img).unwrap();
        } else {
            scene
                .render_roi_raycast(&cam, Roi::full(&cam), &mut img)
                .unwrap();
        }
        let at = |x: usize, y: usize| img[y * 320 + x];
        assert_eq!(at(160, 120), 0.25, "sphere in front");
        assert_eq!(
            at(160 + 30, 120),
            1.0,
            "plane (+-40 px at 2 m) before the wall"
        );
        assert_eq!(at(160 + 100, 120), 0.0, "wall (+-120 px at 4 m)");
        assert_eq!(at(0, 0), 0.75, "miss value");
    }
    // Moving the plane behind the wall hides it.
    let moved = Pose::new(DVec3::new(0.0, 0.0, 5.0), DQuat::IDENTITY);
    scene
        .get_mut::<TexturedRect>(plane_id)
        .unwrap()
        .set_pose(moved)
        .unwrap();
    scene.render(&cam, &mut img).unwrap();
    assert_eq!(img[120 * 320 + 190], 0.0);
    assert!(scene.get::<TexturedSphere>(wall_id).is_none());
}

#[test]
fn upright_texture_appears_upright_in_the_image() {
    // A texture with a bright top-left quadrant, on a plane facing a rotated camera.
    let mut px = vec![0.0f32; 64 * 64];
    for y in 0..32 {
        for x in 0..32 {
            px[y * 64 + x] = 1.0;
        }
    }
    let tex = Arc::new(Texture::from_pixels(64, 64, px).unwrap());
    let eye = Pose::look_at(
        DVec3::new(0.2, -0.1, 0.0),
        DVec3::new(1.0, 0.3, 2.0),
        DVec3::NEG_Y,
    )
    .unwrap();
    let cam = icub(eye);
    let centre = eye.position + (eye.rotation * DVec3::Z) * 1.0;
    let mut scene = Scene::new();
    scene.push(TexturedRect::from_pose(Pose::new(centre, eye.rotation), 0.5, 0.5, tex).unwrap());
    let mut img = vec![0.0f32; 320 * 240];
    scene.render(&cam, &mut img).unwrap();
    // The plane spans +-40 px around the centre: top-left bright, bottom-right dark.
    assert_eq!(img[(120 - 20) * 320 + 160 - 20], 1.0);
    assert_eq!(img[(120 + 20) * 320 + 160 + 20], 0.0);
    assert_eq!(img[(120 - 20) * 320 + 160 + 20], 0.0);
}

#[test]
fn bad_render_requests_are_typed_errors() {
    let scene = mixed_scene();
    let cam = icub(Pose::default());
    let mut out = vec![0.0f32; 10];
    assert!(matches!(
        scene.render_roi(&cam, Roi::new(315, 0, 10, 1), &mut out),
        Err(RenderError::RoiOutOfFrame { .. })
    ));
    assert!(matches!(
        scene.render_roi(&cam, Roi::new(0, 0, 0, 0), &mut out),
        Err(RenderError::RoiOutOfFrame { .. })
    ));
    assert!(matches!(
        scene.render_roi(&cam, Roi::new(0, 0, 3, 3), &mut out),
        Err(RenderError::BufferLength { len: 10, needed: 9 })
    ));
    assert!(matches!(
        scene.render(&cam, &mut out),
        Err(RenderError::BufferLength { .. })
    ));
}

#[test]
fn same_scene_same_pixels() {
    let a = mixed_scene();
    let b = mixed_scene();
    let cam = icub(eye_poses()[1]);
    let mut x = vec![0.0f32; 320 * 240];
    let mut y = vec![0.0f32; 320 * 240];
    a.render(&cam, &mut x).unwrap();
    b.render(&cam, &mut y).unwrap();
    assert_eq!(x, y);
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    fn pose() -> impl Strategy<Value = Pose> {
        (
            -0.3f64..0.3,
            -0.3f64..0.3,
            -0.3f64..0.3,
            -0.5f64..0.5,
            -0.5f64..0.5,
            -0.3f64..0.3,
        )
            .prop_map(|(x, y, z, yaw, pitch, roll)| {
                Pose::new(
                    DVec3::new(x, y, z),
                    DQuat::from_rotation_y(yaw)
                        * DQuat::from_rotation_x(pitch)
                        * DQuat::from_rotation_z(roll),
                )
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        /// Any rectangle pose seen from any camera pose: the homography path equals the
        /// ray-cast reference, and a world point projects back to the pixel whose ray hits it.
        #[test]
        fn fast_path_matches_reference_for_random_poses(
            eye in pose(),
            plane in pose(),
            distance in 0.3f64..3.0,
            size in 0.2f64..2.0,
        ) {
            let tex = Arc::new(DeadLeavesParams::man_made().size(64).seed(1).generate().unwrap());
            let centre = plane.position + DVec3::new(0.0, 0.0, distance);
            let rect = TexturedRect::from_pose(Pose::new(centre, plane.rotation), size, size, tex).unwrap();
            let mut scene = Scene::new();
            scene.push(rect);
            let cam = Camera::new(48, 36, 1.4, eye).unwrap();
            let roi = Roi::full(&cam);
            let mut a = vec![0.0f32; roi.len()];
            let mut b = vec![0.0f32; roi.len()];
            scene.render_roi(&cam, roi, &mut a).unwrap();
            scene.render_roi_raycast(&cam, roi, &mut b).unwrap();
            let differing = a.iter().zip(&b).filter(|(x, y)| (*x - *y).abs() > 1e-4).count();
            prop_assert!(differing <= 1, "{differing} pixels differ");
            let ray = cam.pixel_ray(17, 11);
            if let Some(h) = scene.cast_ray(&ray) {
                let p = cam.project(ray.at(h.t)).unwrap();
                prop_assert!((p - glam::DVec2::new(17.5, 11.5)).length() < 1e-6);
            }
        }
    }
}
