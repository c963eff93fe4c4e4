//! The simulated binocular world of Active Efficient Coding (Lelais et al. 2019, sections 2.2
//! and 2.6).
//!
//! This crate will hold the iCub eye rig (common tilt, pan and vergence, joint limits and gaze
//! reset), the moving textured stimulus, the background, the interval set-up of the training
//! protocol and the ground-truth errors (eq. 15). It renders with `aec-render`.
#![warn(missing_docs)]
