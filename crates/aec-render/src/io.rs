//! Image files: PNG/JPEG textures (gray, centre-cropped, rescaled), a folder loader with a
//! seeded train/test split, procedural splits, and a small PNG writer for figures.

use std::fs;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::imageops::FilterType;
use image::{ImageBuffer, ImageFormat, ImageReader, Luma};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::ImageFileError;
use crate::procedural::DeadLeaves;
use crate::texture::Texture;

/// A texture with the name it came from (file name, or `dead-leaves-<seed>`).
#[derive(Debug, Clone)]
pub struct NamedTexture {
    /// File name (without folder) or generator name.
    pub name: String,
    /// The texture.
    pub texture: Arc<Texture>,
}

/// Disjoint training and test textures, each sorted by name.
#[derive(Debug, Clone)]
pub struct TextureSplit {
    /// Training textures.
    pub train: Vec<NamedTexture>,
    /// Test textures (disjoint from `train`).
    pub test: Vec<NamedTexture>,
}

/// How many images go to each side of a split.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SplitSizes {
    /// Exactly `train` and `test` images (their sum must not exceed what is available; the
    /// rest is unused).
    Counts {
        /// Training images.
        train: usize,
        /// Test images.
        test: usize,
    },
    /// `round(train_fraction * n)` training images, the rest for testing.
    Fraction {
        /// Fraction in `[0, 1]`.
        train_fraction: f64,
    },
}

impl SplitSizes {
    fn resolve(self, available: usize, folder: &Path) -> Result<(usize, usize), ImageFileError> {
        match self {
            SplitSizes::Counts { train, test } => {
                let requested = train.saturating_add(test);
                if requested > available {
                    return Err(ImageFileError::NotEnoughImages {
                        path: folder.to_path_buf(),
                        available,
                        requested,
                    });
                }
                Ok((train, test))
            }
            SplitSizes::Fraction { train_fraction } => {
                if !(0.0..=1.0).contains(&train_fraction) {
                    return Err(ImageFileError::Params {
                        what: "train_fraction",
                        value: train_fraction.to_string(),
                    });
                }
                let train = ((train_fraction * available as f64).round() as usize).min(available);
                Ok((train, available - train))
            }
        }
    }
}

/// Loads PNG/JPEG files as square textures.
///
/// Each image is converted to gray (`image`'s luma, values in `[0, 1]`), centre-cropped to a
/// square of its shorter side, and rescaled to `size` x `size` with a Lanczos-3 filter (values
/// clamped to `[0, 1]` after the filter's overshoot). Images whose shorter side is below
/// `min_side` are rejected rather than blown up (default `size / 2`: at most 2x upscaling;
/// the 512 px Kodak and 576 px McGill images pass for 600 px textures).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageLoader {
    size: u32,
    min_side: u32,
}

impl ImageLoader {
    /// A loader producing `size` x `size` textures.
    ///
    /// # Errors
    /// [`ImageFileError::Params`] for a zero size.
    pub fn new(size: u32) -> Result<Self, ImageFileError> {
        if size == 0 {
            return Err(ImageFileError::Params {
                what: "size",
                value: "0".into(),
            });
        }
        Ok(Self {
            size,
            min_side: size.div_ceil(2),
        })
    }

    /// Sets the smallest accepted shorter side (pixels).
    pub fn with_min_side(mut self, min_side: u32) -> Self {
        self.min_side = min_side;
        self
    }

    /// Texture side.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Smallest accepted shorter side of a source image.
    pub fn min_side(&self) -> u32 {
        self.min_side
    }

