//! Checked NumPy inputs: the dtype, the number of axes and the layout, each wrong one a
//! `ValueError` that names the argument.

use aec_sparse::AlignedVec;
use numpy::ndarray::ArrayView2;
use numpy::{PyArray1, PyArray2, PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn float32_array<'a, 'py>(
    x: &'a Bound<'py, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<&'a Bound<'py, PyUntypedArray>> {
    let array = x.cast::<PyUntypedArray>().map_err(|_| {
        let type_name = x
            .get_type()
            .name()
            .map_or_else(|_| "?".to_owned(), |n| n.to_string());
        PyValueError::new_err(format!(
            "{name} must be a NumPy float32 array, got a {type_name} (use np.asarray({name}, \
             dtype=np.float32))"
        ))
    })?;
    let dtype = array.dtype();
    if !dtype.is_equiv_to(&numpy::dtype::<f32>(x.py())) {
        return Err(PyValueError::new_err(format!(
            "{name} has dtype {dtype}, expected float32 (use {name}.astype(np.float32))"
        )));
    }
    if array.ndim() != ndim {
        return Err(PyValueError::new_err(format!(
            "{name} has {} axes (shape {:?}), expected {ndim}",
            array.ndim(),
            array.shape()
        )));
    }
    Ok(array)
}

/// `x` as a 2-D float32 array, or a `ValueError` naming `name`, the dtype or the shape.
pub fn float32_matrix<'a, 'py>(
    x: &'a Bound<'py, PyAny>,
    name: &str,
) -> PyResult<&'a Bound<'py, PyArray2<f32>>> {
    Ok(float32_array(x, name, 2)?.cast::<PyArray2<f32>>()?)
}

/// `x` as a 1-D float32 array, or a `ValueError` naming `name`, the dtype or the shape.
pub fn float32_vector<'a, 'py>(
    x: &'a Bound<'py, PyAny>,
    name: &str,
) -> PyResult<&'a Bound<'py, PyArray1<f32>>> {
    Ok(float32_array(x, name, 1)?.cast::<PyArray1<f32>>()?)
}

/// Writes `view` column by column (column-major) into the first values of `out` (grown if
/// needed; aligned, so the kernels' loads never split a cache line) and returns them. A
/// C-contiguous view is transposed in 16 x 16 tiles (reads and writes stay within a few cache
/// lines).
pub fn copy_column_major<'a>(view: &ArrayView2<'_, f32>, out: &'a mut AlignedVec) -> &'a [f32] {
    const TILE: usize = 16;
    let (rows, cols) = view.dim();
    out.grow(rows * cols);
    let out = &mut out[..rows * cols];
    if let Some(src) = view.as_slice() {
        for i0 in (0..rows).step_by(TILE) {
            for j0 in (0..cols).step_by(TILE) {
                for i in i0..(i0 + TILE).min(rows) {
                    let row = &src[i * cols..(i + 1) * cols];
                    for j in j0..(j0 + TILE).min(cols) {
                        out[j * rows + i] = row[j];
                    }
                }
            }
        }
    } else {
        for (column, out) in view.columns().into_iter().zip(out.chunks_exact_mut(rows)) {
            for (o, v) in out.iter_mut().zip(column) {
                *o = *v;
            }
        }
    }
    out
}
