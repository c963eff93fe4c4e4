//! `aec.NaturalActorCritic`: `aec_nac::NaturalActorCritic` on NumPy feature vectors (section 2.5,
//! eqs. 8-14), with its own seeded random stream.

use std::path::PathBuf;

use aec_experiment::checkpoint;
use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::arrays::float32_vector;
use crate::error::value_error;

/// What `save` and pickling keep: the learner and its random stream, so a loaded learner
/// continues bit for bit.
#[derive(Serialize, Deserialize)]
struct Saved {
    learner: NaturalActorCritic,
    rng: ChaCha8Rng,
}

/// A builder method of one `f64` parameter of [`NacParams`].
type SetRate = fn(NacParams, f64) -> NacParams;

/// The natural actor-critic of section 2.5: a linear critic and one softmax actor per joint on
/// a shared feature vector, learning from the reward with a delay of `update_delay` steps.
#[pyclass(module = "aec._aec", name = "NaturalActorCritic")]
pub struct PyNaturalActorCritic {
    saved: Saved,
}

fn action_mode(mode: &str) -> PyResult<ActionMode> {
    match mode {
        "sample" => Ok(ActionMode::Sample),
        "greedy" => Ok(ActionMode::Greedy),
        "uniform" => Ok(ActionMode::Uniform),
        other => Err(PyValueError::new_err(format!(
            "mode {other:?} is not 'sample', 'greedy' or 'uniform'"
        ))),
    }
}

fn actions_array<'py>(py: Python<'py>, actions: &[usize]) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_iter(py, actions.iter().map(|&a| a as i64))
}

impl PyNaturalActorCritic {
    /// `step` or, with `ending`, `step_ending_episode`.
    fn learning_step<'py>(
        &mut self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
        reward: f64,
        mode: &str,
        ending: bool,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let mode = action_mode(mode)?;
        self.run(features, |s, f| {
            let actions = if ending {
                s.learner.step_ending_episode(f, reward, mode, &mut s.rng)
            } else {
                s.learner.step(f, reward, mode, &mut s.rng)
            };
            actions.map(|a| actions_array(py, a))
        })
    }

    fn run<'py, T>(
        &mut self,
        features: &Bound<'py, PyAny>,
        f: impl FnOnce(&mut Saved, &[f32]) -> aec_nac::Result<T>,
    ) -> PyResult<T> {
        let array = float32_vector(features, "features")?.readonly();
        let data = array.as_slice().map_err(value_error)?;
        f(&mut self.saved, data).map_err(value_error)
    }
}

