//! NumPy `.npy` files (format version 1.0), written for `aec export` and the dictionary
//! snapshots of a run, read back for the analysis of a run over training.
//!
//! A file is the magic `\x93NUMPY`, the version `1 0`, the header length (`u16`, little
//! endian) and a header dict with `descr`, `fortran_order` and `shape`, padded with spaces to
//! a multiple of 64 bytes and ended by a newline (`numpy.lib.format`), then the values.

use std::fs;
use std::path::{Path, PathBuf};

/// Why an `.npy` file could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NpyError {
    /// The file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The shape does not match the number of values.
    #[error("{path}: shape {shape:?} holds {expected} values, got {got}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// The shape asked for.
        shape: Vec<usize>,
        /// Values the shape holds.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// The file is not an `.npy` file of the kind asked for.
    #[error("{path} is not a C-order little-endian float32 .npy file: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// The values of an array to write.
#[derive(Debug, Clone, Copy)]
pub enum NpyData<'a> {
    /// 32-bit floats (`<f4`).
    F32(&'a [f32]),
    /// 64-bit floats (`<f8`).
    F64(&'a [f64]),
}

impl NpyData<'_> {
    fn len(&self) -> usize {
        match self {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
        }
    }

    /// The NumPy type string.
    pub fn descr(&self) -> &'static str {
        match self {
            NpyData::F32(_) => "<f4",
            NpyData::F64(_) => "<f8",
        }
    }
}

/// The header of an `.npy` v1.0 file for `descr` and `shape`: magic, version, header length
/// and the dict, padded with spaces so that the data start at a multiple of 64 bytes.
pub fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_text = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // magic (6) + version (2) + header length (2) + dict + '\n', a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(b"\x93NUMPY");
    out.extend_from_slice(&[1, 0]);
    // The dict is short (a few dozen bytes plus padding), far below the v1.0 limit of 65535.
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// The bytes of an `.npy` v1.0 file of `data` with `shape` (C order); `path` names the file
/// in the error.
///
/// # Errors
/// [`NpyError::Shape`] if the shape's product is not the number of values.
pub fn npy_bytes(path: &Path, shape: &[usize], data: NpyData<'_>) -> Result<Vec<u8>, NpyError> {
    let expected: usize = shape.iter().product();
    if expected != data.len() {
        return Err(NpyError::Shape {
            path: path.to_path_buf(),
            shape: shape.to_vec(),
            expected,
            got: data.len(),
        });
    }
    let mut bytes = npy_header(data.descr(), shape);
    match data {
        NpyData::F32(v) => v
            .iter()
            .for_each(|x| bytes.extend_from_slice(&x.to_le_bytes())),
        NpyData::F64(v) => v
            .iter()
            .for_each(|x| bytes.extend_from_slice(&x.to_le_bytes())),
    }
    Ok(bytes)
}

/// Writes `data` with `shape` (C order) as an `.npy` v1.0 file.
///
/// # Errors
/// [`NpyError::Shape`] if the shape's product is not the number of values; [`NpyError::Io`].
pub fn write_npy(path: &Path, shape: &[usize], data: NpyData<'_>) -> Result<(), NpyError> {
    let bytes = npy_bytes(path, shape, data)?;
    fs::write(path, bytes).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A float32 array read from an `.npy` file.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape (C order).
    pub shape: Vec<usize>,
    /// The values, in C order.
    pub data: Vec<f32>,
}

