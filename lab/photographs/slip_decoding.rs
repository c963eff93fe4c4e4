//! Slip decoding: does the state tell which way the image slips, and does the policy use it?
//!
//! For a trained run, renders controlled slips along one joint (the stimulus moving at a chosen
//! speed, the eyes fixating it and still; every test texture at 3 distances and 5 gaze offsets,
//! slips from -8 to +8 deg/s in steps of 0.5) and prints, per slip:
//! - the reward relative to zero slip (paired by texture, distance and offset): how sharply the
//!   reward (eq. 2) singles out zero slip;
//! - the sign accuracy of a ridge regression from the state (the features the learner sees) to
//!   the slip, fitted on the even test textures and scored on the odd ones: whether the state
//!   carries the slip's direction;
//! - the actor's mean policy entropy and its commonest greedy action: whether the policy uses it;
//!
//! then, per test texture, how much the reward drops for slips of 0.5 to 4 deg/s against zero
//! slip: on an image where it hardly drops, the reward cannot teach the actor to cancel the
//! slip. A third argument, a configuration file, replaces the run's `[textures]` with its own
//! (e.g. the Kodak photographs of `lab/photographs/kodak-all.toml`).
//!
//! docs/journal/agent.md ("the frozen actor") used it to find that a saturated pan actor, not the state, limited
//! tracking (the reason for `learner.actor_decay`).
//!
//! ```sh
//! cargo run --release --example slip_decoding -- runs/paper          # pan
//! cargo run --release --example slip_decoding -- runs/paper tilt
//! cargo run --release --example slip_decoding -- runs/paper pan lab/photographs/kodak-all.toml
//! ```

use std::path::Path;

use aec::experiment::config::Joint;
use aec::experiment::run_data::TrainedRun;
use aec::experiment::textures::TextureSet;
use aec::experiment::{Agent, AgentPolicy, ExperimentConfig};
use aec::figures::probe::{ProbeWorld, fixate_centred_stimulus, perceive_two_frames};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

const DISTANCES: [f64; 3] = [1.25, 1.75, 2.25];
const OFFSETS_DEG: [f64; 5] = [-4.0, -2.0, 0.0, 2.0, 4.0];
const RIDGE: f64 = 100.0;

/// One probe: where it was taken and what the agent saw and did.
struct Probe {
    texture: usize,
    condition: usize,
    slip: f64,
    reward: f64,
    state: Vec<f64>,
    entropy: f64,
    action: f64,
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let run_dir = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: slip_decoding RUN [pan|tilt] [TEXTURES_CONFIG]"))?;
    let joint = match args.next().as_deref() {
        None | Some("pan") => Joint::Pan,
        Some("tilt") => Joint::Tilt,
        Some(other) => anyhow::bail!("the joint must be pan or tilt, got {other:?}"),
    };
    let run = TrainedRun::open(Path::new(&run_dir))?;
    let mut config = run.config.config().clone();
    if let Some(path) = args.next() {
        config.textures = ExperimentConfig::read(Path::new(&path))?.textures;
    }
    let config = &config.check()?;
    let actor = config
        .config()
        .agent
        .joints
        .iter()
        .position(|&j| j == joint)
        .ok_or_else(|| anyhow::anyhow!("the run has no {} actor", joint.name()))?;
    let AgentPolicy::Nac(nac) = &run.state.model.policy else {
        anyhow::bail!("the run has no learner (random control)");
    };
    let rows = nac.actor_rows(actor)?;
    let actions = config.config().actions.of(joint);
    let textures = TextureSet::load(config)?;
    let slips: Vec<f64> = (-16..=16).map(|i| f64::from(i) * 0.5).collect();

