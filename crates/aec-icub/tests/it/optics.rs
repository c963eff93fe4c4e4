//! The per-eye optics of `[world.optics]`: blur (and its margin), the per-interval schedule,
//! strabismus, magnification, and the checks of their values.

use std::sync::Arc;

use aec_icub::{
    BlurSchedule, Eye, EyeOptics, GaussianBlur, IcubParamsError, IntervalSetup, OpticsParams,
    StimulusState, World, WorldParams,
};
use aec_render::{Camera, Roi, Texture};
use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn world_with(optics: OpticsParams, stimulus: Arc<Texture>, stimulus_width: f64) -> World {
    let mut params = WorldParams {
        optics,
        ..WorldParams::default()
    };
    params.stimulus.shape = aec_icub::StimulusShape::Plane {
        width: stimulus_width,
    };
    let mut world = World::new(
        params.check().expect("valid optics"),
        Arc::clone(&stimulus),
        crate::common::noise_texture(2, 600, 2),
        ChaCha8Rng::seed_from_u64(3),
    )
    .expect("world");
    let setup = IntervalSetup {
        texture: 0,
        stimulus: StimulusState::at(0.0, 0.0, 1.0),
        fixation_distance: 1.0,
        interval: 0,
    };
    world.begin_interval(&setup, stimulus).expect("interval");
    world
}

/// The stimulus texture a world was built with (kept by the scene).
fn stimulus_of(world: &World) -> Arc<Texture> {
    world
        .scene()
        .get::<aec_render::TexturedRect>(aec_render::SurfaceId(0))
        .expect("a plane stimulus")
        .texture()
        .clone()
}

fn right(o: EyeOptics) -> OpticsParams {
    OpticsParams {
        right: o,
        ..OpticsParams::default()
    }
}

fn both(o: EyeOptics) -> OpticsParams {
    OpticsParams {
        left: o.clone(),
        right: o,
        ..OpticsParams::default()
    }
}

fn render(world: &mut World, view: usize) -> (Vec<f32>, Vec<f32>) {
    let roi = world.centred_roi(view, view);
    let (mut l, mut r) = (vec![0.0; roi.len()], vec![0.0; roi.len()]);
    world.render_roi(&mut l, &mut r, roi).expect("render");
    (l, r)
}

fn std_dev(v: &[f32]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    (v.iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// A grating texture: `vertical` bars (luminance varies along x) or horizontal ones.
fn grating(vertical: bool, period: usize) -> Arc<Texture> {
    let n = 600;
    let px = (0..n * n)
        .map(|i| {
            let t = if vertical { i % n } else { i / n } as f64;
            (0.5 + 0.4 * (2.0 * std::f64::consts::PI * t / period as f64).sin()) as f32
        })
        .collect();
    Arc::new(Texture::from_pixels(n, n, px).expect("texture"))
}

/// The exact separable Gaussian (f64, truncated at 6 sigma, normalised; the border of `src`
/// replicated beyond it) of `src` (`w x h`) at its centre `ow x oh` region.
fn reference_blur(
    src: &[f32],
    (w, h): (usize, usize),
    (sx, sy): (f64, f64),
    (ow, oh): (usize, usize),
) -> Vec<f64> {
    let kernel = |s: f64| -> Vec<f64> {
        if s == 0.0 {
            return vec![1.0];
        }
        let r = (6.0 * s).ceil() as i64;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * s * s)).exp())
            .collect();
        let sum: f64 = k.iter().sum();
        k.iter().map(|v| v / sum).collect()
    };
    let (kx, ky) = (kernel(sx), kernel(sy));
    let (rx, ry) = ((kx.len() / 2) as i64, (ky.len() / 2) as i64);
    let at = |x: i64, y: i64| {
        f64::from(src[(y.clamp(0, h as i64 - 1) as usize) * w + x.clamp(0, w as i64 - 1) as usize])
    };
    let (x0, y0) = ((w - ow) / 2, (h - oh) / 2);
    let mut rows = vec![0.0; w * h];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            rows[y as usize * w + x as usize] = (0..kx.len())
                .map(|k| kx[k] * at(x + k as i64 - rx, y))
                .sum();
        }
    }
    let row = |x: usize, y: i64| rows[(y.clamp(0, h as i64 - 1) as usize) * w + x];
    let mut out = vec![0.0; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            let (gx, gy) = (x + x0, (y + y0) as i64);
            out[y * ow + x] = (0..ky.len())
                .map(|k| ky[k] * row(gx, gy + k as i64 - ry))
                .sum();
        }
    }
    out
}

