//! aec-analysis's integration tests, one module per topic, in one test binary (issue 29.6:
//! fewer links in CI). One topic: `cargo test --workspace --test it gabor::`.

mod gabor;
mod props;
mod rearing;
mod stats;
