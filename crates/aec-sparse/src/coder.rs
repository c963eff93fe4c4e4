//! The sparse coder: batched matching pursuit with the Gram-matrix update (section 2.4, eqs. 1-2),
//! dictionary learning (eq. 7) with an exact incremental Gram update, and the state features.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::aligned::AlignedVec;
use crate::dictionary::Dictionary;
use crate::error::{Result, SparseCoderParamsError, SparseError};
use crate::simd::{ByAtom, Kernels, PANEL};

/// Parameters of [`SparseCoder`], checked by [`SparseCoderParams::check`] into
/// [`SparseCoderValidParams`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SparseCoderParams {
    /// Matching-pursuit iterations per patch (the paper: 10). An atom may be picked more than
    /// once; its coefficients then add up, so a patch has at most this many distinct atoms.
    pub atoms_per_patch: usize,
    /// Learning rate `eta` of eq. 7 (the paper: 0.5).
    pub learning_rate: f32,
    /// Every this many learning steps the Gram matrix `G = D^T D` is recomputed exactly; in
    /// between it is updated incrementally (exact in exact arithmetic, so only rounding drifts).
    /// `1` recomputes every step.
    pub gram_refresh_interval: usize,
}

impl Default for SparseCoderParams {
    /// The paper's values (10 atoms, `eta = 0.5`) and a Gram refresh every 1000 steps.
    fn default() -> Self {
        Self {
            atoms_per_patch: 10,
            learning_rate: 0.5,
            gram_refresh_interval: 1000,
        }
    }
}

impl SparseCoderParams {
    /// The defaults (see [`Default`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets [`Self::atoms_per_patch`].
    pub fn atoms_per_patch(mut self, n: usize) -> Self {
        self.atoms_per_patch = n;
        self
    }

    /// Sets [`Self::learning_rate`].
    pub fn learning_rate(mut self, eta: f32) -> Self {
        self.learning_rate = eta;
        self
    }

    /// Sets [`Self::gram_refresh_interval`].
    pub fn gram_refresh_interval(mut self, steps: usize) -> Self {
        self.gram_refresh_interval = steps;
        self
    }

    /// Checks the values.
    ///
    /// # Errors
    /// [`SparseCoderParamsError`] naming the bad value.
    pub fn check(&self) -> std::result::Result<SparseCoderValidParams, SparseCoderParamsError> {
        if self.atoms_per_patch == 0 {
            return Err(SparseCoderParamsError::ZeroAtomsPerPatch);
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(SparseCoderParamsError::InvalidLearningRate(
                self.learning_rate,
            ));
        }
        if self.gram_refresh_interval == 0 {
            return Err(SparseCoderParamsError::ZeroGramRefreshInterval);
        }
        Ok(SparseCoderValidParams(self.clone()))
    }
}

/// Checked [`SparseCoderParams`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SparseCoderParams", into = "SparseCoderParams")]
pub struct SparseCoderValidParams(SparseCoderParams);

impl TryFrom<SparseCoderParams> for SparseCoderValidParams {
    type Error = SparseCoderParamsError;
    fn try_from(p: SparseCoderParams) -> std::result::Result<Self, Self::Error> {
        p.check()
    }
}

impl From<SparseCoderValidParams> for SparseCoderParams {
    fn from(p: SparseCoderValidParams) -> Self {
        p.0
    }
}

impl SparseCoderValidParams {
    /// Matching-pursuit iterations per patch.
    pub fn atoms_per_patch(&self) -> usize {
        self.0.atoms_per_patch
    }
    /// Learning rate `eta` (eq. 7).
    pub fn learning_rate(&self) -> f32 {
        self.0.learning_rate
    }
    /// Learning steps between exact Gram recomputations.
    pub fn gram_refresh_interval(&self) -> usize {
        self.0.gram_refresh_interval
    }
}

/// The sparse code of a batch: per patch the distinct chosen atoms and their coefficients
/// `kappa_i^j` (eq. 1), in the order the pursuit first chose them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SparseCode {
    atoms_per_patch: usize,
    n_patches: usize,
    counts: Vec<usize>,
    atoms: Vec<usize>,
    coefs: Vec<f32>,
}

impl SparseCode {
    /// Patches in the batch `P`.
    pub fn n_patches(&self) -> usize {
        self.n_patches
    }

    /// Pursuit iterations per patch (an upper bound on the distinct atoms of a patch).
    pub fn atoms_per_patch(&self) -> usize {
        self.atoms_per_patch
    }

    /// Atom indices and coefficients of patch `j` (same length). Panics if `j >= P`.
    pub fn patch(&self, j: usize) -> (&[usize], &[f32]) {
        assert!(
            j < self.n_patches,
            "patch {j} out of range (P = {})",
            self.n_patches
        );
        let s = j * self.atoms_per_patch;
        let e = s + self.counts[j];
        (&self.atoms[s..e], &self.coefs[s..e])
    }