    let world = ProbeWorld {
        config,
        textures: &textures.test,
        background: &textures.background,
    };
    let mut agent = Agent::with_model(config, run.state.model.clone())?;
    let view = agent.view();
    let mut probabilities = vec![0.0f32; nac.actions_per_actor().iter().sum()];
    let mut probes = Vec::new();
    for t in 0..textures.test.len() {
        let texture = world.texture(t)?;
        let mut env = world.environment(texture, view, &format!("slip-decoding/{t}"))?;
        for (d, &distance) in DISTANCES.iter().enumerate() {
            for (o, &offset) in OFFSETS_DEG.iter().enumerate() {
                for &slip in &slips {
                    let mut stimulus = fixate_centred_stimulus(&mut env, t, texture, distance)?;
                    let mut rig = env.world().rig().state();
                    if joint == Joint::Pan {
                        rig.pan += offset;
                        stimulus.azimuth_velocity = slip;
                    } else {
                        rig.tilt += offset;
                        stimulus.elevation_velocity = slip;
                    }
                    env.world_mut().set_rig_state(rig)?;
                    env.world_mut().set_stimulus_state(stimulus)?;
                    perceive_two_frames(&mut agent, &mut env, view)?;
                    let reward = agent.perception().reward;
                    let model = agent.model();
                    let state: Vec<f32> = if model.feature_mean.is_empty() {
                        agent.features().to_vec()
                    } else {
                        agent
                            .features()
                            .iter()
                            .zip(&model.feature_mean)
                            .map(|(s, m)| s - m)
                            .collect()
                    };
                    nac.probabilities(&state, &mut probabilities)?;
                    let pi = &probabilities[rows.clone()];
                    let greedy = (0..pi.len())
                        .max_by(|&a, &b| pi[a].total_cmp(&pi[b]))
                        .unwrap_or(0);
                    probes.push(Probe {
                        texture: t,
                        condition: d * OFFSETS_DEG.len() + o,
                        slip,
                        reward,
                        state: state.iter().map(|&s| f64::from(s)).collect(),
                        entropy: pi
                            .iter()
                            .filter(|&&p| p > 0.0)
                            .map(|&p| -f64::from(p) * f64::from(p).ln())
                            .sum(),
                        action: actions[greedy],
                    });
                }
            }
        }
    }
    let predicted = cross_validated_slip(&probes)?;

    println!(
        "{} slips of run {} (iteration {}), {} probes: {} test textures x {} distances x {} offsets",
        joint.name(),
        run.name,
        run.state.iteration,
        probes.len(),
        textures.test.len(),
        DISTANCES.len(),
        OFFSETS_DEG.len()
    );
    println!(
        "{:>10} {:>14} {:>12} {:>10} {:>10} {:>14}",
        "slip deg/s", "reward - r(0)", "r < r(0)", "sign acc", "entropy", "greedy action"
    );
    for &slip in &slips {
        let at: Vec<usize> = (0..probes.len())
            .filter(|&i| probes[i].slip == slip)
            .collect();
        let differences: Vec<f64> = at
            .iter()
            .map(|&i| {
                let zero = probes
                    .iter()
                    .find(|p| {
                        p.slip == 0.0
                            && p.texture == probes[i].texture
                            && p.condition == probes[i].condition
                    })
                    .map_or(f64::NAN, |p| p.reward);
                probes[i].reward - zero
            })
            .collect();
        let n = at.len() as f64;
        let mean_difference = differences.iter().sum::<f64>() / n;
        let lower = differences.iter().filter(|&&d| d < 0.0).count() as f64 / n;
        let scored: Vec<usize> = at
            .iter()
            .copied()
            .filter(|&i| probes[i].texture % 2 == 1)
            .collect();
        let sign = if slip == 0.0 {
            "-".to_owned()
        } else {
            let right = scored
                .iter()
                .filter(|&&i| predicted[i].signum() == slip.signum())
                .count();
            format!("{:.0} %", 100.0 * right as f64 / scored.len() as f64)
        };
        let entropy = at.iter().map(|&i| probes[i].entropy).sum::<f64>() / n;
        println!(
            "{slip:>10.1} {mean_difference:>14.4} {:>10.0} % {sign:>10} {entropy:>10.2} {:>14}",
            100.0 * lower,
            commonest(at.iter().map(|&i| probes[i].action))
        );
    }
    println!(
        "reward - r(0): mean over the paired probes; sign acc: ridge regression (lambda = {RIDGE}) \
         from the state to the slip, fitted on the even textures, scored on the odd ones; \
         entropy: the actor's softmax (nats)."
    );

