//! Checked NumPy inputs: the dtype, the number of axes and the layout, each wrong one a
//! `ValueError` that names the argument.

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

/// Writes `view` column by column (column-major) into `out`, reusing its allocation.
pub fn copy_column_major(view: &ArrayView2<'_, f32>, out: &mut Vec<f32>) {
    out.clear();
    out.reserve(view.len());
    for column in view.columns() {
        out.extend(column.iter().copied());
    }
}
