//! `aec.SparseCoder`: `aec_sparse::SparseCoder` on NumPy arrays (section 2.4, eqs. 1, 2, 7).

use std::path::PathBuf;

use aec_experiment::checkpoint;
use aec_sparse::{
    AlignedVec, Dictionary, DictionaryLearner, EncodeInfo, Encoder, GaborInit, SparseCoder,
    SparseCoderParams,
};
use numpy::ndarray::ArrayView2;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::arrays::{copy_column_major, float32_matrix};
use crate::error::value_error;

/// A sparse coder: matching pursuit with `atoms_per_patch` atoms per patch over a dictionary of
/// `n_atoms` unit-norm atoms of `patch_dim` values, learned by eq. 7.
///
/// Patches are the columns of a float32 array of shape `(patch_dim, n_patches)` (as the NumPy
/// reference `mp_numpy.py` holds them); Fortran order (`patches.T` of a `(n_patches,
/// patch_dim)` C array) is read without a copy, any other layout is copied once.
#[pyclass(module = "aec._aec", name = "SparseCoder")]
pub struct PySparseCoder {
    coder: SparseCoder,
    /// The last input in column-major order, when it had to be copied (reused: no allocation
    /// after the first batch of the largest size).
    input: AlignedVec,
}

fn gabor_layout(patch_dim: usize, side: usize) -> PyResult<GaborInit> {
    let area = side * side;
    if side == 0 || !patch_dim.is_multiple_of(area) || patch_dim == 0 {
        return Err(PyValueError::new_err(format!(
            "patch_dim {patch_dim} is not a whole number of {side} x {side} Gabor sub-fields \
             (init='gabor' needs patch_dim = k * gabor_side^2; use init='white_noise' or pass \
             a dictionary)"
        )));
    }
    Ok(GaborInit {
        subfields: patch_dim / area,
        side,
        ..GaborInit::default()
    })
}

impl PySparseCoder {
    /// The patches of `x` as a column-major slice: borrowed if `x` is Fortran-ordered, else
    /// copied into `self.input`.
    fn encode_array(&mut self, x: &Bound<'_, PyAny>) -> PyResult<EncodeInfo> {
        let array = float32_matrix(x, "x")?;
        let dim = self.coder.patch_dim();
        let shape = array.shape();
        if shape[0] != dim {
            return Err(PyValueError::new_err(format!(
                "x has shape ({}, {}): its first axis must be the patch dimension {dim} \
                 (patches are columns: pass patches.T for an (n_patches, {dim}) array)",
                shape[0], shape[1]
            )));
        }
        let n_patches = shape[1];
        if n_patches == 0 {
            return Err(PyValueError::new_err("x holds no patches (shape[1] == 0)"));
        }
        let readonly = array.readonly();
        let info = if array.is_fortran_contiguous() {
            let data = readonly.as_slice().map_err(value_error)?;
            self.coder.encode(data, n_patches)
        } else {
            let data = copy_column_major(&readonly.as_array(), &mut self.input);
            self.coder.encode(data, n_patches)
        };
        info.map_err(value_error)
    }

    fn encoding<'py>(&self, py: Python<'py>, info: &EncodeInfo) -> PyResult<Bound<'py, PyDict>> {
        let code = self.coder.code();
        let (p, l) = (code.n_patches(), code.atoms_per_patch());
        let mut indices = vec![-1i64; p * l];
        let mut coefficients = vec![0.0f32; p * l];
        for j in 0..p {
            let (atoms, coefs) = code.patch(j);
            for (k, (&atom, &coef)) in atoms.iter().zip(coefs).enumerate() {
                indices[j * l + k] = atom as i64;
                coefficients[j * l + k] = coef;
            }
        }
        let dim = self.coder.patch_dim();
        // The residual is column-major dim x P: a (P, dim) C array, handed out transposed.
        let residual = PyArray1::from_slice(py, self.coder.residual())
            .reshape([p, dim])?
            .getattr("T")?;
        let out = PyDict::new(py);
        out.set_item("indices", PyArray1::from_vec(py, indices).reshape([p, l])?)?;
        out.set_item(
            "coefficients",
            PyArray1::from_vec(py, coefficients).reshape([p, l])?,
        )?;
        out.set_item("residual", residual)?;
        out.set_item("error", info.reconstruction_error)?;
        out.set_item("residual_energy", info.residual_energy)?;
        out.set_item("input_energy", info.input_energy)?;
        Ok(out)
    }
}