    /// Per atom, the mean over patches of the squared coefficient `(1/P) sum_j (kappa_i^j)^2`:
    /// the state features of section 2.4 (complex-cell-like pooling). Writes `K` values.
    ///
    /// # Errors
    /// [`SparseError::CodeMismatch`] if the code uses an atom index `>= out.len()`.
    pub fn mean_squared_coefficients(&self, out: &mut [f32]) -> Result<()> {
        out.fill(0.0);
        if self.n_patches == 0 {
            return Ok(());
        }
        for j in 0..self.n_patches {
            let (atoms, coefs) = self.patch(j);
            for (&a, &k) in atoms.iter().zip(coefs) {
                let n_atoms = out.len();
                let slot = out
                    .get_mut(a)
                    .ok_or(SparseError::CodeMismatch { atom: a, n_atoms })?;
                *slot += k * k;
            }
        }
        let inv = 1.0 / self.n_patches as f32;
        out.iter_mut().for_each(|v| *v *= inv);
        Ok(())
    }

    fn reset(&mut self, atoms_per_patch: usize, n_patches: usize) {
        self.atoms_per_patch = atoms_per_patch;
        self.n_patches = n_patches;
        let slots = atoms_per_patch * n_patches;
        self.counts.clear();
        self.counts.resize(n_patches, 0);
        if self.atoms.len() < slots {
            self.atoms.resize(slots, 0);
            self.coefs.resize(slots, 0.0);
        }
    }

    /// Adds `c` to atom `a`'s coefficient in patch `j` (a repeated pick accumulates).
    #[inline]
    fn add(&mut self, j: usize, a: usize, c: f32) {
        let s = j * self.atoms_per_patch;
        let n = self.counts[j];
        for t in s..s + n {
            if self.atoms[t] == a {
                self.coefs[t] += c;
                return;
            }
        }
        self.atoms[s + n] = a;
        self.coefs[s + n] = c;
        self.counts[j] = n + 1;
    }
}

/// What [`SparseCoder::encode`] measured on the batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EncodeInfo {
    /// Patches in the batch.
    pub n_patches: usize,
    /// `E_S = sum_j ||p_j - p^_j||^2 / ||p_j||^2` (eq. 2), from the explicit residual; a
    /// zero-norm patch contributes 0.
    pub reconstruction_error: f32,
    /// `sum_j ||p_j - p^_j||^2`.
    pub residual_energy: f32,
    /// `sum_j ||p_j||^2`.
    pub input_energy: f32,
}

/// What [`SparseCoder::learn`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnInfo {
    /// Distinct atoms changed by this step.
    pub atoms_updated: usize,
    /// Whether the Gram matrix was recomputed exactly in this step (else updated incrementally).
    pub gram_refreshed: bool,
}

/// Encodes a batch of patches (any patch data: `dim x P` column-major `f32`).
pub trait Encoder {
    /// Patch dimension `n` this encoder accepts.
    fn patch_dim(&self) -> usize;

    /// Encodes `n_patches` patches (column-major, `patch_dim() * n_patches` values).
    ///
    /// ```
    /// use aec_sparse::{Dictionary, Encoder, SparseCoder, SparseCoderParams};
    /// use rand::SeedableRng;
    ///
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    /// // 32 white-noise atoms of 16 values; 2 atoms per patch.
    /// let dictionary = Dictionary::white_noise(32, 16, &mut rng)?;
    /// let mut coder = SparseCoder::new(dictionary, &SparseCoderParams::new().atoms_per_patch(2).check()?)?;
    /// // Two patches: atom 5 itself, and 0.5 atom 3 - 2 atom 9.
    /// let d = coder.dictionary();
    /// let mut patches: Vec<f32> = d.atom(5).to_vec();
    /// patches.extend(d.atom(3).iter().zip(d.atom(9)).map(|(a, b)| 0.5 * a - 2.0 * b));
    /// let info = coder.encode(&patches, 2)?;
    /// assert_eq!(info.n_patches, 2);
    /// // The first patch is atom 5 exactly; the second is mostly -2 x atom 9.
    /// let (atoms, coefs) = coder.code().patch(0);
    /// assert_eq!(atoms[0], 5);
    /// assert!((coefs[0] - 1.0).abs() < 1e-5);
    /// let (atoms, coefs) = coder.code().patch(1);
    /// assert_eq!(atoms[0], 9);
    /// assert!(coefs[0] < -1.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// Mismatched lengths, an empty batch, non-finite input.
    fn encode(&mut self, patches: &[f32], n_patches: usize) -> Result<EncodeInfo>;

    /// The sparse code of the last encoded batch.
    fn code(&self) -> &SparseCode;

    /// Size of the feature vector of [`Encoder::features`].
    fn n_features(&self) -> usize;

    /// State features of the last batch: per atom the mean squared coefficient.
    ///
    /// # Errors
    /// [`SparseError::OutputLengthMismatch`] if `out.len() != n_features()`.
    fn features(&self, out: &mut [f32]) -> Result<()> {
        if out.len() != self.n_features() {
            return Err(SparseError::OutputLengthMismatch {
                expected: self.n_features(),
                actual: out.len(),
            });
        }
        self.code().mean_squared_coefficients(out)
    }
}

/// Learns the dictionary from the last encoded batch.
pub trait DictionaryLearner: Encoder {
    /// One learning step from the batch of the last [`Encoder::encode`].
    ///
    /// # Errors
    /// [`SparseError::NoEncodedBatch`] without a fresh encode.
    fn learn(&mut self) -> Result<LearnInfo>;

