//! The dictionary: `K` unit-norm atoms of dimension `n`, stored column-major (`n x K`, atom `i`
//! is the contiguous slice `[i * n, (i + 1) * n)`), and its initialisations (section 2.4).

use std::f64::consts::PI;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::aligned::AlignedVec;

use crate::SparseCode;
use crate::error::{DictionaryError, Result, SparseError};

/// Random 2-D Gabor initialisation (eqs. 3-6).
///
/// Each atom is `subfields` sub-fields of `side x side` pixels (row-major, one after the other),
/// and each sub-field is an independent random Gabor
/// `g(x, y) = exp(-(x'^2 + beta^2 y'^2) / (2 sigma^2)) cos(2 pi x' / lambda + psi)` (eq. 3) with
/// `x' = (x - x_c) cos theta + (y - y_c) sin theta`, `y' = -(x - x_c) sin theta + (y - y_c) cos theta`
/// (eqs. 5, 6). Pixel coordinates are 1-based (`x, y` in `1..=side`, as in the paper's MATLAB
/// code), so the paper's centre range `[8/3, 8]` is read in those coordinates. The whole atom is
/// then normalised to unit norm.
///
/// Ranges are `[min, max)` uniform draws. The [`Default`] is the paper's AEC layout: four 8 x 8
/// sub-fields (256 values: `[left_t, right_t, left_t-1, right_t-1]`), `lambda ~ U[8/3, 16]` px,
/// `theta ~ U[0, 180)` deg, `psi ~ U[0, 360)` deg, `x_c, y_c ~ U[8/3, 8]` px, `sigma = 2.5` px,
/// `beta = lambda / (0.8 * side)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaborInit {
    /// Independent sub-fields per atom (4 in AEC: two eyes x two time steps).
    pub subfields: usize,
    /// Side of a square sub-field in pixels (8 in AEC).
    pub side: usize,
    /// Wavelength `lambda` range in pixels.
    pub wavelength: (f32, f32),
    /// Orientation `theta` range in degrees.
    pub orientation_deg: (f32, f32),
    /// Phase `psi` range in degrees.
    pub phase_deg: (f32, f32),
    /// Centre `x_c` and `y_c` range in 1-based pixel coordinates.
    pub centre: (f32, f32),
    /// Envelope standard deviation `sigma` in pixels.
    pub sigma: f32,
    /// `beta = lambda / (aspect_factor * side)` (the paper: `0.8 * 8`).
    pub aspect_factor: f32,
}

impl Default for GaborInit {
    fn default() -> Self {
        Self {
            subfields: 4,
            side: 8,
            wavelength: (8.0 / 3.0, 16.0),
            orientation_deg: (0.0, 180.0),
            phase_deg: (0.0, 360.0),
            centre: (8.0 / 3.0, 8.0),
            sigma: 2.5,
            aspect_factor: 0.8,
        }
    }
}

impl GaborInit {
    /// Atom dimension `subfields * side^2`.
    pub fn dim(&self) -> usize {
        self.subfields * self.side * self.side
    }

    /// Checks the layout and the ranges.
    ///
    /// # Errors
    /// [`DictionaryError::EmptyGaborLayout`] for a zero layout, [`DictionaryError::InvalidGaborRange`]
    /// for a non-finite or reversed range, a non-positive wavelength, sigma or aspect factor.
    pub fn check(&self) -> std::result::Result<(), DictionaryError> {
        if self.subfields == 0 || self.side == 0 {
            return Err(DictionaryError::EmptyGaborLayout {
                subfields: self.subfields,
                side: self.side,
            });
        }
        let ranges = [
            ("wavelength", self.wavelength, true),
            ("orientation_deg", self.orientation_deg, false),
            ("phase_deg", self.phase_deg, false),
            ("centre", self.centre, false),
            ("sigma", (self.sigma, self.sigma), true),
            (
                "aspect_factor",
                (self.aspect_factor, self.aspect_factor),
                true,
            ),
        ];
        for (name, (min, max), positive) in ranges {
            if !min.is_finite() || !max.is_finite() || min > max || (positive && min <= 0.0) {
                return Err(DictionaryError::InvalidGaborRange { name, min, max });
            }
        }
        Ok(())
    }
}

/// How to initialise a dictionary (serde, for configuration files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DictionaryInit {
    /// Random Gabor sub-fields, the paper's default (eqs. 3-6).
    Gabor(GaborInit),
    /// Independent standard Gaussian white noise (the paper's control), normalised.
    WhiteNoise {
        /// Atom dimension `n`.
        dim: usize,
    },
}

/// Dictionary construction parameters: size and initialisation. The random stream is passed to
/// [`DictionaryParams::build`], so the caller decides how seeds are derived.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DictionaryParams {
    /// Number of atoms `K` (600 in the paper).
    pub n_atoms: usize,
    /// Initialisation.
    pub init: DictionaryInit,
}

