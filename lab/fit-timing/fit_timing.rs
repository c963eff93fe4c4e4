//! Timing and the section 3.1 numbers of 600-atom dictionaries (Gabor-initialised and white
//! noise) for 1, 4 and 8 starts, with and without the joint fits of the pairs: the table of
//! docs/analysis.md.
//!
//! `cargo run --release -p aec-analysis --example fit_timing`

use aec_analysis::{BinocularLayout, GaborFitParams, atom_tuning, fit_dictionary, summarize};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[path = "../../crates/aec-analysis/tests/it/common/atoms.rs"]
mod atoms;
use atoms::{atom_from, init_gabor, white_noise_atoms};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let layout = BinocularLayout::new(8);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let gabor: Vec<f32> = (0..600)
        .flat_map(|_| atom_from([0; 4].map(|_| init_gabor(&mut rng))))
        .collect();
    let noise = white_noise_atoms(600, 2);
    println!(
        "dictionary | starts | joint | threads | seconds | residual | rho | |d_t| <= 1 px | both"
    );
    for (name, data) in [("gabor init", &gabor), ("white noise", &noise)] {
        for (starts, joint) in [(1, false), (4, false), (8, false), (4, true)] {
            let opts = GaborFitParams {
                starts,
                joint,
                ..Default::default()
            }
            .check()?;
            let t0 = std::time::Instant::now();
            let fits = fit_dictionary(data, &layout, &opts)?;
            let seconds = t0.elapsed().as_secs_f64();
            let tunings: Vec<_> = fits.iter().map(atom_tuning).collect();
            let s = summarize(&tunings)?;
            println!(
                "{name} | {starts} | {joint} | {} | {seconds:.2} | {:.5} +- {:.5} | {:.3} | {:.3} | {:.3}",
                rayon::current_num_threads(),
                s.residual_mean,
                s.residual_sd,
                s.velocity_correlation.unwrap_or(f64::NAN),
                s.share_disparity_t_within_1px,
                s.share_disparity_both_within_1px
            );
        }
    }
    Ok(())
}