    /// Encode then learn: one full sparse-coding step. Returns the encode info (the error
    /// before the update, as the reward of the step).
    ///
    /// # Errors
    /// The errors of [`Encoder::encode`] and [`DictionaryLearner::learn`].
    fn encode_and_learn(&mut self, patches: &[f32], n_patches: usize) -> Result<EncodeInfo> {
        let info = self.encode(patches, n_patches)?;
        self.learn()?;
        Ok(info)
    }
}

/// Workspaces (not persisted: rebuilt on the first encode after deserialisation).
#[derive(Clone, Debug, Default)]
struct Workspace {
    isa: Kernels,
    /// `C = D^T X` (K x P, column stride [`corr_stride`]: every column starts on a cache line),
    /// after the pursuit `D^T R`, in `learn` overwritten by `E = (eta/P) C + (eta/P)^2 / 2 V^T`.
    corr: AlignedVec,
    /// Residual `R` (n x P). These four buffers are 64-byte aligned (`Vec<f32>` is only 16-byte
    /// aligned; split cache-line loads made `W = R^T R` ~25 % slower).
    residual: AlignedVec,
    /// `W = R^T R` (P x P).
    rtr: AlignedVec,
    /// 16 columns of `V = W Coef^T` (P x K) at a time (16 x P).
    v: AlignedVec,
    /// One panel of [`PANEL`] atoms packed for [`Kernels::corr`] (`PANEL x n`).
    panel: AlignedVec,
    /// Per-atom weights of the Gram update's second pass (1/2 for unused atoms).
    weight: Vec<f32>,
    /// Per-atom normalisation factors.
    scale: Vec<f32>,
    /// The code transposed (by atom, CSR): entries `(patch, kappa)` of atom `a` are
    /// `by_atom[atom_start[a]..atom_start[a + 1]]`.
    atom_start: Vec<usize>,
    by_atom: Vec<(usize, f32)>,
    code: SparseCode,
    /// Whether `code`/`corr`/`residual` hold a batch not yet learned from.
    fresh: bool,
}

/// Sparse coder (section 2.4): owns the dictionary, its Gram matrix and all workspaces.
///
/// `encode` runs the batched matching pursuit with the Gram trick; `learn` applies eq. 7 and keeps
/// `G = D^T D` right incrementally, with an exact recomputation every
/// [`SparseCoderParams::gram_refresh_interval`] steps. After a warm-up encode at the largest batch
/// size, neither allocates.
///
/// Serialisation persists the parameters, the dictionary, the incrementally updated Gram matrix and
/// the refresh counter, so a run resumed from a checkpoint is bit-identical to an uninterrupted one.
/// The last batch's code is not persisted (checkpoint after `learn`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "SparseCoderState")]
pub struct SparseCoder {
    params: SparseCoderValidParams,
    dictionary: Dictionary,
    /// `G = D^T D`, K x K (padded columns; serialised as the plain K x K `Vec<f32>`).
    gram: Gram,
    /// Incremental Gram updates since the last exact one.
    steps_since_refresh: usize,
    #[serde(skip)]
    par: ParSetting,
    #[serde(skip)]
    ws: Workspace,
}

/// `faer::Par` wrapper with a `Default` (sequential), since `Par` itself is not serde.
#[derive(Clone, Copy, Debug)]
struct ParSetting(Par);

impl Default for ParSetting {
    fn default() -> Self {
        ParSetting(Par::Seq)
    }
}

#[derive(Deserialize)]
struct SparseCoderState {
    params: SparseCoderValidParams,
    dictionary: Dictionary,
    gram: Vec<f32>,
    steps_since_refresh: usize,
}

impl TryFrom<SparseCoderState> for SparseCoder {
    type Error = SparseError;
    fn try_from(s: SparseCoderState) -> Result<Self> {
        let k = s.dictionary.n_atoms();
        if s.params.atoms_per_patch() > k {
            return Err(SparseError::TooManyAtoms {
                atoms_per_patch: s.params.atoms_per_patch(),
                n_atoms: k,
            });
        }
        if s.gram.len() != k * k {
            return Err(SparseError::InconsistentState("Gram matrix is not K x K"));
        }
        if s.gram.iter().any(|v| !v.is_finite()) {
            return Err(SparseError::InconsistentState("Gram matrix is not finite"));
        }
        if s.steps_since_refresh >= s.params.gram_refresh_interval() {
            return Err(SparseError::InconsistentState(
                "Gram refresh counter beyond the interval",
            ));
        }
        Ok(Self {
            params: s.params,
            dictionary: s.dictionary,
            gram: Gram::from_compact(k, &s.gram),
            steps_since_refresh: s.steps_since_refresh,
            par: ParSetting::default(),
            ws: Workspace::default(),
        })
    }
}

fn col_major(data: &[f32], nrows: usize, ncols: usize) -> MatRef<'_, f32> {
    MatRef::from_column_major_slice(&data[..nrows * ncols], nrows, ncols)
}