impl Default for DictionaryParams {
    /// The paper's dictionary: 600 Gabor atoms of 256 values.
    fn default() -> Self {
        Self {
            n_atoms: 600,
            init: DictionaryInit::Gabor(GaborInit::default()),
        }
    }
}

impl DictionaryParams {
    /// Draws the dictionary from `rng` (deterministic for a seeded RNG).
    ///
    /// # Errors
    /// The errors of [`Dictionary::gabor`] and [`Dictionary::white_noise`].
    pub fn build<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
    ) -> std::result::Result<Dictionary, DictionaryError> {
        match &self.init {
            DictionaryInit::Gabor(g) => Dictionary::gabor(self.n_atoms, g, rng),
            DictionaryInit::WhiteNoise { dim } => Dictionary::white_noise(self.n_atoms, *dim, rng),
        }
    }
}

/// `K` unit-norm atoms of dimension `n`, column-major `n x K` `f32`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DictionaryRaw")]
pub struct Dictionary {
    dim: usize,
    n_atoms: usize,
    /// 64-byte aligned (serialised as a plain `Vec<f32>`).
    atoms: AlignedVec,
}

/// Unchecked serde form of [`Dictionary`] (validated on deserialisation).
#[derive(Deserialize)]
struct DictionaryRaw {
    dim: usize,
    n_atoms: usize,
    atoms: Vec<f32>,
}

impl TryFrom<DictionaryRaw> for Dictionary {
    type Error = DictionaryError;
    fn try_from(raw: DictionaryRaw) -> std::result::Result<Self, Self::Error> {
        // Stored atoms are used as they are (no renormalisation), so a checkpoint round-trips
        // bit-identically.
        check_shape(raw.dim, raw.n_atoms, raw.atoms.len())?;
        check_finite(&raw.atoms)?;
        Ok(Self {
            dim: raw.dim,
            n_atoms: raw.n_atoms,
            atoms: raw.atoms.into(),
        })
    }
}

fn check_shape(dim: usize, n_atoms: usize, len: usize) -> std::result::Result<(), DictionaryError> {
    if n_atoms == 0 {
        return Err(DictionaryError::ZeroAtoms);
    }
    if dim == 0 {
        return Err(DictionaryError::ZeroDimension);
    }
    let expected = dim
        .checked_mul(n_atoms)
        .ok_or(DictionaryError::LengthMismatch {
            expected: usize::MAX,
            actual: len,
        })?;
    if expected != len {
        return Err(DictionaryError::LengthMismatch {
            expected,
            actual: len,
        });
    }
    Ok(())
}

fn check_finite(data: &[f32]) -> std::result::Result<(), DictionaryError> {
    match data.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(DictionaryError::NonFinite { index }),
        None => Ok(()),
    }
}

/// Scales `atom` to unit norm (norm accumulated in f64).
fn normalise(atom: &mut [f32]) -> bool {
    let norm = atom
        .iter()
        .map(|&v| f64::from(v) * f64::from(v))
        .sum::<f64>()
        .sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return false;
    }
    let inv = (1.0 / norm) as f32;
    atom.iter_mut().for_each(|v| *v *= inv);
    true
}

/// One standard normal draw (Box-Muller; rand 0.10 has no normal distribution without rand_distr).
fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // u1 in (0, 1]: avoids ln(0).
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

impl Dictionary {
    /// Builds a dictionary from column-major atom data (`dim x n_atoms`, atom `i` contiguous),
    /// normalising every atom to unit norm.
    ///
    /// # Errors
    /// [`DictionaryError::ZeroAtoms`], [`DictionaryError::ZeroDimension`],
    /// [`DictionaryError::LengthMismatch`], [`DictionaryError::NonFinite`],
    /// [`DictionaryError::ZeroNormAtom`].
    pub fn from_column_major(
        dim: usize,
        n_atoms: usize,
        mut atoms: Vec<f32>,
    ) -> std::result::Result<Self, DictionaryError> {
        check_shape(dim, n_atoms, atoms.len())?;
        check_finite(&atoms)?;
        for (atom, data) in atoms.chunks_exact_mut(dim).enumerate() {
            if !normalise(data) {
                return Err(DictionaryError::ZeroNormAtom { atom });
            }
        }
        Ok(Self {
            dim,
            n_atoms,
            atoms: atoms.into(),
        })
    }

