//! A study on a real SLURM: `scripts/slurm-study-test.sh` starts a local single-node SLURM
//! (`scripts/slurm-local.sh start`: Debian's slurm-wlm and munge, installed if missing; needs
//! root), runs `studies/smoke.toml` as job arrays, kills a train task after its first checkpoint,
//! re-submits, and compares the killed member's files byte for byte with an uninterrupted
//! `aec train` of its configuration and seed. The script holds the test; this runs it with the
//! binary cargo built.
//!
//! Out of the default suite: `cargo test --release --test it slurm_study -- --ignored`
//! (`SLURM_STUDY_ARGS="kill9"` passes arguments on to the script: `kill9` kills the task's aec
//! process with SIGKILL instead of `scancel`ing the task).

use std::path::Path;
use std::process::Command;

#[test]
#[ignore = "needs root and SLURM; run with cargo test --release --test it slurm_study -- --ignored"]
fn a_study_killed_on_slurm_and_resubmitted_matches_an_uninterrupted_run() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-study-test.sh");
    let extra = std::env::var("SLURM_STUDY_ARGS").unwrap_or_default();
    let status = Command::new("bash")
        .arg(script)
        .args(extra.split_whitespace())
        .env("AEC", crate::support::AEC)
        .status()
        .expect("run bash");
    assert!(
        status.success(),
        "the SLURM study test failed ({status}); its output names the check and the kept directory"
    );
}
