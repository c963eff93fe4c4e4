//! The margin table of docs/preprocessing.md: how far whitening the coarse window plus a margin
//! is from whitening the whole 320 x 240 frame, worst over 10 dead-leaves images.
//!
//! `cargo run --release -p aec-whiten --example whitening_margins`

#[path = "../../crates/aec-whiten/tests/common/roi.rs"]
mod roi;
use roi::roi_vs_full_frame;

fn main() {
    println!(
        "margin | ROI | window rel. RMS | worst coarse | worst fine | mean coarse | mean fine"
    );
    for margin in [4, 8, 16, 24, 32, 48] {
        let mut w = [0.0f64; 5];
        for seed in 0..10 {
            let e = roi_vs_full_frame(margin, seed);
            let v = [
                e.window_rms,
                e.worst_patch[0],
                e.worst_patch[1],
                e.mean_patch[0],
                e.mean_patch[1],
            ];
            for (a, b) in w.iter_mut().zip(v) {
                *a = a.max(b);
            }
        }
        println!(
            "{margin} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4}",
            128 + 2 * margin,
            w[0],
            w[1],
            w[2],
            w[3],
            w[4]
        );
    }
}
