//! aec-nac's integration tests, one module per topic, in one test binary (issue 29.6: fewer
//! links in CI). One topic: `cargo test -p aec-nac --test it <topic>::`.

mod checkpoint;
mod common;
mod errors;
mod learning;
mod policies;
mod restriction;
mod update_rule;