    /// Loads one file (format detected from the content; the extension is not trusted).
    ///
    /// # Errors
    /// [`ImageFileError::Unreadable`], [`ImageFileError::UnsupportedFormat`],
    /// [`ImageFileError::Decode`], [`ImageFileError::TooSmall`]; each names the file.
    pub fn load(&self, path: &Path) -> Result<Texture, ImageFileError> {
        let unreadable = |source| ImageFileError::Unreadable {
            path: path.to_path_buf(),
            source,
        };
        let file = fs::File::open(path).map_err(unreadable)?;
        let reader = ImageReader::new(BufReader::new(file))
            .with_guessed_format()
            .map_err(unreadable)?;
        match reader.format() {
            Some(ImageFormat::Png | ImageFormat::Jpeg) => {}
            _ => {
                return Err(ImageFileError::UnsupportedFormat {
                    path: path.to_path_buf(),
                });
            }
        }
        let img = reader.decode().map_err(|source| ImageFileError::Decode {
            path: path.to_path_buf(),
            source,
        })?;
        let gray = img.to_luma32f();
        let (w, h) = gray.dimensions();
        let side = w.min(h);
        if side < self.min_side {
            return Err(ImageFileError::TooSmall {
                path: path.to_path_buf(),
                width: w,
                height: h,
                min_side: self.min_side,
            });
        }
        let crop =
            image::imageops::crop_imm(&gray, (w - side) / 2, (h - side) / 2, side, side).to_image();
        let scaled: ImageBuffer<Luma<f32>, Vec<f32>> = if side == self.size {
            crop
        } else {
            image::imageops::resize(&crop, self.size, self.size, FilterType::Lanczos3)
        };
        let px: Vec<f32> = scaled
            .into_raw()
            .into_iter()
            .map(|v| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) })
            .collect();
        let n = self.size as usize;
        // Size and range hold by construction (n x n buffer, values clamped).
        Texture::from_pixels(n, n, px).map_err(|e| ImageFileError::BadPixels {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// The PNG/JPEG files of a folder (by extension `png`, `jpg`, `jpeg`, any case), sorted
    /// by file name. Other files are ignored.
    ///
    /// # Errors
    /// [`ImageFileError::NotAFolder`], [`ImageFileError::Unreadable`],
    /// [`ImageFileError::EmptyFolder`].
    pub fn list_folder(&self, folder: &Path) -> Result<Vec<PathBuf>, ImageFileError> {
        if !folder.is_dir() {
            return Err(ImageFileError::NotAFolder {
                path: folder.to_path_buf(),
            });
        }
        let unreadable = |source| ImageFileError::Unreadable {
            path: folder.to_path_buf(),
            source,
        };
        let mut files = Vec::new();
        for entry in fs::read_dir(folder).map_err(unreadable)? {
            let path = entry.map_err(unreadable)?.path();
            let is_image = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"));
            if is_image && path.is_file() {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(ImageFileError::EmptyFolder {
                path: folder.to_path_buf(),
            });
        }
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        Ok(files)
    }

    /// Loads a folder as a seeded, disjoint train/test split: the sorted file list is shuffled
    /// by a ChaCha8 stream of `seed`, the first images go to training, the next to testing,
    /// and each side is sorted by name again. Only the selected files are decoded.
    ///
    /// # Errors
    /// As [`ImageLoader::list_folder`] and [`ImageLoader::load`];
    /// [`ImageFileError::NotEnoughImages`], [`ImageFileError::Params`] for a bad split.
    pub fn load_split(
        &self,
        folder: &Path,
        sizes: SplitSizes,
        seed: u64,
    ) -> Result<TextureSplit, ImageFileError> {
        let mut files = self.list_folder(folder)?;
        let (n_train, n_test) = sizes.resolve(files.len(), folder)?;
        files.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        let load_all = |paths: &[PathBuf]| -> Result<Vec<NamedTexture>, ImageFileError> {
            let mut sorted = paths.to_vec();
            sorted.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
            sorted
                .iter()
                .map(|p| {
                    Ok(NamedTexture {
                        name: p
                            .file_name()
                            .map(|s| s.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        texture: Arc::new(self.load(p)?),
                    })
                })
                .collect()
        };
        Ok(TextureSplit {
            train: load_all(&files[..n_train])?,
            test: load_all(&files[n_train..n_train + n_test])?,
        })
    }
}

impl DeadLeaves {
    /// A procedural split: `n_train` textures with seeds `seed, seed + 1, ...` and `n_test`
    /// with the following seeds (disjoint by construction), named `dead-leaves-<seed>`.
    pub fn split(&self, n_train: usize, n_test: usize) -> TextureSplit {
        let base = self.params().seed;
        let make = |range: std::ops::Range<u64>| {
            range
                .map(|i| {
                    let s = base.wrapping_add(i);
                    NamedTexture {
                        name: format!("dead-leaves-{s}"),
                        texture: Arc::new(self.generate_seeded(s)),
                    }
                })
                .collect()
        };
        TextureSplit {
            train: make(0..n_train as u64),
            test: make(n_train as u64..(n_train + n_test) as u64),
        }
    }
}

/// Writes a gray `f32` image as an 8-bit PNG, mapping `range = (lo, hi)` to `0..=255`
/// (values outside clamp), or, for `None`, the image's own finite min..max (a constant image
/// writes mid gray). Non-finite pixels write 0.
///
/// # Errors
/// [`ImageFileError::BadPixels`] for a buffer that is not `width * height` or an empty/non-
/// finite range, [`ImageFileError::Write`] if encoding or writing fails.
pub fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[f32],
    range: Option<(f32, f32)>,
) -> Result<(), ImageFileError> {
    let bad = |reason: String| ImageFileError::BadPixels {
        path: path.to_path_buf(),
        reason,
    };
    if width == 0 || height == 0 || pixels.len() != width * height {
        return Err(bad(format!(
            "{} values for a {width} x {height} image",
            pixels.len()
        )));
    }
    let (w32, h32) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => return Err(bad(format!("{width} x {height} is too large"))),
    };
    let (lo, hi) = match range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(bad(format!("range ({lo}, {hi}) is empty or not finite")));
            }
            (lo, hi)
        }
        None => {
            let finite = pixels.iter().copied().filter(|v| v.is_finite());
            let lo = finite.clone().fold(f32::INFINITY, f32::min);
            let hi = finite.fold(f32::NEG_INFINITY, f32::max);
            if lo < hi {
                (lo, hi)
            } else {
                (lo - 0.5, lo + 0.5)
            }
        }
    };
    let scale = 255.0 / (hi - lo);
    let bytes: Vec<u8> = pixels
        .iter()
        .map(|&v| {
            if v.is_finite() {
                ((v - lo) * scale).round().clamp(0.0, 255.0) as u8
            } else {
                0
            }
        })
        .collect();
    let img: ImageBuffer<Luma<u8>, Vec<u8>> = ImageBuffer::from_raw(w32, h32, bytes)
        .ok_or_else(|| bad("buffer does not match the size".into()))?;
    img.save_with_format(path, ImageFormat::Png)
        .map_err(|source| ImageFileError::Write {
            path: path.to_path_buf(),
            source,
        })
}
