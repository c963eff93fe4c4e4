//! `SparseCoder::encode` and `learn` allocate nothing after a warm-up (a counting global
//! allocator).

#[path = "it/common/mod.rs"]
mod common;

use aec_testkit::{CountingAllocator, allocations};

use aec_sparse::{DictionaryLearner, Encoder, SparseCoder, SparseCoderParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// AEC's shape (256 x 600, 10 atoms per patch) on the kernels this CPU detects, with batches of
/// several sizes (the largest first, as the warm-up), the incremental Gram update and the exact
/// refresh (every 4 steps), and the state features.
#[test]
fn encode_and_learn_allocate_nothing_after_warm_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (n, k) = (256, 600);
    let dictionary = common::random_dictionary(&mut rng, n, k);
    let params = SparseCoderParams::new().gram_refresh_interval(4);
    let mut coder = SparseCoder::new(dictionary, &params.check().unwrap()).unwrap();
    let batches: Vec<(usize, Vec<f32>)> = [225, 49, 1, 13, 49, 225, 2, 49, 100, 49]
        .into_iter()
        .map(|p| (p, common::random_patches(&mut rng, n, p)))
        .collect();
    let mut features = vec![0.0f32; k];

    // Warm-up: one encode at the largest batch size, as the docs promise (no learn: before the
    // by-atom code was sized by the encode, the first learn allocated it).
    let (p, x) = &batches[0];
    coder.encode(x, *p).unwrap();
    let before = allocations();
    let (mut refreshed, mut incremental) = (0, 0);
    for (p, x) in &batches {
        let info = coder.encode(x, *p).unwrap();
        assert!(info.reconstruction_error.is_finite());
        coder.features(&mut features).unwrap();
        let learned = coder.learn().unwrap();
        if learned.gram_refreshed {
            refreshed += 1;
        } else {
            incremental += 1;
        }
    }
    assert_eq!(allocations(), before);
    assert!(refreshed > 0 && incremental > 0, "both Gram paths run");
}
