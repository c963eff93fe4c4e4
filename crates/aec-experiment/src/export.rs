//! Export of a run as NumPy `.npy` files (`aec export RUN`), so that runs can be analysed in
//! Python: `numpy.load("dictionary_coarse_final.npy")`.
//!
//! Files written (all C order, little endian):
//!
//! | file | dtype | shape | content |
//! |---|---|---|---|
//! | `dictionary_<scale>_init.npy` | `<f4` | `(K, 256)` | the atoms at initialisation (row `i` = atom `i`, layout `[left_t, right_t, left_t-1, right_t-1]`, each 8 x 8 row-major) |
//! | `dictionary_<scale>_final.npy` | `<f4` | `(K, 256)` | the atoms of the checkpoint |
//! | `tests.npy` | `<f8` | `(N, 12)` | `tests.csv` (columns in `manifest.json`) |
//! | `metrics.npy` | `<f8` | `(M, C)` | `metrics.csv` (columns in `manifest.json`) |
//! | `manifest.json` | | | every file with its shape, dtype and column names |
//!
//! The writer is [`write_npy`]: format version 1.0, a header dict with `descr`,
//! `fortran_order` and `shape`, padded with spaces to a multiple of 64 bytes and ended by a
//! newline, as the NumPy format specification (`numpy.lib.format`) requires.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::agent::Model;
use crate::run_data::RunData;
use crate::testing::CSV_COLUMNS;

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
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
    /// The initial model could not be rebuilt from the configuration.
    #[error("rebuilding the initial dictionaries: {0}")]
    Model(#[from] crate::error::ExperimentError),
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

/// Writes `data` with `shape` (C order) as an `.npy` v1.0 file.
///
/// # Errors
/// [`ExportError::Shape`] if the shape's product is not the number of values;
/// [`ExportError::Io`].
pub fn write_npy(path: &Path, shape: &[usize], data: NpyData<'_>) -> Result<(), ExportError> {
    let expected: usize = shape.iter().product();
    if expected != data.len() {
        return Err(ExportError::Shape {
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
    let io = |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = fs::File::create(path).map_err(io)?;
    file.write_all(&bytes).map_err(io)
}

/// One exported file, as listed in `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportedArray {
    /// File name in the export folder.
    pub file: String,
    /// NumPy dtype (`<f4`, `<f8`).
    pub dtype: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Column names of a table (empty for dictionaries).
    pub columns: Vec<String>,
    /// What the array holds.
    pub description: String,
}

/// Writes the dictionaries (initial and final), the test table and the metrics of `run` into
/// `out` (created if needed) as `.npy` files, plus `manifest.json`. Returns the arrays written.
///
/// # Errors
/// [`ExportError`].
pub fn export_run(run: &RunData, out: &Path) -> Result<Vec<ExportedArray>, ExportError> {
    fs::create_dir_all(out).map_err(|source| ExportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let initial = Model::new(&run.config, run.seed)?;
    let mut arrays = Vec::new();
    let mut write = |file: String,
                     shape: Vec<usize>,
                     data: NpyData<'_>,
                     columns: Vec<String>,
                     description: String|
     -> Result<(), ExportError> {
        write_npy(&out.join(&file), &shape, data)?;
        arrays.push(ExportedArray {
            file,
            dtype: data.descr().to_owned(),
            shape,
            columns,
            description,
        });
        Ok(())
    };
    for (stage, model) in [("init", &initial), ("final", &run.state.model)] {
        for (scale, coder) in run.config.scales.iter().zip(&model.coders) {
            let d = coder.dictionary();
            write(
                format!("dictionary_{}_{stage}.npy", scale.name),
                vec![d.n_atoms(), d.dim()],
                NpyData::F32(d.as_slice()),
                Vec::new(),
                format!(
                    "{} scale atoms at {} (row i = atom i: [left_t, right_t, left_t-1, right_t-1], each {} x {} row-major)",
                    scale.name,
                    if stage == "init" {
                        "initialisation".to_owned()
                    } else {
                        format!("iteration {}", run.state.iteration)
                    },
                    scale.patch,
                    scale.patch
                ),
            )?;
        }
    }
    write(
        "tests.npy".into(),
        vec![run.tests.rows.len(), CSV_COLUMNS.len()],
        NpyData::F64(&run.tests.flat()),
        CSV_COLUMNS.iter().map(|c| (*c).to_owned()).collect(),
        "tests.csv: one row per test trial and test point (pan/tilt errors deg/iteration, vergence deg)".into(),
    )?;
    write(
        "metrics.npy".into(),
        vec![run.metrics.rows.len(), run.metrics.columns.len()],
        NpyData::F64(&run.metrics.flat()),
        run.metrics.columns.clone(),
        "metrics.csv: training metrics, one row per metrics window".into(),
    )?;
    let manifest_path = out.join("manifest.json");
    let manifest = serde_json::json!({
        "run": run.name,
        "seed": run.seed,
        "iteration": run.state.iteration,
        "arrays": arrays,
    });
    let text = serde_json::to_string_pretty(&manifest).map_err(|e| ExportError::Io {
        path: manifest_path.clone(),
        source: std::io::Error::other(e),
    })?;
    fs::write(&manifest_path, text).map_err(|source| ExportError::Io {
        path: manifest_path,
        source,
    })?;
    Ok(arrays)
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
}