/// Reads an `.npy` file of `<f4` values in C order (as [`write_npy`] and NumPy's
/// `np.save(path, a.astype("<f4"))` write them).
///
/// # Errors
/// [`NpyError::Io`]; [`NpyError::Malformed`] for another format, type or order, or a file
/// whose length does not match its shape.
pub fn read_npy_f32(path: &Path) -> Result<NpyArray, NpyError> {
    let bytes = fs::read(path).map_err(|source| NpyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_f32(&bytes).map_err(|reason| NpyError::Malformed {
        path: path.to_path_buf(),
        reason,
    })
}

fn parse_f32(bytes: &[u8]) -> Result<NpyArray, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("no .npy magic".into());
    }
    if bytes[6] != 1 {
        return Err(format!("format version {}.{}, not 1.0", bytes[6], bytes[7]));
    }
    let offset = 10 + usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let dict = bytes
        .get(10..offset)
        .and_then(|d| std::str::from_utf8(d).ok())
        .ok_or("header cut short or not ASCII")?;
    let field = |key: &str| -> Result<&str, String> {
        let pattern = format!("'{key}': ");
        let start = dict
            .find(&pattern)
            .ok_or_else(|| format!("no '{key}' in the header"))?;
        Ok(&dict[start + pattern.len()..])
    };
    if !field("descr")?.starts_with("'<f4'") {
        return Err("descr is not '<f4'".into());
    }
    if !field("fortran_order")?.starts_with("False") {
        return Err("fortran_order is not False".into());
    }
    let shape_text = field("shape")?;
    let end = shape_text.find(')').ok_or("shape not closed")?;
    let shape = shape_text
        .get(1..end)
        .ok_or("shape not a tuple")?
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|e| format!("dimension {s:?}: {e}"))
        })
        .collect::<Result<Vec<usize>, String>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or("shape overflows")?;
    let payload = &bytes[offset..];
    if Some(payload.len()) != count.checked_mul(4) {
        return Err(format!(
            "{} bytes of data for shape {shape:?} ({count} values)",
            payload.len()
        ));
    }
    let data = payload
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    Ok(NpyArray { shape, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_padded_to_64_bytes_and_ends_with_a_newline() {
        for shape in [
            vec![3],
            vec![600, 256],
            vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12],
        ] {
            let h = npy_header("<f4", &shape);
            assert_eq!(h.len() % 64, 0, "{shape:?}");
            assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
            assert_eq!(usize::from(u16::from_le_bytes([h[8], h[9]])), h.len() - 10);
            assert_eq!(h.last(), Some(&b'\n'));
        }
        let h = String::from_utf8(npy_header("<f8", &[5])[10..].to_vec()).expect("ascii");
        assert!(h.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (5,), }"));
    }

    #[test]
    fn float32_files_read_back_exactly() {
        let data: Vec<f32> = (0..12).map(|i| i as f32 * 0.37 - 1.0).collect();
        for shape in [vec![12], vec![3, 4], vec![2, 3, 2]] {
            let bytes = npy_bytes(Path::new("x"), &shape, NpyData::F32(&data)).expect("shape");
            let back = parse_f32(&bytes).expect("parses");
            assert_eq!(
                back,
                NpyArray {
                    shape,
                    data: data.clone()
                }
            );
        }
    }

    #[test]
    fn other_files_are_refused_with_the_reason() {
        let data = [1.0f64, 2.0];
        let f64_file = npy_bytes(Path::new("x"), &[2], NpyData::F64(&data)).expect("shape");
        assert!(parse_f32(&f64_file).unwrap_err().contains("'<f4'"));
        let f32_file = npy_bytes(Path::new("x"), &[2], NpyData::F32(&[1.0, 2.0])).expect("shape");
        let cut = &f32_file[..f32_file.len() - 1];
        assert!(parse_f32(cut).unwrap_err().contains("bytes of data"));
        assert!(
            parse_f32(b"PK\x03\x04 not npy")
                .unwrap_err()
                .contains("magic")
        );
        assert!(
            parse_f32(&f32_file[..20])
                .unwrap_err()
                .contains("cut short")
        );
        let err = npy_bytes(Path::new("x"), &[3], NpyData::F32(&[1.0])).unwrap_err();
        assert!(matches!(
            err,
            NpyError::Shape {
                expected: 3,
                got: 1,
                ..
            }
        ));
    }
}
