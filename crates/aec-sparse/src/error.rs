//! Typed errors of the crate (linfa style: one params error per checked params type, one crate
//! error with `#[from]` conversions, and a crate [`Result`] alias).

use thiserror::Error;

/// A [`crate::SparseCoderParams`] value that [`crate::SparseCoderParams::check`] rejected.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SparseCoderParamsError {
    /// Matching pursuit needs at least one atom per patch.
    #[error("atoms_per_patch must be at least 1, got 0")]
    ZeroAtomsPerPatch,
    /// The learning rate of eq. 7 must be finite and positive.
    #[error("learning_rate must be finite and > 0, got {0}")]
    InvalidLearningRate(f32),
    /// The exact Gram refresh interval counts learning steps and must be at least 1.
    #[error("gram_refresh_interval must be at least 1, got 0")]
    ZeroGramRefreshInterval,
}

/// A dictionary (or its initialisation parameters) that cannot be built.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DictionaryError {
    /// A dictionary needs at least one atom.
    #[error("a dictionary needs at least one atom, got 0")]
    ZeroAtoms,
    /// Atoms need at least one dimension.
    #[error("atom dimension must be at least 1, got 0")]
    ZeroDimension,
    /// The atom data does not hold `dim * n_atoms` values.
    #[error("atom data has {actual} values, expected dim * n_atoms = {expected}")]
    LengthMismatch {
        /// `dim * n_atoms`.
        expected: usize,
        /// Length of the given data.
        actual: usize,
    },
    /// The atom data holds a NaN or an infinity.
    #[error("atom data value {index} is not finite")]
    NonFinite {
        /// Index of the first non-finite value.
        index: usize,
    },
    /// An atom has zero norm, so it cannot be normalised.
    #[error("atom {atom} has zero norm and cannot be normalised")]
    ZeroNormAtom {
        /// Index of the atom.
        atom: usize,
    },
    /// A Gabor layout with zero sub-fields or a zero side length.
    #[error(
        "Gabor layout needs subfields >= 1 and side >= 1, got subfields = {subfields}, side = {side}"
    )]
    EmptyGaborLayout {
        /// Sub-fields per atom.
        subfields: usize,
        /// Side length of a sub-field in pixels.
        side: usize,
    },
    /// A Gabor parameter range or constant that is not finite, reversed or not positive where it
    /// must be.
    #[error("Gabor parameter `{name}` has an invalid range [{min}, {max}]")]
    InvalidGaborRange {
        /// Name of the parameter (`wavelength`, `orientation_deg`, ...).
        name: &'static str,
        /// Lower end (or the constant).
        min: f32,
        /// Upper end (or the constant).
        max: f32,
    },
}

/// Errors of encoding and learning.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SparseError {
    /// Invalid coder parameters.
    #[error(transparent)]
    Params(#[from] SparseCoderParamsError),
    /// Invalid dictionary.
    #[error(transparent)]
    Dictionary(#[from] DictionaryError),
    /// More atoms per patch than the dictionary holds.
    #[error("atoms_per_patch = {atoms_per_patch} exceeds the dictionary size K = {n_atoms}")]
    TooManyAtoms {
        /// Requested atoms per patch.
        atoms_per_patch: usize,
        /// Atoms in the dictionary.
        n_atoms: usize,
    },
    /// A batch with no patches.
    #[error("a batch needs at least one patch, got 0")]
    ZeroPatches,
    /// The patch buffer does not hold `dim * n_patches` values.
    #[error("patch buffer has {actual} values, expected dim * n_patches = {expected}")]
    PatchLengthMismatch {
        /// `dim * n_patches`.
        expected: usize,
        /// Length of the given buffer.
        actual: usize,
    },
    /// The patch buffer holds a NaN or an infinity.
    #[error("patch value {index} is not finite")]
    NonFiniteInput {
        /// Index of the first non-finite value in the patch buffer.
        index: usize,
    },
    /// An output buffer of the wrong length.
    #[error("output buffer has {actual} values, expected {expected}")]
    OutputLengthMismatch {
        /// Required length.
        expected: usize,
        /// Length of the given buffer.
        actual: usize,
    },
    /// A sparse code that does not belong to this dictionary (an atom index out of range).
    #[error("sparse code refers to atom {atom}, but the dictionary has {n_atoms} atoms")]
    CodeMismatch {
        /// Offending atom index.
        atom: usize,
        /// Atoms in the dictionary.
        n_atoms: usize,
    },
    /// `learn` was called without a fresh `encode` (none yet, or its batch was already learned).
    #[error("learn needs a batch encoded with the current dictionary: call encode first")]
    NoEncodedBatch,
    /// An atom's norm became zero or non-finite during learning (e.g. huge unnormalised input).
    /// The dictionary is then partially updated: restore it from a checkpoint.
    #[error("atom {atom} became degenerate (norm zero or not finite) during learning")]
    DegenerateAtom {
        /// Index of the atom.
        atom: usize,
    },
    /// A deserialised coder whose parts do not fit together.
    #[error("inconsistent coder state: {0}")]
    InconsistentState(&'static str),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, SparseError>;