#[pymethods]
impl PyNaturalActorCritic {
    /// A learner for `n_features` features and one actor per entry of `actions_per_actor` (its
    /// number of actions). A parameter left out keeps `aec_nac::NacParams`' default: the
    /// paper's (gamma 0.3, xi 0.01, alpha 0.4, beta 0.16, eta 0.4, T 1, delay 2) plus our actor
    /// weight decay (0.001; 0 is eq. 14). `actor_delays` gives each actor its own credit delay
    /// (the critic keeps `update_delay`). Weights and sampling draw from
    /// `ChaCha8Rng::seed_from_u64(seed)`.
    #[new]
    #[pyo3(signature = (n_features, actions_per_actor, seed=0, discount=None, avg_reward_rate=None, critic_rate=None, natural_rate=None, actor_rate=None, temperature=None, update_delay=None, actor_decay=None, actor_delays=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_features: usize,
        actions_per_actor: Vec<usize>,
        seed: u64,
        discount: Option<f64>,
        avg_reward_rate: Option<f64>,
        critic_rate: Option<f64>,
        natural_rate: Option<f64>,
        actor_rate: Option<f64>,
        temperature: Option<f64>,
        update_delay: Option<usize>,
        actor_decay: Option<f64>,
        actor_delays: Option<Vec<usize>>,
    ) -> PyResult<Self> {
        let mut p = NacParams::new();
        let rates: [(Option<f64>, SetRate); 7] = [
            (discount, NacParams::discount),
            (avg_reward_rate, NacParams::avg_reward_rate),
            (critic_rate, NacParams::critic_rate),
            (natural_rate, NacParams::natural_rate),
            (actor_rate, NacParams::actor_rate),
            (temperature, NacParams::temperature),
            (actor_decay, NacParams::actor_decay),
        ];
        for (value, set) in rates {
            if let Some(v) = value {
                p = set(p, v);
            }
        }
        if let Some(d) = update_delay {
            p = p.update_delay(d);
        }
        let params = p.check().map_err(value_error)?;
        let update_delay = params.update_delay();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let delays = actor_delays.unwrap_or_else(|| vec![update_delay; actions_per_actor.len()]);
        let learner = NaturalActorCritic::with_actor_delays(
            params,
            n_features,
            &actions_per_actor,
            &delays,
            &mut rng,
        )
        .map_err(value_error)?;
        Ok(Self {
            saved: Saved { learner, rng },
        })
    }

    /// One learning step (eqs. 8-14): `reward` is `r_t`, the reward that arrived with the
    /// state `features` (`s_t`); then the new actions (int64, one per actor) are chosen by
    /// `mode` (`"sample"`, the softmax of eq. 11; `"greedy"`; `"uniform"`).
    #[pyo3(signature = (features, reward, mode="sample"))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
        reward: f64,
        mode: &str,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.learning_step(py, features, reward, mode, false)
    }

    /// Like `step`, but `(reward, features)` ends the episode: every pending decision is
    /// credited now, then a new episode starts with this decision.
    #[pyo3(signature = (features, reward, mode="sample"))]
    fn step_ending_episode<'py>(
        &mut self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
        reward: f64,
        mode: &str,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        self.learning_step(py, features, reward, mode, true)
    }

    /// The actions for `features` without learning (greedy by default, as in testing).
    #[pyo3(signature = (features, mode="greedy"))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
        mode: &str,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let mode = action_mode(mode)?;
        self.run(features, |s, f| {
            s.learner
                .act(f, mode, &mut s.rng)
                .map(|a| actions_array(py, a))
        })
    }

    /// The softmax probabilities of eq. 11, actor after actor (float32, total actions).
    fn probabilities<'py>(
        &mut self,
        py: Python<'py>,
        features: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let total: usize = self.saved.learner.actions_per_actor().iter().sum();
        let mut out = vec![0.0f32; total];
        self.run(features, |s, f| s.learner.probabilities(f, &mut out))?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// The critic's value `V(s)` of `features`.
    fn value(&mut self, features: &Bound<'_, PyAny>) -> PyResult<f32> {
        self.run(features, |s, f| s.learner.value(f))
    }

    /// Forgets the pending decisions (a new episode: no update credits a decision before it).
    fn begin_episode(&mut self) {
        self.saved.learner.begin_episode();
    }

    /// The last TD error `delta` (eq. 8), `None` before the first update.
    #[getter]
    fn td_error(&self) -> Option<f32> {
        self.saved.learner.td_error()
    }

    /// The average reward `J` (eq. 9).
    #[getter]
    fn avg_reward(&self) -> f64 {
        self.saved.learner.avg_reward()
    }

    /// Learning steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.saved.learner.steps()
    }

    /// Features per state.
    #[getter]
    fn n_features(&self) -> usize {
        self.saved.learner.n_features()
    }

    /// Actions of each actor.
    #[getter]
    fn actions_per_actor(&self) -> Vec<usize> {
        self.saved.learner.actions_per_actor().to_vec()
    }

    /// A copy of the critic's weights `theta_V` (float32, `(n_features,)`).
    #[getter]
    fn critic_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.saved.learner.critic_weights())
    }

    /// A copy of actor `actor`'s weights (float32, `(actions, n_features)`).
    fn actor_weights<'py>(
        &self,
        py: Python<'py>,
        actor: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f32>>> {
        let weights = self
            .saved
            .learner
            .actor_weights(actor)
            .map_err(value_error)?;
        let n = self.saved.learner.n_features();
        PyArray1::from_slice(py, weights).reshape([weights.len() / n, n])
    }

    /// Writes the learner and its random stream to `path` (checkpoint format).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        checkpoint::save(&path, &self.saved).map_err(value_error)
    }

    /// Reads a learner written by `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let saved = checkpoint::load(&path).map_err(value_error)?;
        Ok(Self { saved })
    }

    /// The learner and its random stream as checkpoint bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = checkpoint::to_bytes(&self.saved, "NaturalActorCritic".as_ref())
            .map_err(value_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A learner from `to_bytes`.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let saved = checkpoint::from_bytes(data, "NaturalActorCritic bytes".as_ref())
            .map_err(value_error)?;
        Ok(Self { saved })
    }

    fn __reduce__<'py>(
        this: Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let bytes = this.borrow().to_bytes(this.py())?;
        let from_bytes = this.get_type().getattr("from_bytes")?;
        Ok((from_bytes, (bytes,)))
    }
}
