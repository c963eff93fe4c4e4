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
//! The files are written by [`crate::npy`]. Of an evaluation directory the test table is the
//! evaluation's and the dictionaries are its source run's (`manifest.json` names that run as
//! `model_run`; `metrics.npy` has no rows).

use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::agent::Model;
pub use crate::npy::{NpyData, npy_header, write_npy};
use crate::run_data::TrainedRun;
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
    /// An `.npy` file could not be written.
    #[error(transparent)]
    Npy(#[from] crate::npy::NpyError),
    /// The initial model could not be rebuilt from the configuration.
    #[error("rebuilding the initial dictionaries: {0}")]
    Model(#[from] crate::error::ExperimentError),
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
pub fn export_run(run: &TrainedRun, out: &Path) -> Result<Vec<ExportedArray>, ExportError> {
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
        for (scale, coder) in run.config.config().scales.iter().zip(&model.coders) {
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
                    } else if run.evaluation.is_some() {
                        format!(
                            "iteration {} of {}, the run the evaluation tested",
                            run.state.iteration,
                            run.model_dir.root().display()
                        )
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
        "model_run": run.model_dir.root().display().to_string(),
        "evaluation": run.evaluation.is_some(),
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
