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
/// policy entropies of the metrics window. 5: the run's identity (resolved configuration and
/// texture fingerprint) in place of the wall time, so that two identical runs write identical
/// files. 6: a digest of the rows of `metrics.csv` and `tests.csv` the checkpoint covers, so
/// that an edited row or a checkpoint of another run is found (versions 4 and 5 are still read,
/// see [`load_with`]).
pub const FORMAT_VERSION: u32 = 6;
/// Largest payload a checkpoint may have (512 MiB). By the estimate of
/// [`crate::ExperimentConfig::memory_need`], a paper-sized agent serialises to about 5 MiB and
/// one with 4000 atoms per scale to about 130 MiB (dominated by the two K x K Gram matrices).
/// [`crate::ValidConfig::check_memory`] refuses a configuration whose model would exceed it.
pub const MAX_PAYLOAD: usize = 512 << 20;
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
    #[error("cannot decode checkpoint {path}: {}", describe(error))]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        error: bincode::error::DecodeError,
    },
}

/// The decoder's error in words (its `Display` shows Rust structs such as
/// `UnexpectedEnd { additional: 2 }`).
fn describe(error: &bincode::error::DecodeError) -> String {
    use bincode::error::DecodeError as E;
    match error {
        E::UnexpectedEnd { additional } => format!(
            "the payload ends {additional} byte(s) too early: it does not hold the state this \
             build expects"
        ),
        E::LimitExceeded => format!(
            "a length in the payload exceeds the {} MiB limit",
            MAX_PAYLOAD >> 20
        ),
        E::UnexpectedVariant { found, .. } => {
            format!("the payload holds an unknown variant ({found}) of an enum")
        }
        E::Utf8 { .. } => "a string in the payload is not UTF-8".into(),
        E::InvalidBooleanValue(v) => format!("a boolean in the payload has the value {v}"),
        other => format!("the payload does not hold the state this build expects ({other})"),
    }
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_PAYLOAD>()
}

/// `state` as the bytes of a checkpoint file (header and payload), for a file or a Python
/// pickle; `origin` names it in errors.
///
/// # Errors
/// [`CheckpointError::Encode`].
pub fn to_bytes<T: Serialize>(state: &T, origin: &Path) -> Result<Vec<u8>, CheckpointError> {
    let payload = bincode::serde::encode_to_vec(state, config()).map_err(|source| {
        CheckpointError::Encode {
            path: origin.to_path_buf(),
            source,
        }
    })?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Verifies and decodes the bytes of a checkpoint file ([`to_bytes`]); `origin` names them in
/// errors.
///
/// # Errors
/// As [`load`].
pub fn from_bytes<T: DeserializeOwned>(bytes: &[u8], origin: &Path) -> Result<T, CheckpointError> {
    let Some((header, payload)) = bytes.split_first_chunk::<HEADER_LEN>() else {
        return Err(CheckpointError::BadMagic {
            path: origin.to_path_buf(),
        });
    };
    let checksum = check_header(origin, header, &[FORMAT_VERSION], payload.len() as u64)?.1;
    if crc32fast::hash(payload) != checksum {
        return Err(CheckpointError::Checksum {
            path: origin.to_path_buf(),
        });
    }
    decode(origin, payload)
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
    let bytes = to_bytes(state, path)?;

    let tmp = temporary_path(path);
    let mut file = crate::run_dir::open_no_follow(
        fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true),
        &tmp,
    )
    .map_err(io_err)?;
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
    let (_, payload) = read_payload(path, &[FORMAT_VERSION])?;
    decode(path, &payload)
}

/// A checkpoint of this format version, or of the one older version a reader still accepts.
#[derive(Debug)]
pub enum Versioned<T, O> {
    /// Written by this format version.
    Current(T),
    /// Written by the older version.
    Older(O),
}

/// Reads the checkpoint at `path` as `T` if it has this format version, as `O` if it has version
/// `older`; returns the file's version with the state.
///
/// # Errors
/// As [`load`]; [`CheckpointError::Version`] for any other version.
pub fn load_versioned<T: DeserializeOwned, O: DeserializeOwned>(
    path: &Path,
    older: u32,
) -> Result<(u32, Versioned<T, O>), CheckpointError> {
    let (version, payload) = read_payload(path, &[FORMAT_VERSION, older])?;
    let state = if version == FORMAT_VERSION {
        Versioned::Current(decode(path, &payload)?)
    } else {
        Versioned::Older(decode(path, &payload)?)
    };
    Ok((version, state))
}