/// Largest `(eta / P) max |kappa|` for which `learn` updates the Gram matrix incrementally; above
/// it the Gram matrix is recomputed exactly. Measured: at `(eta / P) |kappa| = 4.4` (eta = 4.5,
/// P = 1) the incremental error grew about eightfold per step (1e-6 to 6e-4 in five steps);
/// paper steps have `(eta / P) |kappa| <= 0.02`, and one step at 0.4-0.8 (eta = 20, P = 49) is
/// still exact to 2e-6 but at 0.8 (eta = 3.3, P = 4) five steps drift past 1e-4.
const INCREMENTAL_GRAM_LIMIT: f32 = 0.1;

/// `G = D^T D` (K x K) with column stride [`corr_stride`] in a 64-byte aligned buffer, so every
/// column starts on a cache line (the pursuit's Gram columns, both passes of the update); the
/// padding rows are never read. The compact K x K copy for [`SparseCoder::gram`] and serde is
/// made on demand.
#[derive(Clone, Debug)]
struct Gram {
    k: usize,
    ld: usize,
    data: AlignedVec,
    compact: std::sync::OnceLock<Vec<f32>>,
}

impl Gram {
    fn zeros(k: usize) -> Self {
        let ld = corr_stride(k);
        Self {
            k,
            ld,
            data: AlignedVec::zeros(ld * k),
            compact: std::sync::OnceLock::new(),
        }
    }

    /// From the compact K x K column-major values.
    fn from_compact(k: usize, g: &[f32]) -> Self {
        let mut gram = Self::zeros(k);
        let ld = gram.ld;
        for (dst, src) in gram.data.chunks_exact_mut(ld).zip(g.chunks_exact(k)) {
            dst[..k].copy_from_slice(src);
        }
        gram
    }

    /// The padded values for writing (drops the compact copy).
    fn data_mut(&mut self) -> &mut [f32] {
        self.compact.take();
        &mut self.data
    }

    fn compact(&self) -> &[f32] {
        self.compact.get_or_init(|| {
            let (k, ld) = (self.k, self.ld);
            (0..k)
                .flat_map(|c| self.data[c * ld..c * ld + k].iter().copied())
                .collect()
        })
    }
}

impl Serialize for Gram {
    /// As the compact K x K `Vec<f32>` (the checkpoint format does not change).
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let (k, ld) = (self.k, self.ld);
        let mut seq = serializer.serialize_seq(Some(k * k))?;
        for c in 0..k {
            for v in &self.data[c * ld..c * ld + k] {
                seq.serialize_element(v)?;
            }
        }
        seq.end()
    }
}

/// Column stride of `C`/`E` and `G` for `K` atoms: `K` rounded up to 16 values (64 bytes), so
/// that in the 64-byte aligned buffers every column starts on a cache line (no split vector
/// loads in the pursuit, the `E` transposes and the Gram update).
fn corr_stride(k: usize) -> usize {
    k.next_multiple_of(16)
}

/// Index of the first non-finite value: the whole slice is tested with `isa` (branch-free), and
/// only when it holds a bad value is it scanned for the index.
fn first_non_finite(isa: Kernels, x: &[f32]) -> Option<usize> {
    if isa.all_finite(x) {
        None
    } else {
        x.iter().position(|v| !v.is_finite())
    }
}

impl SparseCoder {
    /// A coder for `dictionary` with checked parameters ([`SparseCoderParams::check`]); the Gram
    /// matrix is computed exactly here.
    ///
    /// # Errors
    /// [`SparseError::TooManyAtoms`] if `atoms_per_patch > K`.
    pub fn new(dictionary: Dictionary, params: &SparseCoderValidParams) -> Result<Self> {
        let params = params.clone();
        let k = dictionary.n_atoms();
        if params.atoms_per_patch() > k {
            return Err(SparseError::TooManyAtoms {
                atoms_per_patch: params.atoms_per_patch(),
                n_atoms: k,
            });
        }
        let mut coder = Self {
            params,
            dictionary,
            gram: Gram::zeros(k),
            steps_since_refresh: 0,
            par: ParSetting::default(),
            ws: Workspace::default(),
        };
        coder.refresh_gram();
        Ok(coder)
    }

    /// Sets the parallelism of the dense products (default `Par::Seq`). Not persisted.
    pub fn set_par(&mut self, par: Par) {
        self.par = ParSetting(par);
    }

    /// The checked parameters.
    pub fn params(&self) -> &SparseCoderValidParams {
        &self.params
    }

    /// Replaces the parameters from the next encode on (a continued run's `[sparse]`); the
    /// dictionary and the Gram matrix are kept. When the refresh counter has reached the new
    /// `gram_refresh_interval`, the Gram matrix is recomputed exactly at once.
    ///
    /// # Errors
    /// [`SparseError::TooManyAtoms`] if `atoms_per_patch > K`; on error nothing changes.
    pub fn set_params(&mut self, params: &SparseCoderValidParams) -> Result<()> {
        if *params == self.params {
            return Ok(());
        }
        let k = self.dictionary.n_atoms();
        if params.atoms_per_patch() > k {
            return Err(SparseError::TooManyAtoms {
                atoms_per_patch: params.atoms_per_patch(),
                n_atoms: k,
            });
        }
        self.params = params.clone();
        if self.steps_since_refresh >= self.params.gram_refresh_interval() {
            self.refresh_gram();
        }
        Ok(())
    }

    /// The dictionary.
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// Consumes the coder, returning the dictionary.
    pub fn into_dictionary(self) -> Dictionary {
        self.dictionary
    }

