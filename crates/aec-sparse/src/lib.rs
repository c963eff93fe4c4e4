//! Sparse coding for any patch data (Lelais et al. 2019, section 2.4).
//!
//! This crate will hold the `Dictionary` (Gabor or white-noise initialisation), batched matching
//! pursuit with the Gram-matrix update, the reconstruction error (eq. 2) and dictionary learning
//! (eq. 7). It depends on no other `aec-*` crate.
#![warn(missing_docs)]
