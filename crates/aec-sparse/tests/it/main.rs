//! aec-sparse's integration tests, one module per topic, in one test binary (issue 29.6: fewer
//! links in CI; `allocation.rs` stays apart for its counting allocator). One topic:
//! `cargo test --workspace --test it pursuit::`.

mod common;
mod learning;
mod pursuit;
