//! Anti-aliased ray casting of textured surfaces for the AEC world.
//!
//! This crate will hold the renderer that replaces the paper's Gazebo simulation: grayscale
//! textures with mip-map pyramids (procedural dead-leaves generators as the embedded default,
//! PNG/JPEG files), pinhole cameras, textured rectangles, spheres and backgrounds, and the
//! rendering of whole frames or of regions of interest. It depends on no other `aec-*` crate.
#![warn(missing_docs)]
