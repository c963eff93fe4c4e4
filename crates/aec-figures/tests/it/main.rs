//! aec-figures's integration tests, one module per topic, in one test binary (issue 29.6: fewer
//! links in CI). One topic: `cargo test -p aec-figures --test it <topic>::`.

mod figures;
mod plot;
mod replay;
mod reward_landscape;
mod study_report;