#[pymethods]
impl PySparseCoder {
    /// `init` is `"gabor"` (the paper's random Gabor sub-fields, eqs. 3-6, of `gabor_side` px;
    /// `patch_dim` must be a whole number of them), `"white_noise"` (the paper's control), or a
    /// float32 array `(patch_dim, n_atoms)` of atoms (normalised to unit norm). The random
    /// initialisations draw from `ChaCha8Rng::seed_from_u64(seed)`, as a Rust caller would.
    #[new]
    #[pyo3(signature = (n_atoms=600, patch_dim=256, atoms_per_patch=10, learning_rate=0.5, init=None, seed=0, gram_refresh_interval=None, gabor_side=8))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_atoms: usize,
        patch_dim: usize,
        atoms_per_patch: usize,
        learning_rate: f32,
        init: Option<&Bound<'_, PyAny>>,
        seed: u64,
        gram_refresh_interval: Option<usize>,
        gabor_side: usize,
    ) -> PyResult<Self> {
        let mut params = SparseCoderParams::new()
            .atoms_per_patch(atoms_per_patch)
            .learning_rate(learning_rate);
        if let Some(steps) = gram_refresh_interval {
            params = params.gram_refresh_interval(steps);
        }
        let params = params.check().map_err(value_error)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let kind = match init {
            None => Some("gabor".to_owned()),
            Some(value) => value.extract::<String>().ok(),
        };
        let dictionary = match (kind.as_deref(), init) {
            (Some("gabor"), _) => {
                Dictionary::gabor(n_atoms, &gabor_layout(patch_dim, gabor_side)?, &mut rng)
            }
            (Some("white_noise"), _) => Dictionary::white_noise(n_atoms, patch_dim, &mut rng),
            (Some(other), _) => {
                return Err(PyValueError::new_err(format!(
                    "init {other:?} is not 'gabor', 'white_noise' or an array of atoms"
                )));
            }
            (None, Some(atoms)) => {
                let array = float32_matrix(atoms, "init")?;
                let shape = array.shape().to_vec();
                if shape != [patch_dim, n_atoms] {
                    return Err(PyValueError::new_err(format!(
                        "init has shape ({}, {}), expected (patch_dim, n_atoms) = ({patch_dim}, \
                         {n_atoms})",
                        shape[0], shape[1]
                    )));
                }
                let mut data = AlignedVec::default();
                let atoms = copy_column_major(&array.readonly().as_array(), &mut data).to_vec();
                Dictionary::from_column_major(patch_dim, n_atoms, atoms)
            }
            (None, None) => unreachable!("no init is 'gabor'"),
        }
        .map_err(value_error)?;
        let coder = SparseCoder::new(dictionary, &params).map_err(value_error)?;
        Ok(Self {
            coder,
            input: AlignedVec::default(),
        })
    }

    /// Encodes the patches (columns) of `x` by matching pursuit (eq. 1). Returns a dict:
    /// `indices` (int64, `(n_patches, atoms_per_patch)`, the distinct atoms of each patch in
    /// the order chosen, -1 past the last), `coefficients` (float32, same shape, 0 past the
    /// last), `residual` (float32, `(patch_dim, n_patches)`), `error` (`E_S`, eq. 2),
    /// `residual_energy` and `input_energy`.
    fn encode<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let info = self.encode_array(x)?;
        self.encoding(py, &info)
    }

    /// One dictionary-learning step (eq. 7) from the batch of the last `encode`. Returns a
    /// dict with `atoms_updated` and `gram_refreshed`.
    fn learn<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let info = self.coder.learn().map_err(value_error)?;
        let out = PyDict::new(py);
        out.set_item("atoms_updated", info.atoms_updated)?;
        out.set_item("gram_refreshed", info.gram_refreshed)?;
        Ok(out)
    }

    /// `encode(x)` then `learn()`: one training step of section 2.4. Returns the encoding
    /// (its `error` is the error before the update, the AEC reward's source).
    fn encode_and_learn<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let info = self.encode_array(x)?;
        let out = self.encoding(py, &info)?;
        self.coder.learn().map_err(value_error)?;
        Ok(out)
    }

    /// The state features of the last batch: per atom the mean squared coefficient (float32,
    /// `(n_atoms,)`).
    fn features<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let mut out = vec![0.0f32; self.coder.n_features()];
        self.coder.features(&mut out).map_err(value_error)?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// The dictionary, `(patch_dim, n_atoms)` float32, atoms as columns: a read-only view of
    /// the coder's memory (it changes when the coder learns; copy it to keep a snapshot).
    #[getter]
    fn dictionary<'py>(this: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (ptr, dim, k) = {
            let coder = &this.borrow().coder;
            let d = coder.dictionary();
            (d.as_slice().as_ptr(), d.dim(), d.n_atoms())
        };
        // SAFETY: `ptr` points at the dictionary's `k * dim` floats, a buffer this object owns
        // and never reallocates (learning changes the atoms in place; no method replaces the
        // coder), and `container` keeps this object alive as long as the array lives.
        let view = unsafe { ArrayView2::from_shape_ptr((k, dim), ptr) }.reversed_axes();
        // SAFETY: as above; NumPy only reads through it (the array is made read-only).
        let array = unsafe { PyArray2::borrow_from_array(&view, this.into_any()) };
        array.call_method1("setflags", (false,))?;
        Ok(array)
    }

    /// Atoms `K`.
    #[getter]
    fn n_atoms(&self) -> usize {
        self.coder.dictionary().n_atoms()
    }

    /// Patch dimension `n`.
    #[getter]
    fn patch_dim(&self) -> usize {
        self.coder.patch_dim()
    }

    /// Pursuit steps per patch `L`.
    #[getter]
    fn atoms_per_patch(&self) -> usize {
        self.coder.params().atoms_per_patch()
    }

    /// The learning rate `eta` of eq. 7.
    #[getter]
    fn learning_rate(&self) -> f32 {
        self.coder.params().learning_rate()
    }

    /// Writes the coder (dictionary, Gram matrix, refresh counter) to `path` in the checkpoint
    /// format (versioned, checksummed, atomic): `SparseCoder.load(path)` continues bit for bit.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        checkpoint::save(&path, &self.coder).map_err(value_error)
    }

    /// Reads a coder written by `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let coder = checkpoint::load(&path).map_err(value_error)?;
        Ok(Self {
            coder,
            input: AlignedVec::default(),
        })
    }

    /// The coder as checkpoint bytes (what `save` writes).
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes =
            checkpoint::to_bytes(&self.coder, "SparseCoder".as_ref()).map_err(value_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A coder from `to_bytes`.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let coder =
            checkpoint::from_bytes(data, "SparseCoder bytes".as_ref()).map_err(value_error)?;
        Ok(Self {
            coder,
            input: AlignedVec::default(),
        })
    }

    fn __reduce__<'py>(
        this: Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let py = this.py();
        let bytes = this.borrow().to_bytes(py)?;
        let from_bytes = this.get_type().getattr("from_bytes")?;
        Ok((from_bytes, (bytes,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "SparseCoder(n_atoms={}, patch_dim={}, atoms_per_patch={}, learning_rate={})",
            self.n_atoms(),
            self.patch_dim(),
            self.atoms_per_patch(),
            self.learning_rate()
        )
    }
}
