//! Typed errors of the crate (each names the offending value or file).

use std::path::PathBuf;

use thiserror::Error;

/// Invalid camera intrinsics or pose.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CameraError {
    /// Width or height is zero.
    #[error("camera size must be non-zero, got {width} x {height}")]
    ZeroSize {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
    },
    /// The horizontal field of view is not in (0, pi).
    #[error("horizontal field of view must be in (0, pi) radians, got {horizontal_fov}")]
    FieldOfView {
        /// Requested field of view (radians).
        horizontal_fov: f64,
    },
    /// Position not finite or rotation not a unit quaternion.
    #[error(
        "pose must be finite with a unit rotation, got position {position:?}, rotation {rotation:?}"
    )]
    NonFinitePose {
        /// Requested position.
        position: [f64; 3],
        /// Requested rotation (x, y, z, w).
        rotation: [f64; 4],
    },
    /// `look_at` cannot build a frame from these vectors.
    #[error("cannot look from {position:?} at {target:?} with up {up:?}")]
    DegenerateLookAt {
        /// Camera position.
        position: [f64; 3],
        /// Target point.
        target: [f64; 3],
        /// Up vector.
        up: [f64; 3],
    },
}

/// Invalid texture data.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum TextureError {
    /// Width or height is zero.
    #[error("texture size must be non-zero, got {width} x {height}")]
    ZeroSize {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
    },
    /// The pixel buffer does not hold `width * height` values.
    #[error("texture of {width} x {height} needs {} values, got {len}", width * height)]
    LengthMismatch {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
        /// Length of the buffer given.
        len: usize,
    },
    /// A texel is NaN, infinite or outside [0, 1].
    #[error("texel {index} is {value}, texels must lie in [0, 1]")]
    TexelOutOfRange {
        /// Index (row-major) of the first bad texel.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Checkerboard cell size is zero.
    #[error("checkerboard cell size must be at least 1 texel, got {cell}")]
    ZeroCell {
        /// Requested cell size.
        cell: usize,
    },
}

/// Invalid surface geometry.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SurfaceError {
    /// A size (width, height, radius) is not finite and positive.
    #[error("{what} must be finite and > 0, got {value}")]
    Size {
        /// Which size.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The in-plane axes are not unit length and orthogonal (tolerance 1e-9).
    #[error("rectangle axes must be orthonormal, got u = {axis_u:?}, v = {axis_v:?}")]
    Axes {
        /// Texture x axis.
        axis_u: [f64; 3],
        /// Texture y axis.
        axis_v: [f64; 3],
    },
    /// A position or rotation is not finite, or a rotation is not a unit quaternion.
    #[error("surface pose must be finite with a unit rotation")]
    Pose,
    /// Texture repeat count not finite and positive.
    #[error("texture repeats must be finite and > 0, got {repeats:?}")]
    Repeats {
        /// Requested repeats (u, v).
        repeats: [f64; 2],
    },
}

/// Rendering request that does not fit the camera or the output buffer.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum RenderError {
    /// The region of interest is empty or leaves the camera frame.
    #[error(
        "ROI x0={x0} y0={y0} {width}x{height} does not fit in a {cam_width}x{cam_height} frame (or is empty)"
    )]
    RoiOutOfFrame {
        /// ROI left column.
        x0: usize,
        /// ROI top row.
        y0: usize,
        /// ROI width.
        width: usize,
        /// ROI height.
        height: usize,
        /// Camera width.
        cam_width: usize,
        /// Camera height.
        cam_height: usize,
    },
    /// The output buffer length is not `width * height` of the ROI.
    #[error("output buffer has {len} values, the ROI needs {needed}")]
    BufferLength {
        /// Length given.
        len: usize,
        /// Length needed.
        needed: usize,
    },
}

/// Invalid dead-leaves generator parameters.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DeadLeavesParamsError {
    /// Texture size zero.
    #[error("texture size must be >= 1, got {size}")]
    Size {
        /// Requested size.
        size: usize,
    },
    /// Shape sizes not `0 < min <= max`, finite.
    #[error("leaf sizes must satisfy 0 < min ({min}) <= max ({max}), finite")]
    LeafSizes {
        /// Smallest leaf size (texels).
        min: f64,
        /// Largest leaf size (texels).
        max: f64,
    },
    /// Power-law exponent not finite or <= 1.
    #[error("size exponent must be finite and > 1, got {exponent}")]
    Exponent {
        /// Requested exponent.
        exponent: f64,
    },
    /// A fraction parameter outside [0, 1].
    #[error("{what} must be in [0, 1], got {value}")]
    Fraction {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// Aspect ratio limit not finite and >= 1.
    #[error("max aspect ratio must be finite and >= 1, got {value}")]
    Aspect {
        /// Requested value.
        value: f64,
    },
    /// Zero shape budget.
    #[error("max leaves must be >= 1, got {value}")]
    MaxLeaves {
        /// Requested value.
        value: usize,
    },
    /// Gray-level range not `0 <= lo <= hi <= 1`.
    #[error("gray levels must satisfy 0 <= lo ({lo}) <= hi ({hi}) <= 1")]
    GrayRange {
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
}

/// Errors reading or writing image files and folders.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ImageFileError {
    /// The file cannot be opened or read.
    #[error("cannot read {path}: {source}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not PNG or JPEG (by content, or by extension when the content is unknown).
    #[error("{path}: unsupported image format (PNG and JPEG only)")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// The file claims a supported format but cannot be decoded.
    #[error("cannot decode {path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// The shorter side is below the required minimum.
    #[error("{path} is {width} x {height}, the shorter side must be at least {min_side} px")]
    TooSmall {
        /// The file.
        path: PathBuf,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Required minimum of the shorter side.
        min_side: u32,
    },
    /// The folder holds no PNG/JPEG file.
    #[error("folder {path} holds no PNG or JPEG file")]
    EmptyFolder {
        /// The folder.
        path: PathBuf,
    },
    /// The path is not a folder.
    #[error("{path} is not a folder")]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// The split asks for more images than the folder holds.
    #[error("folder {path} holds {available} images, the split needs {requested}")]
    NotEnoughImages {
        /// The folder.
        path: PathBuf,
        /// Images found.
        available: usize,
        /// Images requested (train + test).
        requested: usize,
    },
    /// Invalid loader parameters (size 0, fraction outside [0, 1], ...).
    #[error("invalid image loading parameter {what} = {value}")]
    Params {
        /// Which parameter.
        what: &'static str,
        /// Its value (formatted).
        value: String,
    },
    /// Writing a PNG failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },
    /// The pixel buffer does not match the size, or the value range is empty/not finite.
    #[error("cannot write {path}: {reason}")]
    BadPixels {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}
