//! Image preprocessing of Active Efficient Coding (Lelais et al. 2019, section 2.3).
#![warn(missing_docs)]

mod error;
mod layout;
mod pyramid;
mod scale;
mod whitening;

pub use error::{Error, Result, ScaleParamsError, WhiteningParamsError};
pub use layout::{BinocularLayout, SubField};
pub use pyramid::{reduce, reduce_into, reduced_len};
pub use scale::{MonocularPatches, Scale, ScaleParams, normalise_patch};
pub use whitening::{RECOMMENDED_MARGIN, WhiteningFilter, WhiteningParams};
