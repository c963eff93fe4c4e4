//! aec-render's integration tests, one module per topic, in one test binary (issue 29.6: fewer
//! links in CI). One topic: `cargo test -p aec-render --test it <topic>::`.

mod io;
mod render;
mod statistics;