    /// The maintained Gram matrix `G = D^T D` (K x K column-major), incrementally updated. (The
    /// coder stores it with padded columns; this compact copy is made on the first call after a
    /// change.)
    pub fn gram(&self) -> &[f32] {
        self.gram.compact()
    }

    /// Learning steps since the last exact Gram recomputation.
    pub fn steps_since_gram_refresh(&self) -> usize {
        self.steps_since_refresh
    }

    /// Residual `R = X - D Coef` of the last encoded batch (`n x P` column-major).
    pub fn residual(&self) -> &[f32] {
        &self.ws.residual[..self.dictionary.dim() * self.ws.code.n_patches()]
    }

    /// Recomputes `G = D^T D` exactly (faer GEMM) and restarts the refresh counter.
    pub fn refresh_gram(&mut self) {
        let (n, k) = (self.dictionary.dim(), self.dictionary.n_atoms());
        let d = col_major(self.dictionary.as_slice(), n, k);
        let ld = self.gram.ld;
        matmul(
            MatMut::from_column_major_slice_with_stride_mut(self.gram.data_mut(), k, k, ld),
            Accum::Replace,
            d.transpose(),
            d,
            1.0,
            self.par.0,
        );
        self.steps_since_refresh = 0;
    }

    /// Makes the coder use the kernels `isa` instead of the detected level's (tests only: to
    /// run every level this CPU has against the portable path; `Kernels` runs here by
    /// construction).
    #[cfg(test)]
    pub(crate) fn force_isa(&mut self, isa: Kernels) {
        // Sets up the per-coder part of the workspace (which detects once), then overrides it;
        // later encodes only grow the buffers.
        self.ensure_workspace(1);
        self.ws.isa = isa;
    }

    fn ensure_workspace(&mut self, p: usize) {
        let (n, k) = (self.dictionary.dim(), self.dictionary.n_atoms());
        let ws = &mut self.ws;
        if ws.scale.len() != k {
            ws.isa = Kernels::detected();
            ws.scale.resize(k, 0.0);
            ws.weight.resize(k, 0.0);
            ws.atom_start.resize(k + 1, 0);
            ws.panel = AlignedVec::zeros(PANEL * n);
        }
        ws.corr.grow(corr_stride(k) * p);
        ws.residual.grow(n * p);
        ws.rtr.grow(p * p);
        ws.v.grow(16 * p);
        // The by-atom code of `learn`, sized here so that a warm-up encode is enough.
        let slots = p * self.params.atoms_per_patch();
        if ws.by_atom.len() < slots {
            ws.by_atom.resize(slots, (0, 0.0));
        }
    }

    fn encode_impl(&mut self, patches: &[f32], p: usize) -> Result<EncodeInfo> {
        let (n, k) = (self.dictionary.dim(), self.dictionary.n_atoms());
        if p == 0 {
            return Err(SparseError::ZeroPatches);
        }
        let expected = n.checked_mul(p).ok_or(SparseError::PatchLengthMismatch {
            expected: usize::MAX,
            actual: patches.len(),
        })?;
        if patches.len() != expected {
            return Err(SparseError::PatchLengthMismatch {
                expected,
                actual: patches.len(),
            });
        }
        self.ensure_workspace(p);
        if let Some(index) = first_non_finite(self.ws.isa, patches) {
            return Err(SparseError::NonFiniteInput { index });
        }
        let l = self.params.atoms_per_patch();
        let par = self.par.0;
        let ws = &mut self.ws;
        let isa = ws.isa;

        // C = D^T X, once.
        let d = col_major(self.dictionary.as_slice(), n, k);
        let x = col_major(patches, n, p);
        let ldc = corr_stride(k);
        if isa.has_corr() && matches!(par, Par::Seq) {
            let c = (&mut ws.corr[..ldc * p], ldc);
            isa.corr(
                c,
                &mut ws.panel,
                self.dictionary.as_slice(),
                patches,
                (n, k, p),
            );
        } else {
            matmul(
                MatMut::from_column_major_slice_with_stride_mut(&mut ws.corr[..ldc * p], k, p, ldc),
                Accum::Replace,
                d.transpose(),
                x,
                1.0,
                par,
            );
        }

        // Pursuit: per patch, L times: i* = argmax |C[:, j]|, kappa += C[i*, j],
        // C[:, j] -= G[:, i*] C[i*, j]  (fused with the next argmax).
        // Two patches at a time: their iterations are independent, so one kernel call streams two
        // Gram columns (more loads in flight) with the same results as one patch at a time.
        ws.code.reset(l, p);
        let (gram, ldg) = (&self.gram.data[..], self.gram.ld);
        let col = |i: usize| &gram[i * ldg..i * ldg + k];
        let mut pairs = ws.corr[..ldc * p].chunks_exact_mut(2 * ldc);
        for (m, c01) in (&mut pairs).enumerate() {
            let (c0, c1) = c01.split_at_mut(ldc);
            let (c0, c1) = (&mut c0[..k], &mut c1[..k]);
            let (j0, j1) = (2 * m, 2 * m + 1);
            let (mut b0, mut b1) = (isa.argmax_abs(c0), isa.argmax_abs(c1));
            for t in 0..l {
                let (a0, a1) = (c0[b0], c1[b1]);
                ws.code.add(j0, b0, a0);
                ws.code.add(j1, b1, a1);
                if t + 1 < l {
                    (b0, b1) = isa.sub_scaled_argmax_abs2(c0, a0, col(b0), c1, a1, col(b1));
                } else {
                    isa.axpy(c0, -a0, col(b0));
                    isa.axpy(c1, -a1, col(b1));
                }
            }
        }
        let c = pairs.into_remainder();
        if !c.is_empty() {
            let c = &mut c[..k];
            let j = p - 1;
            let mut best = isa.argmax_abs(c);
            for t in 0..l {
                let a = c[best];
                ws.code.add(j, best, a);
                if t + 1 < l {
                    best = isa.sub_scaled_argmax_abs(c, a, col(best));
                } else {
                    isa.axpy(c, -a, col(best));
                }
            }
        }

        // Explicit sparse residual r_j = x_j - sum_s kappa_s d_{a_s} and eq. 2.
        let mut info = EncodeInfo {
            n_patches: p,
            reconstruction_error: 0.0,
            residual_energy: 0.0,
            input_energy: 0.0,
        };
        for (j, (r, xj)) in ws.residual[..n * p]
            .chunks_exact_mut(n)
            .zip(patches.chunks_exact(n))
            .enumerate()
        {
            let (atoms, coefs) = ws.code.patch(j);
            let (rr, xx) = isa.residual(r, xj, self.dictionary.as_slice(), atoms, coefs);
            info.residual_energy += rr;
            info.input_energy += xx;
            if xx > 0.0 {
                info.reconstruction_error += rr / xx;
            }
        }
        ws.fresh = true;
        Ok(info)
    }

