//! Vergence only: the vergence actor alone learns to fixate a static stimulus.
//!
//! Trains the agent of `configs/vergence_only.toml` (pan and tilt still, the stimulus static at a
//! random distance per interval) with the same [`Trainer`] as `aec train`, and prints the median
//! and IQR of the absolute vergence error on the preset's test set before and after training, the
//! training trace, and the learned policy as a table (vergence error -> greedy action, and the
//! mean reward of the probed state: what the policy had to climb). The run directory is kept
//! under `runs/` for `aec test` and the figures.
//!
//! ```sh
//! cargo run --release --example vergence_only                  # the preset's length
//! cargo run --release --example vergence_only -- 40000          # iterations
//! cargo run --release --example vergence_only -- 40000 my.toml  # another configuration
//! cargo run --release --example vergence_only -- 40000 my.toml 2  # another seed (default 1)
//! ```
//!
//! The last line is the summary: the test median, the share of probes whose greedy action is the
//! ideal one (the action nearest the error; both on a tie) and the share whose action improves
//! on keeping still (`|error - action| < |error|`), so that a regression of the policy shows even
//! when the median does not. The preset differs from the full model in three settings
//! (docs/agent.md, "The vergence-only preset"): the vergence mask as in the full model, the
//! lab's actor decay 0.01 and intervals of 10 iterations. Seen on 2026-12-21 (30 000
//! iterations, seeds 1 / 2 / 3, `-- 30000 configs/vergence_only.toml SEED`): test median 0.265 /
//! 0.097 / 0.203 deg, ideal 70 / 53 / 75 %, improving 76 / 97 / 81 %; the sign is right at every
//! probed error on every seed (undershooting: +1 or +2 at +3 deg, -2 or -4 at -6), and on seeds
//! 1 and 3 a half-degree limit cycle around zero error (-0.5 at 0) is what keeps the median
//! above 0.2 deg (seeds 4 and 5: 0.100 / 0.097 deg, 57 / 56 %, no cycle). The cycle comes from
//! eq. 8's delayed credit, the staircase from a reward that is nearly flat beyond 1.5 deg (see
//! `reward_landscape.png` of `aec figures` and docs/agent.md). The paper's rule without the
//! mask (`lab/vergence-only/no-mask.toml`, the preset until 2026-12-21): 0.144 / 1.162 /
//! 0.143 deg, ideal 62 / 8 / 60 %, improving 89 / 8 / 88 %; seed 2 keeps still everywhere,
//! seeds 1 and 3 take the wrong sign at -2 deg, and seed 1 at +3 deg uses the gaze reset at the
//! lower limit as a lottery (-4).

use aec::experiment::config::Joint;
use aec::experiment::textures::TextureSet;
use aec::experiment::training::{Progress, Trainer};
use aec::experiment::{Agent, ExperimentConfig, ValidConfig};
use aec::figures::probe::{ProbeParams, ProbeWorld, probe_policy, reward_landscape};
use indicatif::{ProgressBar, ProgressStyle};

fn main() -> anyhow::Result<()> {
    // On a rayon worker, as the aec binary runs: the eyes and scales in parallel.
    rayon::ThreadPoolBuilder::new().build()?.install(run)
}