    /// `n_atoms` random Gabor atoms (eqs. 3-6, see [`GaborInit`]), unit norm, drawn from `rng`.
    ///
    /// # Errors
    /// [`DictionaryError::ZeroAtoms`] and the errors of [`GaborInit::check`].
    pub fn gabor<R: Rng + ?Sized>(
        n_atoms: usize,
        init: &GaborInit,
        rng: &mut R,
    ) -> std::result::Result<Self, DictionaryError> {
        init.check()?;
        if n_atoms == 0 {
            return Err(DictionaryError::ZeroAtoms);
        }
        let dim = init.dim();
        let side = init.side;
        let mut atoms = vec![0.0f32; dim * n_atoms];
        let uniform = |rng: &mut R, (lo, hi): (f32, f32)| -> f64 {
            let (lo, hi) = (f64::from(lo), f64::from(hi));
            lo + (hi - lo) * rng.random::<f64>()
        };
        for atom in atoms.chunks_exact_mut(dim) {
            // A draw whose sub-fields all vanish cannot be normalised: redraw (probability ~0;
            // the loop keeps the result a deterministic function of the stream).
            loop {
                for field in atom.chunks_exact_mut(side * side) {
                    let lambda = uniform(rng, init.wavelength);
                    let theta = uniform(rng, init.orientation_deg).to_radians();
                    let psi = uniform(rng, init.phase_deg).to_radians();
                    let xc = uniform(rng, init.centre);
                    let yc = uniform(rng, init.centre);
                    let sigma = f64::from(init.sigma);
                    let beta = lambda / (f64::from(init.aspect_factor) * side as f64);
                    let (sin_t, cos_t) = theta.sin_cos();
                    for (k, v) in field.iter_mut().enumerate() {
                        // Row-major; 1-based pixel coordinates.
                        let x = (k % side) as f64 + 1.0;
                        let y = (k / side) as f64 + 1.0;
                        let xp = (x - xc) * cos_t + (y - yc) * sin_t;
                        let yp = -(x - xc) * sin_t + (y - yc) * cos_t;
                        let env =
                            (-(xp * xp + beta * beta * yp * yp) / (2.0 * sigma * sigma)).exp();
                        *v = (env * (2.0 * PI * xp / lambda + psi).cos()) as f32;
                    }
                }
                if normalise(atom) {
                    break;
                }
            }
        }
        Ok(Self {
            dim,
            n_atoms,
            atoms: atoms.into(),
        })
    }

    /// `n_atoms` atoms of independent standard Gaussian white noise, unit norm, drawn from `rng`.
    ///
    /// # Errors
    /// [`DictionaryError::ZeroAtoms`], [`DictionaryError::ZeroDimension`].
    pub fn white_noise<R: Rng + ?Sized>(
        n_atoms: usize,
        dim: usize,
        rng: &mut R,
    ) -> std::result::Result<Self, DictionaryError> {
        check_shape(dim, n_atoms, dim.saturating_mul(n_atoms))?;
        let mut atoms = vec![0.0f32; dim * n_atoms];
        for atom in atoms.chunks_exact_mut(dim) {
            loop {
                atom.iter_mut()
                    .for_each(|v| *v = standard_normal(rng) as f32);
                if normalise(atom) {
                    break;
                }
            }
        }
        Ok(Self {
            dim,
            n_atoms,
            atoms: atoms.into(),
        })
    }

    /// Atom dimension `n`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of atoms `K`.
    pub fn n_atoms(&self) -> usize {
        self.n_atoms
    }

    /// Atom `i` (`n` values). Panics if `i >= K`, like slice indexing.
    pub fn atom(&self, i: usize) -> &[f32] {
        &self.atoms[i * self.dim..(i + 1) * self.dim]
    }

    /// All atoms, column-major `n x K`.
    pub fn as_slice(&self) -> &[f32] {
        &self.atoms
    }

    /// Mutable atoms for the coder, which keeps the Gram matrix consistent.
    pub(crate) fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.atoms
    }

    /// Reconstructs the patches `p^_j = sum_i kappa_i^j phi_i` (eq. 1) of `code` into `out`
    /// (`n x P` column-major).
    ///
    /// # Errors
    /// [`SparseError::OutputLengthMismatch`] if `out.len() != n * P`,
    /// [`SparseError::CodeMismatch`] if the code uses an atom this dictionary does not have.
    pub fn reconstruct(&self, code: &SparseCode, out: &mut [f32]) -> Result<()> {
        let expected = self.dim * code.n_patches();
        if out.len() != expected {
            return Err(SparseError::OutputLengthMismatch {
                expected,
                actual: out.len(),
            });
        }
        for (j, col) in out.chunks_exact_mut(self.dim).enumerate() {
            col.fill(0.0);
            let (atoms, coefs) = code.patch(j);
            for (&a, &k) in atoms.iter().zip(coefs) {
                if a >= self.n_atoms {
                    return Err(SparseError::CodeMismatch {
                        atom: a,
                        n_atoms: self.n_atoms,
                    });
                }
                for (o, &d) in col.iter_mut().zip(self.atom(a)) {
                    *o += k * d;
                }
            }
        }
        Ok(())
    }
}
