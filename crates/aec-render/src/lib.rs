//! Anti-aliased ray casting of textured surfaces for the AEC world.
//!
//! # The big picture
//!
//! The paper (Lelais et al. 2019, section 2.2) renders its iCub world with Gazebo: two
//! 320 x 240 px cameras with a 90 deg horizontal field of view look at a 1.5 m x 1.5 m plane
//! textured with a 600 x 600 px natural image, in front of a textured background. This crate
//! replaces that with an analytic renderer that is exact, fast and deterministic:
//!
//! - [`Texture`]: grayscale `f32` image (values in `[0, 1]`) with a mip-map pyramid and
//!   trilinear sampling by pixel footprint; see [`texture`] for texture coordinates and
//!   [`Address`] for what lies outside `[0, 1]`.
//! - Texture sources: seeded dead-leaves generators ([`DeadLeavesParams`], the embedded
//!   default: a "man-made" variant of mostly axis-aligned rectangles and a "natural" one of
//!   disks, both with a roughly `1/f` amplitude spectrum), and PNG/JPEG files
//!   ([`ImageLoader`]: gray, centre crop, rescale; folders as a seeded train/test
//!   [`TextureSplit`]). [`write_png`] writes images for figures.
//! - [`Camera`]: pinhole, width x height, horizontal field of view, [`Pose`].
//! - [`Surface`]: the ray-hit trait (one required method); [`TexturedRect`] (any orientation,
//!   for slant and tilt; with tiling for a background wall) and [`TexturedSphere`].
//! - [`Scene`]: surfaces, nearest hit, rendering of the full frame or of a region of interest
//!   ([`Roi`]) into a caller buffer, allocation-free.
//!
//! The anti-aliasing matters: at 2.5 m one camera pixel covers about 6 texels of the stimulus,
//! and point sampling would alias exactly the statistics the sparse coders learn. Every pixel
//! reads the texture trilinearly at the level of detail of its footprint (the Jacobian of the
//! pixel-to-texture map). Planes are rendered through a per-frame pixel-to-texture
//! homography (a few multiply-adds and one division per pixel and plane); other surfaces
//! through [`Surface::cast_ray`] with ray differentials. Both give the same result (tested).
//! Design decisions are in `docs/rendering.md`.
//!
//! # Frames and pixels (the convention every user of this crate relies on)
//!
//! **Camera frame**: right-handed, `+x` = image right, `+y` = image down, `+z` = forward along
//! the optical axis (the OpenCV convention).
//!
//! **World frame**: right-handed, and identical to the camera frame of a camera whose pose
//! rotation is the identity: `+x` right, `+y` **down**, `+z` forward. World "up" is `-y`
//! (`DVec3::NEG_Y`). Lengths are metres.
//!
//! **Pose**: [`Pose::rotation`] is the camera-to-world rotation: its matrix columns are the
//! camera's right, down and forward axes in world coordinates; a world point `p` has camera
//! coordinates `q = rotation^-1 (p - position)`. With glam's constructors,
//! `DQuat::from_rotation_y(a)` with `a > 0` turns the gaze to the right (forward `+z` towards
//! `+x`), and `DQuat::from_rotation_x(a)` with `a > 0` turns it **up** (towards `-y`).
//!
//! **Pixels**: row-major, row 0 at the top; pixel `(x, y)` covers the continuous image square
//! `[x, x+1) x [y, y+1)` and its centre is at `(x + 0.5, y + 0.5)`. The principal point is
//! `(W/2, H/2)`, exactly between the four central pixels. The focal length in pixels is
//! `f = (W/2) / tan(hfov/2)` (160 px for the iCub camera), square pixels.
//!
//! **Pixel to ray**: the image point `(px, py)` (pixel centre `px = x + 0.5`, `py = y + 0.5`)
//! has camera-frame direction `((px - W/2) / f, (py - H/2) / f, 1)`; the world ray is
//! `position + t * rotation * that`, so the ray parameter `t` is the depth along the optical
//! axis. [`Camera::project`] is the inverse map.
//!
//! **Textures on surfaces**: texture `u` grows to the right, `v` downwards. A
//! [`TexturedRect`] built from a pose ([`TexturedRect::from_pose`]) spans the pose's x and y
//! axes, so a rectangle given the rotation of a camera that looks at it appears upright and
//! unmirrored to that camera; its normal is the pose's z axis (pointing away from the viewer).
//!
//! # Example
//!
//! A man-made dead-leaves texture on the paper's 1.5 m stimulus plane 1 m in front of an
//! iCub-like camera, rendered in full and in the central 160 x 160 region of interest the agent
//! uses:
//!
//! ```
//! use std::sync::Arc;
//! use aec_render::{Camera, DeadLeavesParams, Pose, Roi, Scene, TexturedRect};
//! use glam::{DQuat, DVec3};
//!
//! let texture = Arc::new(DeadLeavesParams::man_made().size(300).seed(7).generate()?);
//! // Facing the camera, upright: the plane's frame is the camera's (identity) frame.
//! let plane = TexturedRect::from_pose(
//!     Pose::new(DVec3::new(0.0, 0.0, 1.0), DQuat::IDENTITY),
//!     1.5,
//!     1.5,
//!     texture,
//! )?;
//! let mut scene = Scene::new();
//! scene.push(plane);
//!
//! let camera = Camera::new(320, 240, 90f64.to_radians(), Pose::default())?;
//! let mut frame = vec![0.0f32; 320 * 240];
//! scene.render(&camera, &mut frame)?;
//! assert!(frame.iter().all(|v| (0.0..=1.0).contains(v)));
//!
//! let roi = Roi::centred(&camera, 160, 160);
//! assert_eq!((roi.x0, roi.y0), (80, 40));
//! let mut window = vec![0.0f32; roi.len()];
//! scene.render_roi(&camera, roi, &mut window)?;
//! // The ROI is exactly the crop of the full frame.
//! for row in 0..160 {
//!     assert_eq!(&window[row * 160..][..160], &frame[(40 + row) * 320 + 80..][..160]);
//! }
//! // The plane's centre projects to the principal point, between the four central pixels.
//! let centre = camera.project(DVec3::new(0.0, 0.0, 1.0)).unwrap();
//! assert_eq!(centre, camera.principal_point());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Current state
//!
//! Everything above is implemented and tested (fast path against the ray-cast reference, ROI
//! against the full frame, checkerboard anti-aliasing, spectra, file errors). Silhouette edges
//! are not anti-aliased and the filtering is isotropic (see `docs/rendering.md`). The fast path
//! has portable, AVX2 and AVX-512 kernels (a [`Level`] from aec-simd, chosen at run time, all
//! with the same bits); rendering both eyes' 160 x 160 ROI takes about 0.22 ms of CPU time with AVX-512 and
//! 0.48 ms with AVX2 on the (loaded) Intel development machine, 0.47-0.54 ms with AVX2 on an AMD
//! Zen 3 one, for a 0.5 ms target (`docs/PERFORMANCE.md`).
#![warn(missing_docs)]

pub mod camera;
pub mod error;
pub mod io;
pub mod procedural;
mod raster;
pub mod ray;
pub mod rect;
pub mod roi;
pub mod scene;
pub mod sphere;
pub mod surface;
pub mod texture;

pub use camera::{Camera, Pose};
pub use error::{
    CameraError, DeadLeavesParamsError, ImageFileError, RenderError, SurfaceError, TextureError,
};
pub use io::{ImageLoader, NamedTexture, SplitSizes, TextureSplit, write_png};
pub use procedural::{DeadLeaves, DeadLeavesParams, LeafShape};
pub use ray::Ray;
pub use rect::TexturedRect;
pub use roi::Roi;
pub use scene::{Level, MAX_FAST_PLANES, Scene, SurfaceId};
pub use sphere::TexturedSphere;
pub use surface::{PlanarMap, Surface, SurfaceHit, T_MIN};
pub use texture::{Address, Texture};
