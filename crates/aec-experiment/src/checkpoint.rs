//! Checkpoint files: versioned, checksummed, written atomically, verified and bounded on load.
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `AECCKPT\0` |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 8 | payload length in bytes |
//! | 4 | CRC-32 of the payload |
//! | n | payload: the state, bincode 2 (serde, standard configuration) |
//!
//! A file is written to `<path>.tmp`, synced, then renamed over `<path>`, so a run killed while
//! writing leaves the previous checkpoint intact. Loading checks the magic, the version, that the
//! payload length matches the file, the checksum, and decodes with a hard size limit, so a
//! damaged or crafted file gives a [`CheckpointError`] and never a huge allocation.

use std::fs;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

/// File magic of an AEC checkpoint.
pub const MAGIC: [u8; 8] = *b"AECCKPT\0";
/// Version of the checkpoint format this build reads and writes. 2: the learner's
/// `actor_decay` and the model's `feature_mean` (the payload layout changed, so version-1 files
/// are refused by name instead of failing to decode). 3: the learner's per-actor delays. 4: the
/// policy entropies of the metrics window.
pub const FORMAT_VERSION: u32 = 4;
/// Largest payload a checkpoint may have (64 MiB; a paper-sized agent needs about 10 MiB).
pub const MAX_PAYLOAD: usize = 64 << 20;
const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// The file could not be read, written or renamed.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The file does not start with the checkpoint magic.
    #[error("{path} is not an AEC checkpoint (bad magic)")]
    BadMagic {
        /// The file.
        path: PathBuf,
    },
    /// The file was written by another version of the format.
    #[error("checkpoint {path} has format version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        expected: u32,
    },
    /// The stated payload length does not match the file or exceeds [`MAX_PAYLOAD`].
    #[error(
        "checkpoint {path} is truncated or damaged: header says {stated} payload bytes, file has {actual}"
    )]
    Length {
        /// The file.
        path: PathBuf,
        /// Payload length in the header.
        stated: u64,
        /// Payload bytes present in the file.
        actual: u64,
    },
    /// The payload checksum does not match.
    #[error("checkpoint {path} is damaged: checksum mismatch")]
    Checksum {
        /// The file.
        path: PathBuf,
    },
    /// The payload could not be encoded.
    #[error("cannot encode checkpoint {path}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: bincode::error::EncodeError,
    },
    /// The payload could not be decoded into the expected state.
    #[error("cannot decode checkpoint {path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: bincode::error::DecodeError,
    },
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_PAYLOAD>()
}

/// Writes `state` to `path` atomically (temporary file, sync, rename).
///
/// # Errors
/// [`CheckpointError::Io`] or [`CheckpointError::Encode`].
pub fn save<T: Serialize>(path: &Path, state: &T) -> Result<(), CheckpointError> {
    let io_err = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let payload = bincode::serde::encode_to_vec(state, config()).map_err(|source| {
        CheckpointError::Encode {
            path: path.to_path_buf(),
            source,
        }
    })?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);

    let tmp = temporary_path(path);
    let mut file = fs::File::create(&tmp).map_err(io_err)?;
    file.write_all(&bytes).map_err(io_err)?;
    file.sync_all().map_err(io_err)?;
    drop(file);
    fs::rename(&tmp, path).map_err(io_err)?;
    if let Some(dir) = path.parent().filter(|dir| !dir.as_os_str().is_empty()) {
        // Make the rename itself durable; not every platform can open a directory.
        if let Ok(dir) = fs::File::open(dir) {
            let _ = dir.sync_all();
        }
    }
    Ok(())
}

/// Reads and verifies the checkpoint at `path`.
///
/// # Errors
/// Every way the file can be wrong has its own [`CheckpointError`] variant.
pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T, CheckpointError> {
    let p = || path.to_path_buf();
    let mut file =
        fs::File::open(path).map_err(|source| CheckpointError::Io { path: p(), source })?;
    let file_len = file
        .metadata()
        .map_err(|source| CheckpointError::Io { path: p(), source })?
        .len();
    let mut header = [0u8; HEADER_LEN];
    if file_len < HEADER_LEN as u64 {
        return Err(CheckpointError::BadMagic { path: p() });
    }
    file.read_exact(&mut header)
        .map_err(|source| CheckpointError::Io { path: p(), source })?;
    if header[..8] != MAGIC {
        return Err(CheckpointError::BadMagic { path: p() });
    }
    let version = u32::from_le_bytes(header[8..12].try_into().expect("4-byte slice"));
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: p(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let stated = u64::from_le_bytes(header[12..20].try_into().expect("8-byte slice"));
    let checksum = u32::from_le_bytes(header[20..24].try_into().expect("4-byte slice"));
    let actual = file_len - HEADER_LEN as u64;
    if stated != actual || stated > MAX_PAYLOAD as u64 {
        return Err(CheckpointError::Length {
            path: p(),
            stated,
            actual,
        });
    }
    // `stated` is bounded by MAX_PAYLOAD and equals the bytes on disk.
    let mut payload = vec![0u8; stated as usize];
    file.read_exact(&mut payload)
        .map_err(|source| CheckpointError::Io { path: p(), source })?;
    if crc32fast::hash(&payload) != checksum {
        return Err(CheckpointError::Checksum { path: p() });
    }
    let (state, _) = bincode::serde::decode_from_slice(&payload, config())
        .map_err(|source| CheckpointError::Decode { path: p(), source })?;
    Ok(state)
}

fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct State {
        step: u64,
        weights: Vec<f32>,
    }

    fn dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("aec-checkpoint-{name}-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    fn state() -> State {
        State {
            step: 42,
            weights: (0..1000).map(|i| i as f32 * 0.5).collect(),
        }
    }

    #[test]
    fn round_trip_is_exact_and_leaves_no_temporary_file() {
        let path = dir("round").join("ckpt.bin");
        save(&path, &state()).expect("save");
        assert_eq!(load::<State>(&path).expect("load"), state());
        assert!(!temporary_path(&path).exists());
    }

    #[test]
    fn every_damage_is_a_typed_error() {
        let path = dir("damage").join("ckpt.bin");
        save(&path, &state()).expect("save");
        let good = fs::read(&path).expect("read");
        let write = |bytes: &[u8]| fs::write(&path, bytes).expect("write");

        let mut bytes = good.clone();
        bytes[0] = b'X';
        write(&bytes);
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::BadMagic { .. })
        ));

        let mut bytes = good.clone();
        bytes[8] = 9;
        write(&bytes);
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::Version { found: 9, .. })
        ));

        write(&good[..good.len() - 3]);
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::Length { .. })
        ));

        let mut bytes = good.clone();
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        write(&bytes);
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::Checksum { .. })
        ));

        write(&good[..5]);
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::BadMagic { .. })
        ));

        write(&good);
        assert!(matches!(
            load::<Vec<String>>(&path),
            Err(CheckpointError::Decode { .. })
        ));
    }

    #[test]
    fn a_crafted_length_field_does_not_allocate() {
        // A valid header and checksum around a payload that claims a vector of 2^60 elements.
        let path = dir("crafted").join("ckpt.bin");
        let mut payload = vec![0u8];
        payload.extend_from_slice(&[0xff]);
        payload.extend_from_slice(&(1u64 << 60).to_le_bytes());
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        fs::write(&path, bytes).expect("write");
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::Decode { .. })
        ));
    }
}
