//! Every [`Level`] this CPU runs against the portable one, bit for bit: the
//! texture pass alone on hostile input, both passes over whole frames, and whole renders.
//! The levels a CPU cannot run are reported on stderr (`cargo test -- --nocapture`).

use std::sync::Arc;

use glam::{DQuat, DVec3};

use super::*;
use crate::{DeadLeavesParams, Pose, Scene, TexturedRect, TexturedSphere};

use aec_simd::levels_in_test;

/// Stimulus (clamped, slanted), tiled background (mirrored), optionally a sphere (general
/// path), and a small checkerboard-textured plane whose odd-sized texture has levels that
/// do not halve evenly.
fn scene(with_sphere: bool) -> Scene {
    let a = Arc::new(
        DeadLeavesParams::man_made()
            .size(256)
            .seed(3)
            .generate()
            .unwrap(),
    );
    let b = Arc::new(
        DeadLeavesParams::natural()
            .size(200)
            .seed(4)
            .generate()
            .unwrap(),
    );
    let c = Arc::new(Texture::checkerboard(75, 13, 1).unwrap());
    let mut s = Scene::new();
    let centre = DVec3::new(0.1, -0.05, 1.5);
    let facing = Pose::look_at(centre, centre * 2.0, DVec3::NEG_Y).unwrap();
    let slanted = Pose::new(centre, facing.rotation * DQuat::from_rotation_y(0.6));
    s.push(TexturedRect::from_pose(slanted, 1.5, 1.5, a.clone()).unwrap());
    let small = Pose::new(DVec3::new(-0.3, 0.2, 0.9), DQuat::from_rotation_x(0.9));
    s.push(TexturedRect::from_pose(small, 0.3, 0.2, c).unwrap());
    let wall = Pose::new(DVec3::new(0.0, 0.0, 6.0), DQuat::from_rotation_y(0.1));
    s.push(
        TexturedRect::from_pose(wall, 30.0, 30.0, b)
            .unwrap()
            .with_tile_size(1.5)
            .unwrap(),
    );
    if with_sphere {
        let p = Pose::new(DVec3::new(0.3, 0.1, 1.0), DQuat::IDENTITY);
        s.push(TexturedSphere::new(p, 0.2, a).unwrap());
    }
    s
}

/// Whole renders (fast path and general path together) with every level this CPU runs,
/// forced through `render_roi_with`, give the portable bits.
#[test]
fn simd_kernels_give_the_portable_bits() {
    let levels = levels_in_test("simd_kernels_give_the_portable_bits");
    for with_sphere in [false, true] {
        let s = scene(with_sphere);
        for pose in [
            Pose::default(),
            Pose::look_at(
                DVec3::new(-0.034, 0.0, 0.0),
                DVec3::new(0.0, 0.0, 1.2),
                DVec3::NEG_Y,
            )
            .unwrap(),
            Pose::new(DVec3::new(0.2, -0.1, -0.5), DQuat::from_rotation_y(-0.3)),
        ] {
            let cam = Camera::new(320, 240, 90f64.to_radians(), pose).unwrap();
            // Widths 37 and 8 end in a group of 8 pixels (AVX-512 texture tail); the
            // 648-px rows of the wide camera span three chunks, the last of 8 pixels.
            let wide = Camera::new(648, 40, 120f64.to_radians(), pose).unwrap();
            for (cam, roi) in [
                (&cam, Roi::full(&cam)),
                (&cam, Roi::new(3, 5, 37, 11)),
                (&cam, Roi::new(250, 100, 8, 3)),
                (&cam, Roi::new(80, 40, 160, 160)),
                (&wide, Roi::full(&wide)),
            ] {
                let mut portable = vec![0.0f32; roi.len()];
                let used = s
                    .render_roi_with(cam, roi, &mut portable, Level::Portable)
                    .unwrap();
                assert_eq!(used, Level::Portable);
                for &k in &levels {
                    let mut simd = vec![0.0f32; roi.len()];
                    // Each level really runs (the scene's textures fit 32-bit indices).
                    let used = s.render_roi_with(cam, roi, &mut simd, k).unwrap();
                    assert_eq!(used, k);
                    let same = simd
                        .iter()
                        .zip(&portable)
                        .all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{k:?}, sphere {with_sphere}, roi {roi:?}");
                }
            }
        }
    }
}

#[test]
fn render_roi_with_never_uses_wider_kernels_than_asked() {
    let s = scene(false);
    let cam = Camera::new(320, 240, 90f64.to_radians(), Pose::default()).unwrap();
    let roi = Roi::new(80, 40, 160, 160);
    let mut out = vec![0.0f32; roi.len()];
    for k in Level::ALL {
        let used = s.render_roi_with(&cam, roi, &mut out, k).unwrap();
        assert!(used <= k && used <= Level::detected(), "{k:?} -> {used:?}");
    }
}

