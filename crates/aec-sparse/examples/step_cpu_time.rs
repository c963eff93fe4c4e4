//! Thread CPU time of the full sparse-coding step at the paper's shapes (both scales: K = 600,
//! n = 256, P = 49 and P = 225, 10 atoms), for a machine shared with other work: the time the
//! thread spent on a CPU (`/proc/thread-self/schedstat`, Linux) excludes the time it waited
//! descheduled, unlike criterion's wall clock. Same data as `benches/matching_pursuit.rs`.
//!
//! `cargo run --release -p aec-sparse --example step_cpu_time [steps] [both|batch]` prints the
//! median and the minimum over blocks of 100 steps, per phase (encode only, full step) and scale;
//! with `both` only the full step of both scales (for profilers: `perf record`, `valgrind
//! --tool=callgrind`); with `batch` the encode time per patch for batches of 49 to 1096 patches
//! (does encoding several test trials' patches in one batch pay? issue #19).

use aec_sparse::{Dictionary, DictionaryLearner, Encoder, SparseCoder, SparseCoderParams};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 256;
const BLOCK: usize = 100;

/// Nanoseconds this thread has run on a CPU (first field of schedstat).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn patches(rng: &mut ChaCha8Rng, p: usize) -> Vec<f32> {
    let mut x = Vec::with_capacity(N * p);
    for _ in 0..p {
        let col: Vec<f32> = (0..N)
            .map(|_| (0..4).map(|_| rng.random_range(-1.0f32..1.0)).sum())
            .collect();
        let mean = col.iter().sum::<f32>() / N as f32;
        let norm = col
            .iter()
            .map(|v| (v - mean) * (v - mean))
            .sum::<f32>()
            .sqrt();
        x.extend(col.iter().map(|v| (v - mean) / norm));
    }
    x
}

fn coder(rng: &mut ChaCha8Rng) -> SparseCoder {
    let dict = Dictionary::white_noise(600, N, rng).expect("valid shape");
    SparseCoder::new(
        dict,
        &SparseCoderParams::default().check().expect("valid params"),
    )
    .expect("valid params")
}

/// Median and minimum per-step CPU time (microseconds) over blocks of `BLOCK` calls of `f`.
fn measure(blocks: usize, mut f: impl FnMut(usize)) -> (f64, f64) {
    for i in 0..BLOCK {
        f(i);
    }
    let mut per_step: Vec<f64> = (0..blocks)
        .map(|b| {
            let t0 = thread_cpu_ns();
            for i in 0..BLOCK {
                f(b * BLOCK + i);
            }
            (thread_cpu_ns() - t0) as f64 / BLOCK as f64 / 1e3
        })
        .collect();
    per_step.sort_by(f64::total_cmp);
    (per_step[per_step.len() / 2], per_step[0])
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    let mode = std::env::args().nth(2);
    let only_both = mode.as_deref() == Some("both");
    if mode.as_deref() == Some("batch") {
        encode_per_patch(steps);
        return;
    }
    let blocks = (steps / BLOCK).max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(1600);
    let (mut coarse, mut fine) = (coder(&mut rng), coder(&mut rng));
    let xc: Vec<Vec<f32>> = (0..8).map(|_| patches(&mut rng, 49)).collect();
    let xf: Vec<Vec<f32>> = (0..8).map(|_| patches(&mut rng, 225)).collect();
    let report = |name: &str, (med, min): (f64, f64)| {
        println!("{name:<28} median {med:8.1} us   min {min:8.1} us");
    };
    if only_both {
        report(
            "full step both scales",
            measure(blocks, |i| {
                coarse
                    .encode_and_learn(&xc[i % 8], 49)
                    .expect("valid batch");
                fine.encode_and_learn(&xf[i % 8], 225).expect("valid batch");
            }),
        );
        return;
    }
    report(
        "encode P=49",
        measure(blocks, |i| {
            coarse.encode(&xc[i % 8], 49).expect("valid batch");
        }),
    );
    report(
        "encode P=225",
        measure(blocks, |i| {
            fine.encode(&xf[i % 8], 225).expect("valid batch");
        }),
    );
    report(
        "full step P=49",
        measure(blocks, |i| {
            coarse
                .encode_and_learn(&xc[i % 8], 49)
                .expect("valid batch");
        }),
    );
    report(
        "full step P=225",
        measure(blocks, |i| {
            fine.encode_and_learn(&xf[i % 8], 225).expect("valid batch");
        }),
    );
    report(
        "full step both scales",
        measure(blocks, |i| {
            coarse
                .encode_and_learn(&xc[i % 8], 49)
                .expect("valid batch");
            fine.encode_and_learn(&xf[i % 8], 225).expect("valid batch");
        }),
    );
}

/// Encode time per patch (thread CPU, median over blocks) for batches of 1 to 4 test trials'
/// patches (274 per trial: 49 coarse + 225 fine, here all at one scale) and the paper's two.
fn encode_per_patch(steps: usize) {
    let blocks = (steps / BLOCK).max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(1600);
    let mut coder = coder(&mut rng);
    for p in [49, 225, 274, 450, 548, 900, 1096] {
        let x: Vec<Vec<f32>> = (0..8).map(|_| patches(&mut rng, p)).collect();
        let (med, min) = measure(blocks, |i| {
            coder.encode(&x[i % 8], p).expect("valid batch");
        });
        println!(
            "encode P={p:<5} median {:7.0} ns/patch   min {:7.0} ns/patch",
            med * 1e3 / p as f64,
            min * 1e3 / p as f64
        );
    }
}