/// Reads the verified payload of the checkpoint at `path` if its format version is one of
/// `versions`, and decodes it with `decode(version, payload)` (e.g. with [`decode`] into the
/// state type of that version).
///
/// # Errors
/// As [`load`]; [`CheckpointError::Version`] for a version not in `versions`.
pub fn load_with<T>(
    path: &Path,
    versions: &[u32],
    decode: impl FnOnce(u32, &[u8]) -> Result<T, CheckpointError>,
) -> Result<T, CheckpointError> {
    let (version, payload) = read_payload(path, versions)?;
    decode(version, &payload)
}

/// Decodes a verified payload (see [`load_with`]); `path` names it in errors.
///
/// # Errors
/// [`CheckpointError::Decode`].
pub fn decode<T: DeserializeOwned>(path: &Path, payload: &[u8]) -> Result<T, CheckpointError> {
    let (state, _) = bincode::serde::decode_from_slice(payload, config()).map_err(|error| {
        CheckpointError::Decode {
            path: path.to_path_buf(),
            error,
        }
    })?;
    Ok(state)
}

/// Checks a header against the payload bytes present (`actual`): the magic, a version among
/// `versions`, the stated length. Returns the version and the payload's checksum.
fn check_header(
    path: &Path,
    header: &[u8; HEADER_LEN],
    versions: &[u32],
    actual: u64,
) -> Result<(u32, u32), CheckpointError> {
    let p = || path.to_path_buf();
    if header[..8] != MAGIC {
        return Err(CheckpointError::BadMagic { path: p() });
    }
    let version = u32::from_le_bytes(header[8..12].try_into().expect("4-byte slice"));
    if !versions.contains(&version) {
        return Err(CheckpointError::Version {
            path: p(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let stated = u64::from_le_bytes(header[12..20].try_into().expect("8-byte slice"));
    let checksum = u32::from_le_bytes(header[20..24].try_into().expect("4-byte slice"));
    if stated != actual || stated > MAX_PAYLOAD as u64 {
        return Err(CheckpointError::Length {
            path: p(),
            stated,
            actual,
        });
    }
    Ok((version, checksum))
}

/// The verified payload of the file and its format version (one of `versions`).
fn read_payload(path: &Path, versions: &[u32]) -> Result<(u32, Vec<u8>), CheckpointError> {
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
    let (version, checksum) = check_header(path, &header, versions, file_len - HEADER_LEN as u64)?;
    let stated = file_len - HEADER_LEN as u64;
    // `stated` is bounded by MAX_PAYLOAD and equals the bytes on disk.
    let mut payload = vec![0u8; stated as usize];
    file.read_exact(&mut payload)
        .map_err(|source| CheckpointError::Io { path: p(), source })?;
    if crc32fast::hash(&payload) != checksum {
        return Err(CheckpointError::Checksum { path: p() });
    }
    Ok((version, payload))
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
    fn bytes_round_trip_and_a_flipped_bit_is_caught() {
        let origin = Path::new("pickle");
        let mut bytes = to_bytes(&state(), origin).expect("encode");
        assert_eq!(
            from_bytes::<State>(&bytes, origin).expect("decode"),
            state()
        );
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        assert!(matches!(
            from_bytes::<State>(&bytes, origin),
            Err(CheckpointError::Checksum { .. })
        ));
        assert!(matches!(
            from_bytes::<State>(&bytes[..10], origin),
            Err(CheckpointError::BadMagic { .. })
        ));
        assert!(matches!(
            from_bytes::<State>(&bytes[..bytes.len() - 3], origin),
            Err(CheckpointError::Length { .. })
        ));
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
        let err = load::<(u64, Vec<f32>, u64)>(&path).unwrap_err();
        assert!(matches!(err, CheckpointError::Decode { .. }), "{err}");
        assert!(
            err.to_string().contains("too early") && !err.to_string().contains('{'),
            "the decoder's error in words: {err}"
        );
    }

    #[test]
    fn an_older_version_is_read_as_its_own_type() {
        let path = dir("older").join("ckpt.bin");
        save(&path, &state()).expect("save");
        let mut bytes = fs::read(&path).expect("read");
        bytes[8..12].copy_from_slice(&3u32.to_le_bytes());
        fs::write(&path, &bytes).expect("write");
        assert!(matches!(
            load::<State>(&path),
            Err(CheckpointError::Version { found: 3, .. })
        ));
        let (version, read) = load_versioned::<Vec<u8>, State>(&path, 3).expect("older");
        assert_eq!(version, 3);
        assert!(matches!(read, Versioned::Older(s) if s == state()));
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