    fn learn_impl(&mut self) -> Result<LearnInfo> {
        if !self.ws.fresh {
            return Err(SparseError::NoEncodedBatch);
        }
        self.ws.fresh = false;
        let (n, k) = (self.dictionary.dim(), self.dictionary.n_atoms());
        let p = self.ws.code.n_patches();
        let s = self.params.learning_rate() / p as f32;
        let par = self.par.0;
        // The incremental Gram update feeds G's rounding error back through C = D^T R (computed
        // with G by the pursuit); the feedback gain grows with s |kappa|. Paper-sized steps
        // (s |kappa| ~ 0.01) are far inside the stable range; larger ones refresh exactly.
        let max_kappa = (0..p)
            .flat_map(|j| self.ws.code.patch(j).1.iter())
            .fold(0.0f32, |m, &c| m.max(c.abs()));
        let refresh = self.steps_since_refresh + 1 >= self.params.gram_refresh_interval()
            || s * max_kappa > INCREMENTAL_GRAM_LIMIT;
        let ws = &mut self.ws;
        let isa = ws.isa;

        // Transpose the code to by-atom order (counting sort), so every column below is
        // accumulated while it is hot in L1 and written once.
        let slots = p * self.params.atoms_per_patch();
        if ws.by_atom.len() < slots {
            ws.by_atom.resize(slots, (0, 0.0));
        }
        ws.atom_start.fill(0);
        for j in 0..p {
            for &a in ws.code.patch(j).0 {
                ws.atom_start[a + 1] += 1;
            }
        }
        for a in 0..k {
            ws.atom_start[a + 1] += ws.atom_start[a];
        }
        for j in 0..p {
            let (aj, kj) = ws.code.patch(j);
            for (&a, &kap) in aj.iter().zip(kj) {
                // atom_start[a] is the next free slot of atom a; restored below.
                ws.by_atom[ws.atom_start[a]] = (j, kap);
                ws.atom_start[a] += 1;
            }
        }
        for a in (1..=k).rev() {
            ws.atom_start[a] = ws.atom_start[a - 1];
        }
        ws.atom_start[0] = 0;
        let (starts, by_atom) = (&ws.atom_start, &ws.by_atom);
        let entries = |a: usize| &by_atom[starts[a]..starts[a + 1]];

        // Eq. 7: D += (eta / P) R Coef^T, sparsely (U = (eta/P) R Coef^T has a column per used
        // atom). Each changed atom is updated in registers and renormalised right away (the others
        // are unchanged and already unit norm).
        let atoms = self.dictionary.as_mut_slice();
        let residual = &ws.residual[..n * p];
        let mut atoms_updated = 0;
        for (i, atom) in atoms.chunks_exact_mut(n).enumerate() {
            if entries(i).is_empty() {
                ws.scale[i] = 1.0;
                continue;
            }
            atoms_updated += 1;
            let norm = isa.update_atom(atom, s, entries(i), residual).sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return Err(SparseError::DegenerateAtom { atom: i });
            }
            let inv = 1.0 / norm;
            ws.scale[i] = inv;
            isa.scale(atom, inv);
        }

        if refresh {
            self.refresh_gram();
            return Ok(LearnInfo {
                atoms_updated,
                gram_refreshed: true,
            });
        }

