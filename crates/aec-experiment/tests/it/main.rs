//! aec-experiment's integration tests, one module per topic, in one test binary (issue 29.6:
//! one link instead of ten). `input_mutation` (its own allocator) and `thread_count` (the
//! process's thread pool) stay binaries of their own. One topic: `cargo test -p aec-experiment
//! --test it study::`.

mod config;
mod continuation;
mod custom_environment;
mod gaze_reset_credit;
mod metrics;
mod run_export;
mod run_integrity;
mod study;
mod training_resume;
mod vergence_mask;
