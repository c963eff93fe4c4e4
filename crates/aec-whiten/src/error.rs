//! Error types of the crate: one for invalid parameters, one for everything that can go wrong
//! when the (valid) objects are used.

/// An invalid [`WhiteningParams`](crate::WhiteningParams) value or image size.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WhiteningParamsError {
    /// The cutoff frequency `f0` is not finite or not positive.
    #[error("whitening cutoff must be finite and > 0 cycles/pixel, got {0}")]
    Cutoff(f32),
    /// The cutoff frequency `f0` lies above the Nyquist frequency of 0.5 cycles/pixel.
    #[error("whitening cutoff must be <= 0.5 cycles/pixel (Nyquist), got {0}")]
    CutoffAboveNyquist(f32),
    /// The steepness `n` is not finite or not positive.
    #[error("whitening steepness must be finite and > 0, got {0}")]
    Steepness(f32),
    /// The image to be planned for has a zero side.
    #[error("whitening image size must be at least 1 x 1, got {width} x {height}")]
    EmptyImage {
        /// Requested width in pixels.
        width: usize,
        /// Requested height in pixels.
        height: usize,
    },
}

/// An invalid [`ScaleParams`](crate::ScaleParams) value for the image it is checked against.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ScaleParamsError {
    /// The window side is zero.
    #[error("scale window must be at least 1 px, got 0")]
    ZeroWindow,
    /// The patch side is zero.
    #[error("scale patch must be at least 1 px, got 0")]
    ZeroPatch,
    /// The stride is zero.
    #[error("scale stride must be at least 1 px, got 0")]
    ZeroStride,
    /// The window is larger than the image it is cut from.
    #[error("scale window {window} x {window} does not fit the {width} x {height} image")]
    WindowDoesNotFit {
        /// Window side in pixels.
        window: usize,
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
    },
    /// The window cannot be centred exactly on the image centre (`W/2, H/2`): the image side
    /// minus the window side is odd.
    #[error(
        "scale window {window} cannot be centred in the {width} x {height} image: \
         width - window and height - window must be even"
    )]
    WindowNotCentred {
        /// Window side in pixels.
        window: usize,
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
    },
    /// Too many reductions (more than 16 halvings).
    #[error("scale reductions must be <= 16, got {0}")]
    TooManyReductions(u32),
    /// The window side is not divisible by `2^reductions`, so the reductions do not halve it
    /// exactly.
    #[error("scale window {window} is not divisible by 2^{reductions}")]
    WindowNotDivisible {
        /// Window side in pixels.
        window: usize,
        /// Number of pyramid reductions.
        reductions: u32,
    },
    /// The patch is larger than the (reduced) window.
    #[error("scale patch {patch} is larger than the reduced window {reduced_window}")]
    PatchLargerThanWindow {
        /// Patch side in pixels.
        patch: usize,
        /// Side of the window after the reductions.
        reduced_window: usize,
    },
    /// The patch grid does not tile the reduced window exactly (it would not stay centred).
    #[error(
        "scale stride {stride} does not tile the reduced window {reduced_window} with patch \
         {patch}: (reduced_window - patch) must be a multiple of the stride"
    )]
    StrideDoesNotTile {
        /// Stride in pixels.
        stride: usize,
        /// Patch side in pixels.
        patch: usize,
        /// Side of the window after the reductions.
        reduced_window: usize,
    },
}

/// Errors of the preprocessing operations.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Invalid whitening parameters.
    #[error(transparent)]
    WhiteningParams(#[from] WhiteningParamsError),
    /// Invalid scale parameters.
    #[error(transparent)]
    ScaleParams(#[from] ScaleParamsError),
    /// A buffer has the wrong number of elements.
    #[error("{what} has {actual} elements, expected {expected}")]
    BufferLength {
        /// Which buffer.
        what: &'static str,
        /// Required number of elements.
        expected: usize,
        /// Number of elements given.
        actual: usize,
    },
    /// A patch set has a different shape (patch count or patch size) than required.
    #[error(
        "{what} holds {actual_count} patches of {actual_len} values, expected {expected_count} \
         of {expected_len}"
    )]
    PatchShape {
        /// Which patch set.
        what: &'static str,
        /// Required number of patches.
        expected_count: usize,
        /// Required values per patch.
        expected_len: usize,
        /// Number of patches given.
        actual_count: usize,
        /// Values per patch given.
        actual_len: usize,
    },
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Returns a [`Error::BufferLength`] unless `actual == expected`.
pub(crate) fn check_len(what: &'static str, expected: usize, actual: usize) -> Result<()> {
    if actual == expected {
        Ok(())
    } else {
        Err(Error::BufferLength {
            what,
            expected,
            actual,
        })
    }
}
