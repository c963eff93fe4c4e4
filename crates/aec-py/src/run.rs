//! `aec.load_run`: a run directory's configuration, metrics, tests and dictionaries as NumPy
//! arrays, read by `aec_experiment::run_data` (no `aec export` step).

use std::path::PathBuf;

use aec_experiment::run_data::{NumericTable, RunDataError, RunResults, TrainedRun};
use aec_experiment::testing::CSV_COLUMNS;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::error::value_error;

fn columns<'py>(py: Python<'py>, table: &NumericTable) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (i, name) in table.columns.iter().enumerate() {
        let values: Vec<f64> = table.rows.iter().map(|r| r[i]).collect();
        out.set_item(name, PyArray1::from_vec(py, values))?;
    }
    Ok(out)
}

/// Atoms column-major `dim x K` as a `(dim, K)` array (atoms as columns, as `SparseCoder`).
fn atoms<'py>(py: Python<'py>, data: &[f32], dim: usize) -> PyResult<Bound<'py, PyAny>> {
    let k = data.len() / dim;
    let array = PyArray1::from_slice(py, data).reshape([k, dim])?;
    array.getattr("T")
}

/// The run in `path` as a dict (see `aec.load_run`).
#[pyfunction]
#[pyo3(name = "load_run")]
pub fn load_run_native<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let results = RunResults::open(&path).map_err(value_error)?;
    let out = PyDict::new(py);
    out.set_item("name", &results.name)?;
    out.set_item("path", path.display().to_string())?;
    out.set_item("seed", results.seed)?;
    out.set_item(
        "config_toml",
        results.config.config().to_toml().map_err(value_error)?,
    )?;
    out.set_item("metrics", columns(py, &results.metrics)?)?;
    let tests = NumericTable {
        columns: CSV_COLUMNS.iter().map(|c| (*c).to_owned()).collect(),
        rows: results
            .tests
            .flat()
            .chunks_exact(CSV_COLUMNS.len())
            .map(<[f64]>::to_vec)
            .collect(),
    };
    out.set_item("tests", columns(py, &tests)?)?;
    if let Some(record) = &results.evaluation {
        let evaluation = PyDict::new(py);
        evaluation.set_item("source", record.source.display().to_string())?;
        evaluation.set_item("source_iteration", record.source_iteration)?;
        evaluation.set_item("source_fingerprint", &record.source_fingerprint)?;
        evaluation.set_item("trials", record.trials)?;
        out.set_item("evaluation", evaluation)?;
    } else if !results.dir.checkpoint().exists() {
        return Ok(out);
    }
    let run = match TrainedRun::open(&path) {
        Ok(run) => run,
        // An evaluation whose source run is gone or moved on: its tests are still read.
        Err(e @ RunDataError::SourceMoved { .. }) => {
            out.set_item("source_moved", e.to_string())?;
            return Ok(out);
        }
        Err(e) => return Err(value_error(e)),
    };
    out.set_item("iteration", run.state.iteration)?;
    let names: Vec<&str> = run
        .config
        .config()
        .scales
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    let dictionaries = PyDict::new(py);
    for (name, coder) in names.iter().zip(&run.state.model.coders) {
        let d = coder.dictionary();
        dictionaries.set_item(*name, atoms(py, d.as_slice(), d.dim())?)?;
    }
    out.set_item("dictionaries", dictionaries)?;
    let snapshots = run.dictionary_snapshots().map_err(value_error)?;
    let by_scale = PyDict::new(py);
    let iterations: Vec<u64> = snapshots.iter().map(|s| s.iteration).collect();
    by_scale.set_item("iterations", PyArray1::from_vec(py, iterations))?;
    for (index, (name, coder)) in names.iter().zip(&run.state.model.coders).enumerate() {
        let dim = coder.dictionary().dim();
        let k = coder.dictionary().n_atoms();
        let data: Vec<f32> = snapshots
            .iter()
            .flat_map(|s| s.dictionaries[index].iter().copied())
            .collect();
        // (snapshots, K, dim) in memory; atoms as columns: (snapshots, dim, K).
        let array = PyArray1::from_vec(py, data).reshape([snapshots.len(), k, dim])?;
        by_scale.set_item(*name, array.call_method1("transpose", (0, 2, 1))?)?;
    }
    out.set_item("snapshots", by_scale)?;
    Ok(out)
}