        // Incremental Gram update. With D' = D + U and C = D^T R (the pursuit's final C):
        //   D'^T D' = G + A + A^T + B,  A = D^T U = (eta/P) C Coef^T,
        //   B = U^T U = (eta/P)^2 Coef (R^T R) Coef^T,
        // and after normalisation G' = S (G + H + H^T) S with H = A + B / 2 = E Coef^T,
        //   E = (eta/P) C + (eta/P)^2 / 2 (W Coef^T)^T,  W = R^T R.
        // W = R^T R is symmetric: only the lower block triangle is computed (half the flops) and
        // written to both triangles, so every column of W is whole for the axpys of V below.
        isa.rtr(&mut ws.rtr[..p * p], &ws.residual[..n * p], n, p, par);
        // E = s C + s^2 / 2 V^T with V = W Coef^T (P x K), formed in place of C (C is not needed
        // afterwards) 16 atoms at a time: column a of V accumulates kappa_{a,j} W[:, j] into a
        // 16 x P block, which is transposed in registers onto the block's rows of E.
        let half_s2 = 0.5 * s * s;
        let ldc = corr_stride(k);
        let e = &mut ws.corr[..ldc * p];
        let vblk = &mut ws.v[..16 * p];
        for ab in (0..k).step_by(16) {
            let na = (k - ab).min(16);
            for (i, va) in vblk.chunks_exact_mut(p).take(na).enumerate() {
                isa.sparse_sum(va, entries(ab + i), &ws.rtr[..p * p]);
            }
            isa.combine_transposed(e, (k, ldc, p), ab, s, half_s2, vblk);
        }
        // G' = S (G + H + H^T) S with H = E Coef^T never stored: M = G / 2 + H column by column
        // (each H column is a sum of the ~L P / K E columns of its atom), then S (M + M^T) S on
        // tile pairs, written to both triangles (exactly symmetric).
        let code = ByAtom {
            starts: &ws.atom_start,
            entries: &ws.by_atom,
        };
        let ldg = self.gram.ld;
        let g = (self.gram.data_mut(), ldg);
        isa.gram_update(g, k, &ws.scale, &mut ws.weight, (e, ldc), code);
        self.steps_since_refresh += 1;
        Ok(LearnInfo {
            atoms_updated,
            gram_refreshed: false,
        })
    }
}

impl Encoder for SparseCoder {
    fn patch_dim(&self) -> usize {
        self.dictionary.dim()
    }

    /// Batched matching pursuit (section 2.4): `C = D^T X` once (own SIMD kernel, or faer's GEMM
    /// on the portable path and with a parallel `Par`), then per patch and
    /// iteration `i* = argmax |C[:, j]|`, `kappa_{i*}^j += C[i*, j]`,
    /// `C[:, j] -= G[:, i*] C[i*, j]`. Then the explicit residual and eq. 2.
    ///
    /// # Errors
    /// [`SparseError::ZeroPatches`], [`SparseError::PatchLengthMismatch`],
    /// [`SparseError::NonFiniteInput`].
    fn encode(&mut self, patches: &[f32], n_patches: usize) -> Result<EncodeInfo> {
        self.encode_impl(patches, n_patches)
    }

    fn code(&self) -> &SparseCode {
        &self.ws.code
    }

    fn n_features(&self) -> usize {
        self.dictionary.n_atoms()
    }
}

impl DictionaryLearner for SparseCoder {
    /// Eq. 7: `D += eta R Coef^T / P`, renormalise the atoms, keep `G` right (incrementally, or
    /// exactly every `gram_refresh_interval` steps).
    ///
    /// # Errors
    /// [`SparseError::NoEncodedBatch`], [`SparseError::DegenerateAtom`].
    fn learn(&mut self) -> Result<LearnInfo> {
        self.learn_impl()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// What one encode and learn step of a coder produced.
    struct Step {
        info: EncodeInfo,
        /// Per patch, its atoms in first-pick order.
        atoms: Vec<Vec<usize>>,
        /// All coefficients, patch after patch.
        coefs: Vec<f32>,
        residual: Vec<f32>,
        features: Vec<f32>,
        learn: LearnInfo,
        /// The dictionary and the maintained Gram matrix after `learn`.
        dictionary: Vec<f32>,
        gram: Vec<f32>,
    }

    /// `steps` encode + learn steps of a seeded coder (`n x K` white-noise dictionary, batches
    /// of `p` random unit-norm patches) on the kernels of `isa`. Every level gets the same
    /// dictionary and batches.
    fn run(
        isa: Kernels,
        (n, k, p, refresh): (usize, usize, usize, usize),
        steps: usize,
    ) -> Vec<Step> {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5eed ^ (n * 1000 + k) as u64);
        let dictionary = Dictionary::white_noise(k, n, &mut rng).unwrap();
        let params = SparseCoderParams::new().gram_refresh_interval(refresh);
        let mut coder = SparseCoder::new(dictionary, &params.check().unwrap()).unwrap();
        coder.force_isa(isa);
        (0..steps)
            .map(|_| {
                let mut patches: Vec<f32> =
                    (0..n * p).map(|_| rng.random_range(-1.0f32..1.0)).collect();
                for x in patches.chunks_exact_mut(n) {
                    let norm = x.iter().map(|v| v * v).sum::<f32>().sqrt();
                    x.iter_mut().for_each(|v| *v /= norm);
                }
                let info = coder.encode(&patches, p).unwrap();
                let code = coder.code();
                let atoms = (0..p).map(|j| code.patch(j).0.to_vec()).collect();
                let coefs = (0..p).flat_map(|j| code.patch(j).1.to_vec()).collect();
                let residual = coder.residual().to_vec();
                let mut features = vec![0.0; k];
                coder.features(&mut features).unwrap();
                let learn = coder.learn().unwrap();
                Step {
                    info,
                    atoms,
                    coefs,
                    residual,
                    features,
                    learn,
                    dictionary: coder.dictionary().as_slice().to_vec(),
                    gram: coder.gram().to_vec(),
                }
            })
            .collect()
    }