#[test]
fn sigma_zero_and_the_papers_normal_leave_the_image_unchanged() {
    let texture = crate::common::noise_texture(1, 600, 2);
    let mut plain = world_with(OpticsParams::default(), Arc::clone(&texture), 1.5);
    let (l0, r0) = render(&mut plain, 160);
    for sigma in [0.0, 0.1] {
        let optics = both(EyeOptics {
            blur_sigma_x_px: sigma,
            blur_sigma_y_px: sigma,
            ..EyeOptics::default()
        });
        let mut world = world_with(optics, Arc::clone(&texture), 1.5);
        assert_eq!(
            world.blur_on(),
            [false, false],
            "sigma {sigma} blurs nothing"
        );
        let (l, r) = render(&mut world, 160);
        assert_eq!((l, r), (l0.clone(), r0.clone()), "sigma {sigma}");
    }
}

#[test]
fn the_blur_matches_the_exact_gaussian() {
    // A noise image (values in [0, 1)), blurred by the world's filter and by the exact f64
    // Gaussian. The sampled Gaussian (sigma < 2.5) is exact up to f32 rounding; the recursive
    // one (from 2.5 on) is within 1e-3 of the image's range (it measures 6e-4 at sigma 2.5,
    // 2e-4 at 33; the third-order filter this replaced was 4e-3 off at 33).
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (sx, sy, tolerance) in [
        (1.0, 0.0, 1e-5),
        (0.0, 2.0, 1e-5),
        (2.49, 1.5, 1e-5),
        (2.5, 0.0, 1e-3),
        (0.0, 4.0, 1e-3),
        (12.0, 0.0, 1e-3),
        (33.0, 0.0, 1e-3),
        (0.0, 33.0, 1e-3),
        (8.0, 33.0, 1e-3),
        (33.0, 33.0, 1e-3),
        (240.0, 0.0, 1e-3),
    ] {
        let mut blur = GaussianBlur::new(sx, sy);
        let (mx, my) = blur.margins();
        assert_eq!(
            (mx, my),
            ((3.0 * sx).ceil() as usize, (3.0 * sy).ceil() as usize)
        );
        let (w, h) = (64, 48);
        let (sw, sh) = (w + 2 * mx, h + 2 * my);
        let src: Vec<f32> = (0..sw * sh)
            .map(|_| rand::RngExt::random::<f32>(&mut rng))
            .collect();
        let mut out = vec![0.0; w * h];
        blur.apply(&src, w, h, &mut out);
        // The reference over the same source, at the same centre (its wider support reads the
        // replicated border, as the filter does beyond the margin).
        let reference = reference_blur(&src, (sw, sh), (sx, sy), (w, h));
        let worst = out
            .iter()
            .zip(&reference)
            .map(|(&a, &b)| (f64::from(a) - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < tolerance, "sigma ({sx}, {sy}): max error {worst}");
    }
}

#[test]
fn the_blurred_window_is_the_blur_of_the_scene_not_of_a_border() {
    // The world's blurred view against a crop of the exact blur of a render twice as wide in
    // its margins: the 3-sigma margin leaves the window's edge within the filter's accuracy.
    let sigma = 12.0;
    let optics = right(EyeOptics {
        blur_sigma_x_px: sigma,
        blur_sigma_y_px: sigma,
        ..EyeOptics::default()
    });
    let mut world = world_with(optics, crate::common::noise_texture(1, 600, 2), 4.0);
    assert_eq!(world.blur_on(), [false, true]);
    let view = 160;
    let (_, blurred) = render(&mut world, view);
    let camera = world.camera(Eye::Right);
    let m = (6.0 * sigma) as usize;
    let (w, h) = (camera.width() + 2 * m, camera.height() + 2 * m);
    let large = Camera::new(
        w,
        h,
        2.0 * (0.5 * w as f64 / camera.focal_length_px()).atan(),
        camera.pose,
    )
    .expect("camera");
    let side = view + 2 * m;
    let roi = Roi::new((w - side) / 2, (h - side) / 2, side, side);
    let mut src = vec![0.0; roi.len()];
    world
        .scene()
        .render_roi(&large, roi, &mut src)
        .expect("render");
    let reference = reference_blur(&src, (side, side), (sigma, sigma), (view, view));
    let (mut worst_edge, mut worst) = (0.0f64, 0.0f64);
    for y in 0..view {
        for x in 0..view {
            let e = (f64::from(blurred[y * view + x]) - reference[y * view + x]).abs();
            worst = worst.max(e);
            if x == 0 || y == 0 || x == view - 1 || y == view - 1 {
                worst_edge = worst_edge.max(e);
            }
        }
    }
    assert!(worst < 4e-3, "max error {worst}");
    assert!(
        worst_edge < 4e-3,
        "max error at the window's edge {worst_edge}"
    );
    // Without the margin (a render of the window alone, its border replicated) the edge is
    // visibly wrong: the margin is what makes the difference.
    let camera_roi = world.centred_roi(view, view);
    let mut bare = vec![0.0; camera_roi.len()];
    world
        .scene()
        .render_roi(&camera, camera_roi, &mut bare)
        .expect("render");
    let padded = reference_blur(&bare, (view, view), (sigma, sigma), (view, view));
    let bare_edge = (0..view)
        .map(|x| (padded[x] - reference[x]).abs())
        .fold(0.0, f64::max);
    assert!(bare_edge > 10.0 * worst_edge, "{bare_edge} vs {worst_edge}");
}

#[test]
fn a_vertical_only_blur_keeps_vertical_edges_and_removes_horizontal_ones() {
    // The paper's vertical and horizontal rearing (33 px along one axis, 0.1 px along the
    // other) on bars of a 60 px period: a Gaussian scales a sinusoid of period P by
    // exp(-2 pi^2 sigma^2 / P^2), 0.003 at 33 px (at 8 px it would be 0.70: no flattening).
    for (sigma_x, sigma_y) in [(0.1, 33.0), (33.0, 0.1)] {
        let blur_along_y = sigma_y > sigma_x;
        let optics = both(EyeOptics {
            blur_sigma_x_px: sigma_x,
            blur_sigma_y_px: sigma_y,
            ..EyeOptics::default()
        });
        for vertical_bars in [true, false] {
            let texture = grating(vertical_bars, 60);
            let mut plain = world_with(OpticsParams::default(), Arc::clone(&texture), 4.0);
            let mut blurred = world_with(optics.clone(), texture, 4.0);
            let (l0, _) = render(&mut plain, 128);
            let (l1, _) = render(&mut blurred, 128);
            let kept = vertical_bars == blur_along_y;
            let ratio = std_dev(&l1) / std_dev(&l0);
            if kept {
                let worst = l0
                    .iter()
                    .zip(&l1)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                assert!(worst < 0.01, "bars along the blur keep: max change {worst}");
                assert!(ratio > 0.98, "{ratio}");
            } else {
                assert!(
                    ratio < 0.02,
                    "bars across the blur flatten: contrast ratio {ratio}"
                );
            }
        }
    }
}

#[test]
fn blur_probabilities_and_the_alternating_schedule_do_what_they_say() {
    let blur = |p: f64| EyeOptics {
        blur_sigma_y_px: 33.0,
        blur_probability: p,
        ..EyeOptics::default()
    };
    let optics = OpticsParams {
        left: blur(1.0),
        right: blur(0.0),
        ..OpticsParams::default()
    };
    for k in 0..200 {
        assert_eq!(optics.blur_on(7, k), [true, false]);
    }
    let optics = OpticsParams {
        left: blur(0.5),
        right: blur(0.5),
        ..OpticsParams::default()
    };
    let n = 4000;
    let (mut left, mut right, mut both_on) = (0, 0, 0);
    for k in 0..n {
        let [l, r] = optics.blur_on(11, k);
        left += usize::from(l);
        right += usize::from(r);
        both_on += usize::from(l && r);
    }
    let share = |c: usize| c as f64 / n as f64;
    assert!((share(left) - 0.5).abs() < 0.03, "{}", share(left));
    assert!((share(right) - 0.5).abs() < 0.03, "{}", share(right));
    assert!(
        (share(both_on) - 0.25).abs() < 0.03,
        "independent: {}",
        share(both_on)
    );
    // The draw is a pure function of the key and the interval; another key, other draws.
    assert_eq!(optics.blur_on(11, 17), optics.blur_on(11, 17));
    assert_ne!(
        (0..64).map(|k| optics.blur_on(11, k)).collect::<Vec<_>>(),
        (0..64).map(|k| optics.blur_on(12, k)).collect::<Vec<_>>()
    );
    let alternating = OpticsParams {
        left: blur(1.0),
        right: blur(1.0),
        schedule: BlurSchedule::Alternating,
        ..OpticsParams::default()
    };
    for k in 0..10 {
        assert_eq!(alternating.blur_on(3, k), [k % 2 == 0, k % 2 == 1]);
    }
    // The world takes the interval's number from the set-up.
    let mut world = world_with(alternating, crate::common::noise_texture(1, 600, 2), 1.5);
    let texture = stimulus_of(&world);
    for k in 0..4u64 {
        let setup = IntervalSetup {
            texture: 0,
            stimulus: StimulusState::at(0.0, 0.0, 1.5),
            fixation_distance: 1.0,
            interval: k,
        };
        world.begin_interval(&setup, Arc::clone(&texture)).unwrap();
        assert_eq!(world.blur_on(), [k % 2 == 0, k % 2 == 1]);
    }
}

#[test]
fn strabismus_turns_the_optical_axis_by_its_angles() {
    let texture = crate::common::noise_texture(1, 600, 2);
    let plain = world_with(OpticsParams::default(), Arc::clone(&texture), 1.5);
    let axis = |w: &World, eye| w.camera(eye).pose.rotation * DVec3::Z;
    for (inward, upward) in [(10.0, 0.0), (3.0, 0.0), (0.0, 4.0), (-5.0, -2.0)] {
        let world = world_with(
            right(EyeOptics {
                inward_deg: inward,
                upward_deg: upward,
                ..EyeOptics::default()
            }),
            Arc::clone(&texture),
            1.5,
        );
        let (a, b) = (axis(&plain, Eye::Right), axis(&world, Eye::Right));
        let angle = a.angle_between(b).to_degrees();
        let want = inward.hypot(upward);
        assert!((angle - want).abs() < 0.05, "{angle} vs {want}");
        // Inward is nasal: to the left (-x) for the right eye; up is -y.
        assert_eq!((b.x - a.x) < 0.0, inward > 0.0, "inward {inward}");
        if upward != 0.0 {
            assert_eq!(b.y < a.y, upward > 0.0, "upward {upward}");
        }
        // The left eye and the joints (which the ground truth reads) do not move.
        assert_eq!(world.camera(Eye::Left).pose, plain.camera(Eye::Left).pose);
        assert_eq!(world.rig().state(), plain.rig().state());
        assert_eq!(world.ground_truth(), plain.ground_truth());
    }
}

#[test]
fn the_fixation_point_has_zero_disparity_without_optics_and_the_strabismus_angle_with_it() {
    let texture = crate::common::noise_texture(1, 600, 2);
    let plain = world_with(OpticsParams::default(), Arc::clone(&texture), 1.5);
    let point = plain.rig().fixation_point().expect("converging");
    let centre = plain.camera(Eye::Left).principal_point();
    for eye in [Eye::Left, Eye::Right] {
        let p = plain.camera(eye).project(point).expect("in front");
        assert!((p - centre).length() < 1e-9, "{eye:?}: {p}");
    }
    let squint = world_with(
        right(EyeOptics {
            inward_deg: 10.0,
            ..EyeOptics::default()
        }),
        texture,
        1.5,
    );
    let p = squint.camera(Eye::Right).project(point).expect("in front");
    let f = squint.camera(Eye::Right).focal_length_px();
    let want = f * 10f64.to_radians().tan();
    assert!(
        (p.x - centre.x - want).abs() < 1e-6,
        "{} vs {want}",
        p.x - centre.x
    );
    assert!((p.y - centre.y).abs() < 1e-9);
}

#[test]
fn magnification_scales_the_image_about_its_centre() {
    let texture = crate::common::noise_texture(1, 600, 2);
    let plain = world_with(OpticsParams::default(), Arc::clone(&texture), 1.5);
    for m in [0.8, 1.1, 1.25] {
        let world = world_with(
            right(EyeOptics {
                magnification: m,
                ..EyeOptics::default()
            }),
            Arc::clone(&texture),
            1.5,
        );
        let (a, b) = (plain.camera(Eye::Right), world.camera(Eye::Right));
        assert_eq!((a.width(), a.height()), (b.width(), b.height()));
        let c = a.principal_point();
        for point in [
            DVec3::new(0.1, -0.05, 1.2),
            DVec3::new(-0.2, 0.15, 2.0),
            DVec3::new(0.0, 0.3, 1.0),
        ] {
            let (pa, pb) = (a.project(point).unwrap(), b.project(point).unwrap());
            assert!(
                ((pb - c) - m * (pa - c)).length() < 1e-9,
                "m {m}: {pa} {pb}"
            );
        }
        // The rendered centre pixel sees the same scene point through both.
        assert_eq!(world.camera(Eye::Left), plain.camera(Eye::Left));
    }
}

#[test]
fn contrast_scales_the_image_about_mid_gray_and_one_changes_nothing() {
    let texture = crate::common::noise_texture(11, 256, 4);
    let roi = Roi::new(100, 80, 96, 64);
    let render = |optics: OpticsParams| {
        let mut world = world_with(optics, Arc::clone(&texture), 1.0);
        let (mut left, mut right) = (vec![0.0; roi.len()], vec![0.0; roi.len()]);
        world
            .render_roi(&mut left, &mut right, roi)
            .expect("render");
        (left, right)
    };
    let (plain_left, plain_right) = render(OpticsParams::default());
    let unit = render(right(EyeOptics {
        contrast: 1.0,
        ..EyeOptics::default()
    }));
    assert_eq!(
        (&unit.0, &unit.1),
        (&plain_left, &plain_right),
        "contrast 1 is no change"
    );
    for gain in [0.0_f32, 0.5, 2.0] {
        let (left, right_eye) = render(right(EyeOptics {
            contrast: f64::from(gain),
            ..EyeOptics::default()
        }));
        assert_eq!(left, plain_left, "the other eye is untouched");
        for (&v, &p) in right_eye.iter().zip(&plain_right) {
            assert_eq!(v, 0.5 + gain * (p - 0.5), "gain {gain}");
        }
    }
    // With a blur the gain applies to the blurred pixels, exactly.
    let blurred = EyeOptics {
        blur_sigma_x_px: 3.0,
        blur_sigma_y_px: 3.0,
        ..EyeOptics::default()
    };
    let (_, soft) = render(right(blurred.clone()));
    let (_, strong) = render(right(EyeOptics {
        contrast: 2.0,
        ..blurred
    }));
    for (&v, &p) in strong.iter().zip(&soft) {
        assert_eq!(v, 0.5 + 2.0 * (p - 0.5));
    }
    assert!(
        right(EyeOptics {
            contrast: 2.0,
            ..EyeOptics::default()
        })
        .is_active()
    );
}

#[test]
fn bad_optics_values_are_typed_errors_naming_the_key() {
    let check = |optics: OpticsParams| {
        WorldParams {
            optics,
            ..WorldParams::default()
        }
        .check()
        .map(|_| ())
    };
    let cases: Vec<(OpticsParams, &str)> = vec![
        (
            right(EyeOptics {
                blur_sigma_y_px: -1.0,
                ..EyeOptics::default()
            }),
            "optics.right.blur_sigma_y_px",
        ),
        (
            both(EyeOptics {
                blur_sigma_x_px: f64::NAN,
                ..EyeOptics::default()
            }),
            "optics.left.blur_sigma_x_px",
        ),
        (
            right(EyeOptics {
                blur_probability: 1.5,
                ..EyeOptics::default()
            }),
            "optics.right.blur_probability",
        ),
        (
            right(EyeOptics {
                magnification: 0.0,
                ..EyeOptics::default()
            }),
            "optics.right.magnification",
        ),
        (
            right(EyeOptics {
                magnification: 10.0,
                ..EyeOptics::default()
            }),
            "optics.right.magnification",
        ),
        (
            right(EyeOptics {
                inward_deg: 45.0,
                ..EyeOptics::default()
            }),
            "optics.right.inward_deg",
        ),
        (
            right(EyeOptics {
                contrast: -1.0,
                ..EyeOptics::default()
            }),
            "optics.right.contrast",
        ),
        (
            both(EyeOptics {
                contrast: f64::NAN,
                ..EyeOptics::default()
            }),
            "optics.left.contrast",
        ),
        (
            right(EyeOptics {
                upward_deg: f64::INFINITY,
                ..EyeOptics::default()
            }),
            "optics.right.upward_deg",
        ),
    ];
    for (optics, key) in cases {
        match check(optics) {
            Err(
                IcubParamsError::NotFinite { name, .. } | IcubParamsError::OutOfRange { name, .. },
            ) => {
                assert_eq!(name, key);
            }
            other => panic!("{key}: {other:?}"),
        }
    }
    let alternating = OpticsParams {
        schedule: BlurSchedule::Alternating,
        ..right(EyeOptics {
            blur_probability: 0.5,
            ..EyeOptics::default()
        })
    };
    assert!(matches!(
        check(alternating),
        Err(IcubParamsError::ProbabilityUnderAlternating {
            name: "optics.right.blur_probability",
            ..
        })
    ));
    // Values at the ends of the ranges pass.
    check(right(EyeOptics {
        blur_sigma_x_px: 240.0,
        blur_probability: 0.0,
        inward_deg: -30.0,
        magnification: 2.0,
        ..EyeOptics::default()
    }))
    .expect("in range");
}