    println!(
        "\nper test texture: r(0) - reward for 0.5 <= |slip| <= 4 deg/s (mean over the probes)"
    );
    println!(
        "{:>7} {:>24} {:>10} {:>10}",
        "texture", "name", "r(0)", "drop"
    );
    for (t, name) in textures.test_names.iter().enumerate() {
        let zero: Vec<&Probe> = probes
            .iter()
            .filter(|p| p.texture == t && p.slip == 0.0)
            .collect();
        let drops: Vec<f64> = probes
            .iter()
            .filter(|p| p.texture == t && (0.5..=4.0).contains(&p.slip.abs()))
            .filter_map(|p| {
                let z = zero.iter().find(|z| z.condition == p.condition)?;
                Some(z.reward - p.reward)
            })
            .collect();
        let r0 = zero.iter().map(|p| p.reward).sum::<f64>() / zero.len() as f64;
        let drop = drops.iter().sum::<f64>() / drops.len() as f64;
        println!("{t:>7} {name:>24} {r0:>10.4} {drop:>10.4}");
    }
    Ok(())
}

/// Slip predicted for every probe by a ridge regression on standardised states, fitted on the
/// probes of the even textures (the predictions of those are in-sample; only the odd ones are
/// scored).
fn cross_validated_slip(probes: &[Probe]) -> anyhow::Result<Vec<f64>> {
    let n_features = probes[0].state.len();
    let train: Vec<&Probe> = probes.iter().filter(|p| p.texture % 2 == 0).collect();
    let m = train.len() as f64;
    let mean: Vec<f64> = (0..n_features)
        .map(|j| train.iter().map(|p| p.state[j]).sum::<f64>() / m)
        .collect();
    let scale: Vec<f64> = (0..n_features)
        .map(|j| {
            let var = train
                .iter()
                .map(|p| (p.state[j] - mean[j]).powi(2))
                .sum::<f64>()
                / m;
            var.sqrt().max(1e-12)
        })
        .collect();
    let z = |p: &Probe, j: usize| (p.state[j] - mean[j]) / scale[j];
    let slip_mean = train.iter().map(|p| p.slip).sum::<f64>() / m;
    let x = Mat::<f64>::from_fn(train.len(), n_features, |i, j| z(train[i], j));
    let mut gram = x.transpose() * &x;
    for j in 0..n_features {
        gram[(j, j)] += RIDGE;
    }
    let y = Mat::<f64>::from_fn(train.len(), 1, |i, _| train[i].slip - slip_mean);
    let rhs = x.transpose() * &y;
    let weights = gram
        .llt(Side::Lower)
        .map_err(|e| anyhow::anyhow!("ridge regression: {e:?}"))?
        .solve(&rhs);
    Ok(probes
        .iter()
        .map(|p| {
            slip_mean
                + (0..n_features)
                    .map(|j| z(p, j) * weights[(j, 0)])
                    .sum::<f64>()
        })
        .collect())
}

/// The most frequent value (the first of equals).
fn commonest(values: impl Iterator<Item = f64>) -> f64 {
    let mut counts: Vec<(f64, usize)> = Vec::new();
    for v in values {
        match counts.iter_mut().find(|(x, _)| *x == v) {
            Some((_, c)) => *c += 1,
            None => counts.push((v, 1)),
        }
    }
    counts
        .iter()
        .fold(
            (f64::NAN, 0),
            |best, &(v, c)| if c > best.1 { (v, c) } else { best },
        )
        .0
}
