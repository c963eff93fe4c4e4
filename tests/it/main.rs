//! The root crate's integration tests, one module per topic, in one test binary: one link of
//! the whole workspace instead of eight (issue 29.6, CI time). Run one topic with
//! `cargo test --test it cli_study::`, an ignored learning test with
//! `cargo test --release --test it tracking_learning -- --ignored`.

mod agent_learning;
mod cli_config;
mod cli_reliability;
mod cli_study;
mod kill_campaign;
mod kill_resume;
mod slurm_study;
mod support;
