//! Image preprocessing of Active Efficient Coding (Lelais et al. 2019, section 2.3).
//!
//! This crate will hold the whitening/low-pass filter `R(f) = f exp(-(f/f0)^n)`, the Gaussian
//! pyramid, the coarse and fine windows, and the normalised binocular spatio-temporal patches
//! `[left_t, right_t, left_t-1, right_t-1]`. It depends on no other `aec-*` crate.
#![warn(missing_docs)]
