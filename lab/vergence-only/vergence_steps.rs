//! Vergence steps: what a vergence step costs in reward, and where the greedy vergence goes.
//!
//! For a trained run, with a static stimulus at 1 m on every test texture, prints
//! - the step costs: for a start error `xi* - xi` and a vergence change `a`, minus the mean reward
//!   of the frame pair that straddles the step (t-1 before it, t after it) and, in brackets, of
//!   the settled pair after it (both frames after the step). Eq. 8 credits a decision with the
//!   settled pair only; an n-step return would also charge it the straddling one;
//! - the greedy vergence trajectories: the error after each of 10 iterations from several start
//!   errors, one line per texture (a period-2 cycle shows as `0.5 0.0 0.5 0.0 ...`).
//!
//! docs/agent.md ("Why the limit cycle") used it on the vergence-only preset and the full model.
//!
//! ```sh
//! cargo run --release --example vergence_steps -- runs/vergence_only-seed1-...
//! ```

use std::path::Path;

use aec::experiment::Agent;
use aec::experiment::config::Joint;
use aec::experiment::environment::Environment;
use aec::experiment::run_data::TrainedRun;
use aec::experiment::textures::TextureSet;
use aec::figures::probe::{ProbeWorld, TrajectoryParams, fixate_centred_stimulus, trajectories};
use aec::icub::fixation_vergence_deg;

const DISTANCE: f64 = 1.0;
const STARTS: [f64; 5] = [-6.0, -3.0, -1.0, 0.0, 2.0];
const STEPS: [f64; 10] = [-8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0];
const TRAJECTORY_STARTS: [f64; 7] = [0.0, 2.0, -2.0, 0.5, -0.5, 3.0, -4.0];

fn main() -> anyhow::Result<()> {
    let run_dir = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: vergence_steps RUN"))?;
    let run = TrainedRun::open(Path::new(&run_dir))?;
    let config = &run.config;
    if !config.config().agent.joints.contains(&Joint::Vergence) {
        anyhow::bail!("the run has no vergence actor");
    }
    let textures = TextureSet::load(config)?;
    let world = ProbeWorld {
        config,
        textures: &textures.test,
        background: &textures.background,
    };
    let mut agent = Agent::with_model(config, run.state.model.clone())?;
    let view = agent.view();
    let fixated = fixation_vergence_deg(config.config().world.rig.baseline, DISTANCE);
    let (mut left, mut right) = (vec![0.0; view * view], vec![0.0; view * view]);

    println!(
        "step costs at {DISTANCE} m over {} test textures: -reward of the straddling pair [settled pair]",
        textures.test.len()
    );
    println!("start error \\ step {STEPS:?}");
    for &start in &STARTS {
        let mut line = format!("{start:>18.1}:");
        for &step in &STEPS {
            let (mut straddling, mut settled, mut count) = (0.0, 0.0, 0usize);
            for (t, texture) in textures.test.iter().enumerate() {
                let mut env = world.environment(texture, view, &format!("vergence-steps/{t}"))?;
                fixate_centred_stimulus(&mut env, t, texture, DISTANCE)?;
                let mut rig = env.world().rig().state();
                rig.vergence = fixated - start;
                if env.world_mut().set_rig_state(rig).is_err() {
                    continue;
                }
                agent.begin_episode();
                env.observe(&mut left, &mut right)?;
                agent.perceive(&left, &right)?;
                agent.end_iteration();
                rig.vergence += step;
                if env.world_mut().set_rig_state(rig).is_err() {
                    continue;
                }
                env.observe(&mut left, &mut right)?;
                straddling -= agent.perceive(&left, &right)?.reward;
                agent.end_iteration();
                env.observe(&mut left, &mut right)?;
                settled -= agent.perceive(&left, &right)?.reward;
                count += 1;
            }
            if count == 0 {
                line += "        -      ";
            } else {
                let n = count as f64;
                line += &format!(" {:.3}[{:.3}]", straddling / n, settled / n);
            }
        }
        println!("{line}");
    }

    println!(
        "\ngreedy vergence error xi* - xi after each iteration, from the start errors {TRAJECTORY_STARTS:?} (10 iterations each)"
    );
    for t in 0..textures.test.len() {
        let params = TrajectoryParams {
            vergence_errors: TRAJECTORY_STARTS.to_vec(),
            texture: t,
            distance: Some(DISTANCE),
            ..TrajectoryParams::default()
        };
        let paths = trajectories(world, &run.state.model, &params)?;
        let Some(vergence) = paths.iter().find(|p| p.joint == Joint::Vergence) else {
            continue;
        };
        let errors: Vec<String> = vergence
            .target
            .iter()
            .zip(&vergence.eyes)
            .map(|(target, eyes)| format!("{:.1}", target - eyes))
            .collect();
        let segments: Vec<String> = errors.chunks(params.segment).map(|c| c.join(" ")).collect();
        println!("texture {t}: {}", segments.join(" | "));
    }
    Ok(())
}
