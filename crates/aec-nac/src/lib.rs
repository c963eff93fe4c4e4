//! Natural actor-critic with advantage parameters (Bhatnagar et al. 2009; Lelais et al. 2019,
//! section 2.5) for any linear feature vector.
//!
//! This crate will hold the critic with average reward and delayed TD error (eqs. 8-10), the
//! softmax actors (eq. 11) and their natural-gradient update (eqs. 12-14). It depends on no other
//! `aec-*` crate.
#![warn(missing_docs)]
