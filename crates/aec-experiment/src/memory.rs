//! What a run needs in memory, checked before anything is allocated.
//!
//! A configuration can ask for more than any machine has (`textures.size = 100000` is 40 GB per
//! texture, `atoms = 10^8` a 40 PB Gram matrix). [`ExperimentConfig::memory_need`] estimates
//! the largest allocations of a run from the configuration alone — the textures with their
//! mip-maps, and one model per test thread plus the training one — and
//! [`ValidConfig::check_memory`] refuses a run that
//! exceeds this machine's physical memory or whose model would not fit a checkpoint, naming the
//! key that dominates.

use crate::checkpoint::MAX_PAYLOAD;
use crate::config::{ExperimentConfig, ValidConfig};
use crate::error::{ConfigError, InvalidValue};

/// The estimated peak memory of a run, by what it holds (bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryNeed {
    /// Training, test and background textures with their mip-maps.
    pub textures: f64,
    /// One model (dictionaries, Gram matrices, pursuit workspaces, learner weights).
    pub model: f64,
    /// Models alive at once: the training one and one per test thread.
    pub models: usize,
    /// The state a checkpoint serialises (dictionaries, Gram matrices, learner weights).
    pub checkpoint: f64,
}

impl MemoryNeed {
    /// Everything together.
    pub fn total(&self) -> f64 {
        self.textures + self.model * self.models as f64
    }
}

/// `bytes` for people: `1.5 GiB`.
pub fn human_bytes(bytes: f64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut value = bytes;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", UNITS[unit])
}

/// This machine's physical memory (bytes), where the platform tells it (`/proc/meminfo`).
pub fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

impl ExperimentConfig {
    /// The estimated peak memory of a run of this configuration with `test_threads` test
    /// threads. Arithmetic in `f64`, so that absurd sizes give absurd numbers, not overflows.
    pub fn memory_need(&self, test_threads: usize) -> MemoryNeed {
        const F32: f64 = 4.0;
        let t = &self.textures;
        let side = t.size as f64;
        // Training, test and background, each with a mip-map pyramid (4/3 of the base level).
        let textures = (t.train as f64 + t.test as f64 + 1.0) * side * side * F32 * 4.0 / 3.0;
        let mut coder = 0.0;
        let mut serialised = 0.0;
        let mut features = 0.0;
        for scale in &self.scales {
            let k = scale.atoms as f64;
            let dim = (4 * scale.patch * scale.patch) as f64;
            let side = (scale.window >> scale.reductions.min(31)) as f64;
            let per_row = ((side - scale.patch as f64) / scale.stride.max(1) as f64).max(0.0) + 1.0;
            let patches = per_row * per_row;
            // Dictionary and its copy for learning, Gram matrix (padded) and its compact copy,
            // correlations, coefficients and residuals of the batch.
            coder += F32 * (2.0 * k * dim + 2.0 * k * k + 3.0 * k * patches + 2.0 * dim * patches);
            serialised += F32 * (k * dim + k * k);
            features += k;
        }
        let actions: f64 = self.actions_per_actor().iter().map(|&a| a as f64).sum();
        // Actor weights, advantage parameters and compatible features; the critic; the delay
        // line of states and the running mean of the features.
        let learner = F32 * (3.0 * actions * features + (3.0 + 8.0) * features);
        // The rendered and whitened views of both eyes, the whitening filter's transforms and
        // gains (16 bytes a pixel).
        let view = self.agent.view as f64;
        let pipeline = F32 * 4.0 * view * view + 16.0 * view * view;
        MemoryNeed {
            textures,
            model: coder + learner + pipeline,
            models: 1 + test_threads,
            checkpoint: serialised + learner,
        }
    }
}

impl ValidConfig {
    /// Refuses a run that would not fit this machine's memory, or whose model would not fit a
    /// checkpoint ([`MAX_PAYLOAD`]), before anything is allocated. Not part of
    /// [`ExperimentConfig::check`]: it depends on the machine (its memory and thread count), and
    /// a run's configuration stays readable on a smaller machine than the one that trained it.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the key that dominates the need, the estimate and the
    /// bound.
    pub fn check_memory(&self) -> Result<(), ConfigError> {
        let config = self.config();
        let need = config.memory_need(rayon::current_num_threads());
        let atoms_key = || {
            config
                .scales
                .iter()
                .enumerate()
                .max_by_key(|(_, s)| s.atoms)
                .map_or_else(
                    || "scales".to_owned(),
                    |(i, s)| format!("scales[{i}] ({}).atoms", s.name),
                )
        };
        if need.checkpoint > MAX_PAYLOAD as f64 {
            return Err(ConfigError::Invalid {
                key: atoms_key(),
                reason: InvalidValue::Rule(format!(
                    "the model would take about {} in a checkpoint, more than the {} a \
                     checkpoint may hold: use fewer atoms",
                    human_bytes(need.checkpoint),
                    human_bytes(MAX_PAYLOAD as f64)
                )),
            });
        }
        let Some(available) = physical_memory() else {
            return Ok(());
        };
        // Leave a tenth of the machine to everything else.
        let bound = available as f64 * 0.9;
        if need.total() > bound {
            let key = if need.textures >= need.model * need.models as f64 {
                "textures.size".to_owned()
            } else {
                atoms_key()
            };
            return Err(ConfigError::Invalid {
                key,
                reason: InvalidValue::Rule(format!(
                    "the run would need about {} ({} of textures: {} of {} x {} px with \
                     mip-maps; {} x {} for the models of training and {} test threads), more \
                     than the {} this machine can give it (90 % of its {})",
                    human_bytes(need.total()),
                    human_bytes(need.textures),
                    config.textures.train + config.textures.test + 1,
                    config.textures.size,
                    config.textures.size,
                    need.models,
                    human_bytes(need.model),
                    need.models - 1,
                    human_bytes(bound),
                    human_bytes(available as f64)
                )),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_fits_and_absurd_sizes_are_refused_by_key() {
        let paper = ExperimentConfig::default();
        let need = paper.memory_need(2);
        // 151 textures of 600 x 600 px with mip-maps: 290 MB; a model is a few tens of MB.
        assert!((need.textures / 1e6 - 290.0).abs() < 1.0, "{need:?}");
        assert!(
            need.model < 50e6 && need.checkpoint < MAX_PAYLOAD as f64,
            "{need:?}"
        );
        paper
            .check()
            .expect("valid")
            .check_memory()
            .expect("the paper's run fits");

        let mut big = ExperimentConfig::default();
        big.textures.size = 16384;
        let err = big.check().expect("valid").check_memory().unwrap_err();
        assert!(err.to_string().contains("textures.size"), "{err}");
        assert!(err.to_string().contains("GiB"), "{err}");

        let mut atoms = ExperimentConfig::default();
        atoms.scales[1].atoms = 100_000_000;
        let err = atoms.check().expect("valid").check_memory().unwrap_err();
        assert!(err.to_string().contains("scales[1] (fine).atoms"), "{err}");
    }

    #[test]
    fn human_bytes_uses_binary_units() {
        assert_eq!(human_bytes(512.0), "512.0 B");
        assert_eq!(human_bytes(1536.0 * 1024.0 * 1024.0), "1.5 GiB");
    }
}
