//! Named random streams derived from the run seed.
//!
//! Every source of randomness of a run (dictionary initialisation, learner initialisation,
//! texture generation, interval draws, action sampling, test trials) has its own ChaCha stream,
//! derived from the run seed and the stream's name. Streams are independent of each other, so a
//! change in how often one stream is drawn from never shifts another, and a run is a pure
//! function of its config and seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random number generator used everywhere in a run.
pub type RunRng = ChaCha8Rng;

/// The generator for stream `name` of the run with seed `seed`.
///
/// The seed picks the ChaCha key, the name (hashed with FNV-1a) the ChaCha stream, so two
/// different names give independent sequences for the same seed.
///
/// # Examples
/// ```
/// use aec_experiment::seed::stream;
/// use rand::Rng;
/// let mut a = stream(1, "actions");
/// let mut b = stream(1, "actions");
/// assert_eq!(a.next_u64(), b.next_u64());
/// assert_ne!(stream(1, "actions").next_u64(), stream(1, "textures").next_u64());
/// ```
pub fn stream(seed: u64, name: &str) -> RunRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(fnv1a(name.as_bytes()));
    rng
}

/// The names of the streams of a run, in one place: a name used in two places (the trainer and
/// the Python environment draw intervals from the same stream) is one constant, and a renamed
/// stream is a changed run.
pub mod names {
    /// The interval draws of training (texture, stimulus, fixation).
    pub const TRAINING_INTERVALS: &str = "training/intervals";
    /// The actions sampled in training.
    pub const TRAINING_ACTIONS: &str = "training/actions";
    /// The learner's initial weights.
    pub const LEARNER_INIT: &str = "learner/init";
    /// The gaze resets of the training world.
    pub const WORLD_RESETS: &str = "world/resets";
    /// The optics' draws (which eye's filter is on) of the training world.
    pub const WORLD_OPTICS: &str = "world/optics";
    /// The set-ups (stimulus and fixation distances) of the test trials, from the test seed.
    pub const TEST_TRIALS: &str = "test/trials";
    /// The optics' draws of the test worlds, from the test seed.
    pub const TEST_OPTICS: &str = "test/optics";

    /// The initial dictionary of the scale named `scale`.
    pub fn dictionary(scale: &str) -> String {
        format!("dictionary/{scale}")
    }

    /// The actions of test trial `trial`, from the test seed.
    pub fn test_actions(trial: usize) -> String {
        format!("test/actions/{trial}")
    }

    /// The gaze resets of test trial `trial`, from the test seed.
    pub fn test_resets(trial: usize) -> String {
        format!("test/resets/{trial}")
    }
}

/// 64-bit FNV-1a hash: stable across platforms and Rust versions (unlike `DefaultHasher`).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn streams_depend_on_seed_and_name() {
        let first = |seed, name| stream(seed, name).next_u64();
        assert_eq!(first(7, "x"), first(7, "x"));
        assert_ne!(first(7, "x"), first(8, "x"));
        assert_ne!(first(7, "x"), first(7, "y"));
    }
}
