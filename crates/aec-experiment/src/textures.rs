//! The stimulus and background textures of a run.
//!
//! By default the textures are procedural "man-made" dead-leaves images (mostly axis-aligned
//! rectangles with power-law sizes; `aec-render`), generated from the configuration's texture
//! seed, so nothing has to be downloaded and every run of every seed sees the same training and
//! test images (as the paper's runs all used the same McGill images). With `textures.folder`
//! set, images are loaded from that folder instead and split, seeded, into disjoint training and
//! test sets. The background is always a "natural" dead-leaves texture (disks, no orientation
//! bias), so that it differs in kind from every stimulus.

use std::sync::Arc;

use aec_render::{DeadLeavesParams, ImageLoader, SplitSizes, Texture, TextureSplit};

use crate::config::ValidConfig;
use crate::error::{ConfigError, InvalidValue, Result};

/// The textures of a run.
#[derive(Debug, Clone)]
pub struct TextureSet {
    /// Training stimuli.
    pub train: Vec<Arc<Texture>>,
    /// Test stimuli, disjoint from the training ones.
    pub test: Vec<Arc<Texture>>,
    /// The background.
    pub background: Arc<Texture>,
    /// Names of the training textures (file names or `dead-leaves-<seed>`).
    pub train_names: Vec<String>,
    /// Names of the test textures.
    pub test_names: Vec<String>,
}

impl TextureSet {
    /// Generates or loads the textures `config` asks for.
    ///
    /// # Errors
    /// Bad generator parameters; for a folder, every file problem as a typed error naming the
    /// file (unreadable, unsupported, too small, not enough images).
    pub fn load(config: &ValidConfig) -> Result<Self> {
        let t = &config.config().textures;
        let size = t.size;
        let split: TextureSplit = match &t.folder {
            None => DeadLeavesParams::man_made()
                .size(size)
                .seed(t.seed)
                .check()?
                .split(t.train, t.test),
            Some(folder) => {
                let side = u32::try_from(size).map_err(|_| ConfigError::Invalid {
                    key: "textures.size".into(),
                    reason: InvalidValue::Rule(format!(
                        "images are loaded at most {} px wide, got {size}",
                        u32::MAX
                    )),
                })?;
                ImageLoader::new(side)?.load_split(
                    folder,
                    SplitSizes::Counts {
                        train: t.train,
                        test: t.test,
                    },
                    t.seed,
                )?
            }
        };
        let background = DeadLeavesParams::natural()
            .size(size)
            .seed(t.seed ^ 0x6261_636b_6772_6f75)
            .check()?
            .generate();
        Ok(Self {
            train_names: split.train.iter().map(|t| t.name.clone()).collect(),
            test_names: split.test.iter().map(|t| t.name.clone()).collect(),
            train: split.train.into_iter().map(|t| t.texture).collect(),
            test: split.test.into_iter().map(|t| t.texture).collect(),
            background: Arc::new(background),
        })
    }
}
