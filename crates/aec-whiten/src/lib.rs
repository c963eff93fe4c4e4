//! Image preprocessing of Active Efficient Coding (Lelais et al. 2019, section 2.3): from two
//! grey camera images to the binocular spatio-temporal patches that the sparse coders encode.
//!
//! # The big picture
//!
//! Every iteration, for each eye:
//!
//! 1. **Whitening** ([`WhiteningFilter`]): the image is convolved with the combined whitening /
//!    low-pass filter of Olshausen and Field (2004), frequency response
//!    `R(f) = f exp(-(f / f0)^n)` with `f` the radial frequency in cycles/pixel, `f0 = 0.4`
//!    (the paper's "96 px/image" over 240 rows) and `n = 4` ([`WhiteningParams::paper`]). It is
//!    applied by cosine transforms, i.e. with the image mirrored at its border. The agent
//!    whitens only a region of interest: the coarse window plus [`RECOMMENDED_MARGIN`] pixels on
//!    every side (160 x 160 for the paper), which reproduces whitening the full 320 x 240 frame
//!    in the window to the tolerance stated there.
//! 2. **Scales** ([`ScaleParams`] checked into [`Scale`]): a window centred on the image centre
//!    is cut out, reduced by the Gaussian pyramid ([`reduce`], MATLAB `impyramid` semantics)
//!    and cut into `patch x patch` patches with a stride. Paper: coarse = 128 px window reduced
//!    twice to 32 px, fine = 64 px not reduced, 8 x 8 patches every 4 px: 49 and 225 patches.
//! 3. **Normalisation** ([`normalise_patch`]): each monocular patch gets zero mean and unit L2
//!    norm; a constant patch stays all zeros.
//!
//! Then, per scale, the patches of both eyes at `t` and `t-1` are concatenated into binocular
//! spatio-temporal patches `[left_t, right_t, left_t-1, right_t-1]` ([`BinocularLayout`], 256
//! values for 8 x 8) and written as a `dim x P` column-major batch, the input of `aec-sparse`.
//! The `t-1` halves are the previous iteration's [`MonocularPatches`], kept, not recomputed.
//!
//! Everything is `f32`; the objects own their plans and scratch, so the per-iteration calls
//! ([`WhiteningFilter::apply`], [`Scale::extract`], [`BinocularLayout::assemble`]) allocate
//! nothing. Decisions the paper leaves open are in `docs/preprocessing.md`.
//!
//! # Example
//!
//! ```
//! use aec_whiten::{
//!     RECOMMENDED_MARGIN, ScaleParams, SubField, WhiteningFilter, WhiteningParams,
//! };
//!
//! // A synthetic 160 x 160 region of interest per eye (coarse window 128 + 2 * 16 margin).
//! let side = 128 + 2 * RECOMMENDED_MARGIN;
//! let image = |shift: f32| -> Vec<f32> {
//!     (0..side * side)
//!         .map(|i| {
//!             let (x, y) = ((i % side) as f32 + shift, (i / side) as f32);
//!             (0.3 * x).sin() * (0.11 * y).cos() + 0.5 * (0.05 * (x + 2.0 * y)).sin()
//!         })
//!         .collect()
//! };
//! let (left, right) = (image(0.0), image(2.0)); // the right eye sees a 2 px disparity
//!
//! let mut filter = WhiteningParams::paper().plan(side, side)?;
//! let mut white_left = vec![0.0; side * side];
//! let mut white_right = vec![0.0; side * side];
//! filter.apply(&left, &mut white_left)?;
//! filter.apply(&right, &mut white_right)?;
//!
//! for params in [ScaleParams::coarse(), ScaleParams::fine()] {
//!     let mut scale = params.check(side, side)?;
//!     let (mut l, mut r) = (scale.new_patches(), scale.new_patches());
//!     scale.extract(&white_left, &mut l)?;
//!     scale.extract(&white_right, &mut r)?;
//!     // First frame: no previous one, so the t-1 halves repeat the current frame.
//!     let layout = scale.layout();
//!     let mut batch = vec![0.0; layout.dim() * scale.patch_count()];
//!     layout.assemble(&l, &r, &l, &r, &mut batch)?;
//!
//!     assert_eq!(layout.dim(), 256);
//!     assert_eq!(scale.patch_count(), if params == ScaleParams::coarse() { 49 } else { 225 });
//!     // Column 0 is binocular patch 0; its right_t sub-field is the right eye's patch 0 of
//!     // zero mean and unit norm.
//!     let right_t = layout.sub_field(&batch[..256], SubField::RightCurrent)?;
//!     assert_eq!(right_t, r.patch(0).unwrap());
//!     let norm: f32 = right_t.iter().map(|v| v * v).sum::<f32>().sqrt();
//!     assert!((norm - 1.0).abs() < 1e-5);
//! }
//! # Ok::<(), aec_whiten::Error>(())
//! ```
#![warn(missing_docs)]

mod error;
mod layout;
mod patches;
mod pyramid;
mod scale;
mod whitening;

pub use error::{Error, Result, ScaleParamsError, WhiteningParamsError};
pub use layout::{BinocularLayout, SubField};
pub use patches::MonocularPatches;
pub use pyramid::{reduce, reduce_into, reduced_len};
pub use scale::{Scale, ScaleParams, normalise_patch};
pub use whitening::{RECOMMENDED_MARGIN, WhiteningFilter, WhiteningParams, WhiteningValidParams};