    /// Largest `|a - b| / (1 + |b|)`.
    fn max_rel_diff(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs() / (1.0 + y.abs()))
            .fold(0.0, f32::max)
    }

    /// The whole coder (pursuit with `C = D^T X`, residual and eq. 2, features, eq. 7, the
    /// incremental Gram update with `W = R^T R`, and the exact refresh) on every instruction
    /// set this CPU runs, forced one by one (scalar included), against the portable path:
    /// the same atoms for every patch, the same learn info, and every value within
    /// [`TOLERANCE`] after every step. Shapes: AEC's (256 x 600, 49 patches,
    /// incremental Gram updates only) and odd ones (tails of every vector width and of the
    /// 32-atom panels; Gram refreshes every 3 or 5 steps; one patch left over by the pair
    /// pursuit; 225 patches).
    ///
    /// Why a tolerance and not the bits: the SIMD kernels fuse multiply-adds and sum in other
    /// orders than the portable ones (and the portable `C = D^T X` is faer's GEMM), so each
    /// value differs by a few `f32` rounding errors (`2^-24 ~ 6e-8` relative) per step of
    /// its sum. Over 8 steps of learning the largest difference measured (AVX2, 40 seeds) was
    /// 2.7e-7; [`TOLERANCE`] leaves a factor 30 of margin and is still far below any change of
    /// behaviour (one atom picked differently moves coefficients and atoms by ~1e-2). The
    /// atoms must be identical: an argmax could only differ at a tie to within rounding, which
    /// none of those 40 seeds produced.
    #[test]
    fn every_isa_level_matches_the_portable_coder() {
        let levels: Vec<Kernels> =
            aec_simd::levels_in_test("every_isa_level_matches_the_portable_coder")
                .into_iter()
                .filter_map(Kernels::new)
                .collect();
        assert_eq!(levels[0], Kernels::PORTABLE);
        let mut worst = 0.0f32;
        for shape in [(256, 600, 49, 1000), (70, 75, 13, 3), (37, 40, 225, 5)] {
            let steps = 8;
            let reference = run(Kernels::PORTABLE, shape, steps);
            assert!(reference.iter().any(|s| s.learn.gram_refreshed) == (shape.3 < steps));
            assert!(reference.iter().any(|s| !s.learn.gram_refreshed));
            for &isa in &levels {
                let got = run(isa, shape, steps);
                for (t, (g, r)) in got.iter().zip(&reference).enumerate() {
                    let at = format!("{isa:?}, shape {shape:?}, step {t}");
                    assert_eq!(g.atoms, r.atoms, "{at}: atoms");
                    assert_eq!(g.learn, r.learn, "{at}: learn info");
                    let info = |i: &EncodeInfo| {
                        [i.reconstruction_error, i.residual_energy, i.input_energy]
                    };
                    assert_eq!(g.info.n_patches, r.info.n_patches);
                    let diffs = [
                        max_rel_diff(&info(&g.info), &info(&r.info)),
                        max_rel_diff(&g.coefs, &r.coefs),
                        max_rel_diff(&g.residual, &r.residual),
                        max_rel_diff(&g.features, &r.features),
                        max_rel_diff(&g.dictionary, &r.dictionary),
                        max_rel_diff(&g.gram, &r.gram),
                    ];
                    let d = diffs.iter().copied().fold(0.0, f32::max);
                    assert!(d <= TOLERANCE, "{at}: differences {diffs:?}");
                    worst = worst.max(d);
                }
            }
        }
        eprintln!(
            "every_isa_level_matches_the_portable_coder: ran {:?}; largest difference {worst:.1e}",
            levels
        );
    }

    /// See [`every_isa_level_matches_the_portable_coder`].
    const TOLERANCE: f32 = 1e-5;

    /// The padded Gram matrix serialises exactly as the compact K x K `Vec<f32>` did (checkpoints
    /// keep their format), its compact copy is the K x K matrix, and a write drops a stale copy.
    #[test]
    fn gram_serialises_as_the_compact_vec() {
        let k = 37;
        let g: Vec<f32> = (0..k * k).map(|i| i as f32 * 0.5).collect();
        let mut gram = Gram::from_compact(k, &g);
        assert_eq!(gram.ld % 16, 0);
        assert_eq!(gram.data.as_ptr() as usize % 64, 0);
        assert_eq!(gram.compact(), &g[..]);
        let cfg = bincode::config::standard();
        assert_eq!(
            bincode::serde::encode_to_vec(&gram, cfg).unwrap(),
            bincode::serde::encode_to_vec(&g, cfg).unwrap()
        );
        gram.data_mut()[0] = -1.0;
        assert_eq!(gram.compact()[0], -1.0);
    }
}