fn run() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let iterations = args
        .next()
        .map(|arg| {
            arg.parse::<u64>()
                .map_err(|_| anyhow::anyhow!("iterations must be a whole number, got {arg:?}"))
        })
        .transpose()?;
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/vergence_only.toml");
    let path = args.next().unwrap_or_else(|| preset.to_owned());
    let mut config = ExperimentConfig::read(std::path::Path::new(&path))?;
    if let Some(iterations) = iterations {
        config.training.iterations = iterations;
    }
    let seed = args
        .next()
        .map(|arg| {
            arg.parse::<u64>()
                .map_err(|_| anyhow::anyhow!("the seed must be a whole number, got {arg:?}"))
        })
        .transpose()?
        .unwrap_or(1);
    config.training.test_points = 1;
    let config = config.check()?;
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)?
        .as_secs();
    let root = std::path::PathBuf::from(format!(
        "runs/vergence_only-seed{seed}-{stamp}-{}",
        std::process::id()
    ));

    let mut trainer = Trainer::start(&root, config.clone(), seed)?;
    let bar = ProgressBar::new(config.config().training.iterations);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} it ({per_sec}, eta {eta}) {msg}",
        )?
        .progress_chars("=> "),
    );
    trainer.run(None, &mut |progress| match progress {
        Progress::Training { iteration, .. } => bar.set_position(iteration),
        Progress::TestStarted { trials, .. } => {
            bar.set_message(format!("testing ({trials} trials)"))
        }
        Progress::TestDone(_) => bar.set_message(""),
        Progress::Checkpoint { .. } => {}
    })?;
    bar.finish_and_clear();

    println!(
        "training trace (means over {} iterations):",
        config.config().training.metrics_window
    );
    println!(
        "{:>10}  {:>18}  {:>11}",
        "iteration", "|vergence error| deg", "gaze resets"
    );
    let metrics = std::fs::read_to_string(trainer.run_dir().root().join("metrics.csv"))?;
    let mut lines = metrics.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| header.iter().position(|&c| c == name);
    let (Some(vergence), Some(resets)) = (column("vergence_error"), column("gaze_resets")) else {
        anyhow::bail!("metrics.csv lacks the vergence_error or gaze_resets column");
    };
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let every = rows.len().div_ceil(12).max(1);
    for row in rows.iter().skip(every - 1).step_by(every) {
        println!("{:>10}  {:>18}  {:>11}", row[0], row[vergence], row[resets]);
    }

    let tests = trainer.test_summaries();
    let (Some(before), Some(after)) = (tests.first(), tests.last()) else {
        anyhow::bail!("the run has no test results");
    };
    println!("\n|vergence error| on the test set:");
    for (label, s) in [("before training", before), ("after training", after)] {
        println!(
            "{label:>16} (iteration {:>6}): median {:.3} deg (IQR {:.3}-{:.3})",
            s.iteration, s.vergence.median, s.vergence.q1, s.vergence.q3
        );
    }

    let (ideal, improving) = print_policy(&config, trainer.agent(), trainer.textures())?;
    println!(
        "\nsummary: test median {:.3} deg; greedy action ideal in {:.0}% of the probes, \
         improving on keeping still in {:.0}% (the paper's Figure 6 is a diagonal)",
        after.vergence.median,
        100.0 * ideal,
        100.0 * improving
    );
    println!("run directory: {}", trainer.run_dir().root().display());
    Ok(())
}

/// The greedy vergence action for static stimuli seen with several vergence errors, over the
/// test textures (the probe of Figure 6, `aec figures` draws it as a heat map), with the mean
/// reward of those states (the reward landscape, which `aec figures` draws too).
/// Prints the greedy policy table; returns the shares of probes whose greedy action is the ideal
/// one and whose action improves on keeping still.
fn print_policy(
    config: &ValidConfig,
    trained: &Agent,
    textures: &TextureSet,
) -> anyhow::Result<(f64, f64)> {
    let world = ProbeWorld {
        config,
        textures: &textures.test,
        background: &textures.background,
    };
    let params = ProbeParams {
        vergence_errors: vec![-6.0, -4.0, -3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0],
        ..ProbeParams::default()
    };
    let probes = probe_policy(world, trained.model(), &params)?;
    let Some(probe) = probes.iter().find(|p| p.joint == Joint::Vergence) else {
        anyhow::bail!("the agent has no vergence actor");
    };
    let landscape = reward_landscape(world, trained.model(), &params.vergence_errors, None)?;
    println!(
        "\nlearned policy (greedy vergence action over {} test textures; ideal = the error) and \
         the mean reward of the probed states (docs/analysis.md, \"The reward landscape\"):",
        textures.test.len()
    );
    println!(
        "{:>24}  {:>16}  {:>6}  {:>8}",
        "error xi* - xi (deg)", "commonest action", "share", "reward"
    );
    for (e, error) in probe.errors.iter().enumerate() {
        if probe.probes[e] == 0 {
            continue;
        }
        let best = (0..probe.actions.len())
            .max_by(|&a, &b| probe.probability(a, e).total_cmp(&probe.probability(b, e)))
            .unwrap_or(0);
        println!(
            "{error:>24.2}  {:>16.2}  {:>5.0}%  {:>8.3}",
            probe.actions[best],
            100.0 * probe.probability(best, e),
            landscape.reward[e]
        );
    }
    Ok((probe.ideal_share(), probe.improving_share()))
}