/// The texture pass of every level this CPU runs (the AVX2 and AVX-512 samplers, and the
/// portable one) against the scalar sampler `Texture::sample_lod`, bit for bit, on hostile
/// input: NaN, infinite and huge coordinates and levels of detail, both address modes, `-0.0`
/// texels, odd sizes, a 1 x 1 texture and one with 18 levels (the upper halves of the
/// offset tables), levels of detail mixed within a group of 8 pixels or shared by it,
/// 120 pixels (a last group of 8 for AVX-512), and pixels of other planes left untouched.
#[test]
fn simd_samplers_give_the_scalar_bits() {
    let levels = levels_in_test("simd_samplers_give_the_scalar_bits");
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        (state >> 33) as f32 / (1u64 << 31) as f32
    };
    let special = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        1.0,
        2.0,
        0.5,
        1e7,
        -1e7,
    ];
    let n = 120;
    let coord = |next: &mut dyn FnMut() -> f32, i: usize| {
        if i.is_multiple_of(7) {
            special[(i / 7) % special.len()]
        } else {
            10.0 * next() - 5.0
        }
    };
    let us: Vec<f32> = (0..n).map(|i| coord(&mut next, i)).collect();
    let vs: Vec<f32> = (0..n).map(|i| coord(&mut next, i + 3)).collect();
    let lods: Vec<f32> = (0..n)
        .map(|i| match i % 5 {
            0 => special[(i / 5) % special.len()],
            1 => (24.0 * next() - 2.0).floor(),
            _ => 24.0 * next() - 2.0,
        })
        .collect();
    // And one level per group of 8 pixels (the AVX2 sampler's broadcast levels), with a
    // lane of another level in every third group.
    let lods_grouped: Vec<f32> = (0..n)
        .map(|i| match (i / 8 % 3, i % 8) {
            (0, 5) => 24.0 * next() - 2.0,
            _ => ((i / 8) % 22) as f32 - 2.0 + next(),
        })
        .collect();
    let which: Vec<u8> = (0..n).map(|i| [0, 1, 0, 255][i % 4]).collect();
    // Values in [0, 1] with some -0.0 (valid texels, the one signed case of the edge reads).
    let texels = |w: usize, h: usize| -> Vec<f32> {
        (0..w * h)
            .map(|i| match (i * 7919) % 1000 {
                0 => -0.0,
                j => j as f32 / 999.0,
            })
            .collect()
    };
    let textures = [
        Texture::from_pixels(35, 21, texels(35, 21)).unwrap(),
        Texture::from_pixels(600, 600, texels(600, 600)).unwrap(),
        Texture::constant(1, 1, 0.3).unwrap(),
        Texture::from_pixels(1 << 17, 1, texels(1 << 17, 1)).unwrap(),
    ];
    assert_eq!(textures[3].level_count(), 18);
    let sentinel = -7.0f32;
    for (t, lods) in textures
        .iter()
        .flat_map(|t| [(t, &lods), (t, &lods_grouped)])
    {
        for address in [Address::Clamp, Address::Mirror] {
            let expected: Vec<f32> = (0..n)
                .map(|k| {
                    if which[k] == 0 {
                        t.sample_lod(us[k], vs[k], lods[k], address)
                    } else {
                        sentinel
                    }
                })
                .collect();
            // The SIMD samplers can read every one of these textures.
            assert!(t.simd_tables().is_some());
            for &k in &levels {
                let raster = Raster { level: k };
                let mut chunk = Chunk::new();
                chunk.len = n;
                chunk.which[..n].copy_from_slice(&which);
                chunk.us[..n].copy_from_slice(&us);
                chunk.vs[..n].copy_from_slice(&vs);
                chunk.lods[..n].copy_from_slice(lods);
                chunk.vals[..n].fill(sentinel);
                // `k` runs here (`levels_in_test`), as `Raster::new` would check.
                raster.sample(t, address, 0, &mut chunk);
                assert!(
                    chunk.vals[..n]
                        .iter()
                        .zip(&expected)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{k:?}"
                );
            }
        }
    }
}

/// Both passes of every level this CPU runs against the portable passes, chunk by chunk over
/// whole frames (rows of 320 px, and of 648 px: chunks of 320, 320 and 8), bit for bit: the
/// nearest plane and its ray parameter of every pixel, and for the pixels with a plane hit
/// the texture coordinates, the level of detail and the texture value. (The values of pixels
/// without a hit are unspecified: the passes differ there.)
#[test]
fn simd_passes_give_the_portable_bits() {
    let levels = levels_in_test("simd_passes_give_the_portable_bits");
    let s = scene(false);
    let mut pixels = 0usize;
    for pose in [
        Pose::default(),
        Pose::new(DVec3::new(0.2, -0.1, -0.5), DQuat::from_rotation_y(-0.3)),
    ] {
        for cam in [
            Camera::new(320, 240, 90f64.to_radians(), pose).unwrap(),
            Camera::new(648, 40, 120f64.to_radians(), pose).unwrap(),
        ] {
            let roi = Roi::full(&cam);
            let frame = CameraFrame::new(&cam);
            let planes = FastPlanes::new(s.surfaces(), &frame, roi);
            assert_eq!(planes.len(), 3);
            let portable = Raster::new(&planes, Level::Portable);
            assert_eq!(portable.level(), Level::Portable);
            let (mut reference, mut got) = (Chunk::new(), Chunk::new());
            for &k in &levels {
                let raster = Raster::new(&planes, k);
                assert_eq!(raster.level(), k, "the scene's textures fit 32-bit indices");
                for row in 0..cam.height() {
                    let py = row as f64 + 0.5;
                    for x_start in (0..cam.width()).step_by(CHUNK) {
                        let n = (cam.width() - x_start).min(CHUNK);
                        for (r, c) in [(portable, &mut reference), (raster, &mut got)] {
                            r.begin(c, x_start, py, n);
                            r.geometry(&planes, c);
                            r.texture(&planes, c);
                        }
                        for i in 0..n {
                            let at = format!("{k:?}, row {row}, pixel {}", x_start + i);
                            assert_eq!(got.which[i], reference.which[i], "{at}");
                            assert_eq!(got.ts[i].to_bits(), reference.ts[i].to_bits(), "{at}");
                            if reference.which[i] != NONE {
                                let bits = |c: &Chunk| {
                                    [c.us[i], c.vs[i], c.lods[i], c.vals[i]].map(f32::to_bits)
                                };
                                assert_eq!(bits(&got), bits(&reference), "{at}");
                                pixels += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    // Every level compared a good share of its pixels with a plane hit.
    assert!(pixels > levels.len() * 100_000, "{pixels}");
}
