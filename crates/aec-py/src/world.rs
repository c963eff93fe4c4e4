//! `aec._aec.BinocularWorlds`: N simulated iCub worlds of section 2.6, each with the agent's
//! sparse coders (for the features and the reconstruction-error reward), stepped in Rust threads.
//! The Gymnasium environments of `python/aec/env.py` wrap it (N = 1 for `BinocularEnv`).

use std::path::PathBuf;
use std::sync::{Arc, Mutex, Weak};

use aec_experiment::agent::{AgentPolicy, Model};
use aec_experiment::config::Joint;
use aec_experiment::environment::{
    EnvironmentFactory, IcubEnvironment, IcubFactory, ProtocolEnvironment,
};
use aec_experiment::run_data::{RunResults, TrainedRun};
use aec_experiment::seed::{RunRng, names, stream};
use aec_experiment::textures::TextureSet;
use aec_experiment::{Agent, Environment, ExperimentConfig, Mode, ValidConfig};
use aec_icub::{EyeCommand, GroundTruth, IntervalSetup};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::error::{describe, value_error};

/// The configuration a world runs: the file at `path` (or the built-in `preset`, `"paper"` or
/// `"tiny"`; or the configuration of the trained run `run`; else the paper's defaults), then
/// every `key=value` of `overrides` (as `aec study run --set`), checked. Returns its TOML.
#[pyfunction]
#[pyo3(signature = (path=None, overrides=Vec::new(), run=None, preset=None))]
pub fn resolve_config(
    path: Option<PathBuf>,
    overrides: Vec<String>,
    run: Option<PathBuf>,
    preset: Option<String>,
) -> PyResult<String> {
    config_of(path, &overrides, run.as_deref(), preset.as_deref())?
        .config()
        .to_toml()
        .map_err(value_error)
}

fn config_of(
    path: Option<PathBuf>,
    overrides: &[String],
    run: Option<&std::path::Path>,
    preset: Option<&str>,
) -> PyResult<ValidConfig> {
    let base = match (path, run, preset) {
        (Some(path), None, None) => ExperimentConfig::load(&path).map_err(value_error)?,
        (None, Some(run), None) => RunResults::open(run).map_err(value_error)?.config,
        (None, None, Some(name)) => ExperimentConfig::preset(name)
            .and_then(|c| c.check())
            .map_err(value_error)?,
        (None, None, None) => ExperimentConfig::default().check().map_err(value_error)?,
        _ => {
            return Err(PyValueError::new_err(
                "give one of a configuration file, a trained run or a preset (a run brings its \
                 own configuration; change any of them with overrides)",
            ));
        }
    };
    if overrides.is_empty() {
        return Ok(base);
    }
    base.config()
        .with_assignments(overrides, "the environment's overrides")
        .map_err(value_error)
}

/// The textures of the configuration `config_toml` (from `resolve_config`): a dict with
/// `train` and `test` (lists of float32 `(height, width)` arrays in [0, 1]), `train_names`,
/// `test_names` and `background`: what a run of it trains and tests on.
#[pyfunction]
pub fn load_textures<'py>(py: Python<'py>, config_toml: &str) -> PyResult<Bound<'py, PyDict>> {
    let config =
        ExperimentConfig::from_toml(config_toml, "the configuration").map_err(value_error)?;
    let set = py
        .detach(|| TextureSet::load(&config))
        .map_err(value_error)?;
    let image = |t: &aec_render::Texture| -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_slice(py, t.pixels())
            .reshape([t.height(), t.width()])?
            .into_any())
    };
    let out = PyDict::new(py);
    let list = |textures: &[Arc<aec_render::Texture>]| -> PyResult<Vec<Bound<'py, PyAny>>> {
        textures.iter().map(|t| image(t)).collect()
    };
    out.set_item("train", list(&set.train)?)?;
    out.set_item("test", list(&set.test)?)?;
    out.set_item("background", image(&set.background)?)?;
    out.set_item("train_names", set.train_names)?;
    out.set_item("test_names", set.test_names)?;
    Ok(out)
}

/// The procedural texture sets of the environments alive in this process, by their `[textures]`
/// table: a second environment of the same configuration shares the first one's textures
/// instead of generating them again (~2.5 s for the paper's 150). Folders of images are read
/// every time (their files may change).
static PROCEDURAL: Mutex<Vec<(String, Weak<TextureSet>)>> = Mutex::new(Vec::new());

fn shared_textures(config: &ValidConfig) -> aec_experiment::Result<Arc<TextureSet>> {
    if config.config().textures.folder.is_some() {
        return TextureSet::load(config).map(Arc::new);
    }
    let key = format!("{:?}", config.config().textures);
    let mut cache = PROCEDURAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    cache.retain(|(_, set)| set.strong_count() > 0);
    if let Some(set) = cache
        .iter()
        .find(|(k, _)| *k == key)
        .and_then(|(_, s)| s.upgrade())
    {
        return Ok(set);
    }
    let set = Arc::new(TextureSet::load(config)?);
    cache.push((key, Arc::downgrade(&set)));
    Ok(set)
}

/// One world: the iCub environment, the agent whose coders see it, and the interval draws.
struct World {
    config: Arc<ValidConfig>,
    textures: Arc<TextureSet>,
    /// The trained model the agent starts from at every seeding (`None`: fresh from the seed).
    base_model: Option<Arc<Model>>,
    learn: bool,
    env: IcubEnvironment,
    agent: Agent,
    intervals: RunRng,
    /// Intervals begun since the world was seeded (the set-ups' `interval`, as `aec train`
    /// numbers them: it picks the blurs of `[world.optics]`).
    intervals_begun: u64,
    /// Iterations since the interval began.
    step: u64,
    frame_spans_reset: bool,
    gaze_reset: bool,
    left: Vec<f32>,
    right: Vec<f32>,
}

/// What the Python side may change in the next interval's draw (`reset(options=...)`).
#[derive(Clone, Debug, Default)]
struct SetupOverride {
    texture: Option<usize>,
    distance: Option<f64>,
    fixation_distance: Option<f64>,
    azimuth_velocity: Option<f64>,
    elevation_velocity: Option<f64>,
    depth_velocity: Option<f64>,
}

impl SetupOverride {
    fn from_options(options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut out = Self::default();
        let Some(options) = options else {
            return Ok(out);
        };
        for (key, value) in options.iter() {
            let key: String = key.extract().map_err(|_| {
                PyValueError::new_err(format!("reset option names are strings, got {key}"))
            })?;
            let number = || -> PyResult<f64> {
                value
                    .extract::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        PyValueError::new_err(format!(
                            "reset option {key:?} must be a finite number, got {value}"
                        ))
                    })
            };
            match key.as_str() {
                "texture" => {
                    out.texture = Some(value.extract::<usize>().map_err(|_| {
                        PyValueError::new_err(format!(
                            "reset option \"texture\" must be the index of a training texture \
                             (an integer from 0), got {value}"
                        ))
                    })?);
                }
                "stimulus_distance" => out.distance = Some(number()?),
                "fixation_distance" => out.fixation_distance = Some(number()?),
                "azimuth_velocity" => out.azimuth_velocity = Some(number()?),
                "elevation_velocity" => out.elevation_velocity = Some(number()?),
                "depth_velocity" => out.depth_velocity = Some(number()?),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "unknown reset option {other:?} (known: texture, stimulus_distance, \
                         fixation_distance, azimuth_velocity, elevation_velocity, \
                         depth_velocity)"
                    )));
                }
            }
        }
        Ok(out)
    }

    fn apply(&self, setup: &mut IntervalSetup, n_textures: usize) -> Result<(), String> {
        if let Some(t) = self.texture {
            if t >= n_textures {
                return Err(format!(
                    "reset option texture = {t}, but there are {n_textures} training textures"
                ));
            }
            setup.texture = t;
        }
        let s = &mut setup.stimulus;
        let set = |slot: &mut f64, value: Option<f64>| {
            if let Some(v) = value {
                *slot = v;
            }
        };
        set(&mut s.distance, self.distance);
        set(&mut setup.fixation_distance, self.fixation_distance);
        set(&mut s.azimuth_velocity, self.azimuth_velocity);
        set(&mut s.elevation_velocity, self.elevation_velocity);
        set(&mut s.depth_velocity, self.depth_velocity);
        Ok(())
    }
}

type WorldResult<T> = Result<T, String>;

fn text<E: std::error::Error>(error: E) -> String {
    describe(&error)
}

impl World {
    fn new(
        config: Arc<ValidConfig>,
        textures: Arc<TextureSet>,
        base_model: Option<Arc<Model>>,
        learn: bool,
        seed: u64,
    ) -> WorldResult<Self> {
        let (env, agent, intervals) =
            Self::seeded(&config, &textures, base_model.as_deref(), seed)?;
        let pixels = config.config().agent.view * config.config().agent.view;
        Ok(Self {
            config,
            textures,
            base_model,
            learn,
            env,
            agent,
            intervals,
            intervals_begun: 0,
            step: 0,
            frame_spans_reset: false,
            gaze_reset: false,
            left: vec![0.0; pixels],
            right: vec![0.0; pixels],
        })
    }

    /// The world, the agent and the interval stream of seed `seed`: the same world resets,
    /// initial dictionaries and interval draws as `aec train --seed <seed>`.
    fn seeded(
        config: &ValidConfig,
        textures: &TextureSet,
        base_model: Option<&Model>,
        seed: u64,
    ) -> WorldResult<(IcubEnvironment, Agent, RunRng)> {
        let factory = IcubFactory::new(config);
        let env = factory
            .training(seed, Arc::clone(&textures.train[0]), &textures.background)
            .map_err(text)?;
        let agent = match base_model {
            Some(model) => Agent::with_model(config, model.clone()),
            None => Agent::new(config, seed),
        }
        .map_err(text)?;
        Ok((env, agent, stream(seed, names::TRAINING_INTERVALS)))
    }

    fn reseed(&mut self, seed: u64) -> WorldResult<()> {
        let (env, agent, intervals) = Self::seeded(
            &self.config,
            &self.textures,
            self.base_model.as_deref(),
            seed,
        )?;
        self.env = env;
        self.agent = agent;
        self.intervals = intervals;
        self.intervals_begun = 0;
        Ok(())
    }

    /// Starts an interval as the training protocol draws it (section 2.6), changed by `setup`.
    fn begin_interval(&mut self, change: &SetupOverride) -> WorldResult<()> {
        let n = self.textures.train.len();
        let mut setup = self
            .config
            .draw()
            .draw(n, &mut self.intervals)
            .map_err(text)?;
        change.apply(&mut setup, n)?;
        setup.interval = self.intervals_begun;
        self.intervals_begun += 1;
        let texture = Arc::clone(&self.textures.train[setup.texture]);
        self.env.begin_interval(&setup, texture).map_err(text)?;
        self.agent.begin_episode();
        self.step = 0;
        self.frame_spans_reset = false;
        self.gaze_reset = false;
        self.perceive()
    }

    fn perceive(&mut self) -> WorldResult<()> {
        self.env
            .observe(&mut self.left, &mut self.right)
            .map_err(text)?;
        self.agent.perceive(&self.left, &self.right).map_err(text)?;
        Ok(())
    }

    /// One iteration: the coders learn from the last frame (if learning; as `Agent::iterate`),
    /// the command moves the eyes, the world advances, the new frame is encoded.
    fn advance(&mut self, command: EyeCommand) -> WorldResult<()> {
        if self.learn && (self.config.config().agent.learn_reset_frames || !self.frame_spans_reset)
        {
            self.agent.learn_dictionaries().map_err(text)?;
        }
        self.agent.end_iteration();
        self.gaze_reset = self.env.act(command).map_err(text)?;
        self.frame_spans_reset = self.gaze_reset;
        self.step += 1;
        self.perceive()
    }

    /// The actions the agent takes now in testing (`aec test`): each actor's greedy action for
    /// the current state (the features minus the model's running mean with
    /// `agent.feature_centering`), vergence within its joint range with `agent.vergence_mask`.
    fn greedy(&mut self) -> WorldResult<&[usize]> {
        if matches!(self.agent.model().policy, AgentPolicy::Random(_)) {
            return Err(
                "the agent's policy is the random control (agent.policy = \"random\"): \
                        it has no greedy action; sample the action space instead"
                    .to_owned(),
            );
        }
        // A greedy decision draws nothing from its random stream (as `aec figures`' probes).
        let mut unused = stream(0, "python/greedy");
        self.agent
            .decide(&self.env, Mode::Test, &mut unused)
            .map_err(text)?;
        Ok(self.agent.actions())
    }

    fn truncated(&self) -> bool {
        self.step >= self.config.config().training.interval
    }

    fn ground_truth(&self) -> GroundTruth {
        self.env.ground_truth()
    }
}

/// The most worlds one `BinocularWorlds` holds: far more than any machine has cores, and a
/// typo (`num_envs=10**6`) fails with an error instead of exhausting the memory.
const MAX_WORLDS: usize = 1024;

/// N worlds (see the module doc). Not used directly: `aec.BinocularEnv` and
/// `aec.BinocularVectorEnv` are the interface.
#[pyclass(module = "aec._aec", name = "BinocularWorlds")]
pub struct PyBinocularWorlds {
    config: Arc<ValidConfig>,
    worlds: Vec<World>,
}

fn worlds_error(index: usize, message: String) -> PyErr {
    PyValueError::new_err(format!("world {index}: {message}"))
}

impl PyBinocularWorlds {
    /// Runs `f` on every world in parallel, without the GIL.
    fn each(
        &mut self,
        py: Python<'_>,
        f: impl Fn(usize, &mut World) -> WorldResult<()> + Sync,
    ) -> PyResult<()> {
        let worlds = &mut self.worlds;
        let result = py.detach(|| {
            worlds
                .par_iter_mut()
                .enumerate()
                .try_for_each(|(i, w)| f(i, w).map_err(|e| (i, e)))
        });
        result.map_err(|(i, e)| worlds_error(i, e))
    }

    fn joints(&self) -> &[Joint] {
        &self.config.config().agent.joints
    }

    fn command(&self, actions: impl IntoIterator<Item = f64>) -> EyeCommand {
        let mut command = EyeCommand::default();
        for (joint, value) in self.joints().iter().zip(actions) {
            match joint {
                Joint::Pan => command.pan = value,
                Joint::Tilt => command.tilt = value,
                Joint::Vergence => command.vergence = value,
            }
        }
        command
    }
}

#[pymethods]
impl PyBinocularWorlds {
    /// `n` worlds of the configuration `config_toml` (from `resolve_config`); world `i` is
    /// seeded `seed + i`. With `run`, every agent starts from that trained run's model.
    #[new]
    #[pyo3(signature = (config_toml, n=1, seed=0, learn=true, run=None))]
    fn new(
        py: Python<'_>,
        config_toml: &str,
        n: usize,
        seed: u64,
        learn: bool,
        run: Option<PathBuf>,
    ) -> PyResult<Self> {
        if n == 0 || n > MAX_WORLDS {
            return Err(PyValueError::new_err(format!(
                "n (the number of worlds) is {n}, it must be 1 to {MAX_WORLDS} (each world holds \
                 its own agent, ~10 MB)"
            )));
        }
        let valid = Arc::new(
            ExperimentConfig::from_toml(config_toml, "the environment's configuration")
                .map_err(value_error)?,
        );
        let base_model = match run {
            Some(run) => {
                let trained = TrainedRun::open(&run).map_err(value_error)?;
                trained
                    .state
                    .model
                    .check_fits(&valid)
                    .map_err(value_error)?;
                Some(Arc::new(trained.state.model))
            }
            None => None,
        };
        let textures = py.detach(|| shared_textures(&valid)).map_err(value_error)?;
        let worlds = py.detach(|| {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    World::new(
                        Arc::clone(&valid),
                        Arc::clone(&textures),
                        base_model.clone(),
                        learn,
                        seed.wrapping_add(i as u64),
                    )
                    .map_err(|e| (i, e))
                })
                .collect::<Result<Vec<_>, _>>()
        });
        let worlds = worlds.map_err(|(i, e)| worlds_error(i, e))?;
        Ok(Self {
            config: valid,
            worlds,
        })
    }

    /// Worlds.
    fn __len__(&self) -> usize {
        self.worlds.len()
    }

    /// The joints of the actions, in order (`"vergence"`, `"pan"`, `"tilt"`), with each one's
    /// action set (deg for vergence, deg/s^2 for pan and tilt).
    fn action_sets(&self) -> Vec<(String, Vec<f64>)> {
        self.joints()
            .iter()
            .map(|&j| {
                (
                    j.name().to_owned(),
                    self.config.config().actions.of(j).to_vec(),
                )
            })
            .collect()
    }

    /// Side of the square views (px).
    #[getter]
    fn view(&self) -> usize {
        self.config.config().agent.view
    }

    /// Per scale: its name, patches per frame and patch dimension.
    fn scales(&self) -> Vec<(String, usize, usize)> {
        self.config
            .scales()
            .iter()
            .zip(&self.config.config().scales)
            .map(|(scale, c)| (c.name.clone(), scale.patch_count(), scale.layout().dim()))
            .collect()
    }

    /// Per scale: its name and its window in the view, `(x, y, side)` px (top-left corner).
    fn windows(&self) -> Vec<(String, usize, usize, usize)> {
        self.config
            .scales()
            .iter()
            .zip(&self.config.config().scales)
            .map(|(scale, c)| {
                let (x, y) = scale.window_origin();
                (c.name.clone(), x, y, scale.params().window)
            })
            .collect()
    }

    /// The length of the AEC feature vector (all scales' atoms).
    #[getter]
    fn n_features(&self) -> usize {
        self.worlds[0].agent.features().len()
    }

    /// Iterations per interval (an episode ends, truncated, after this many steps).
    #[getter]
    fn interval(&self) -> u64 {
        self.config.config().training.interval
    }

    /// Training textures to draw from.
    #[getter]
    fn n_textures(&self) -> usize {
        self.worlds[0].textures.train.len()
    }

    /// Reseeds the worlds in `seeds` (world `i` with `seeds[i]`, `None` keeps its stream), then
    /// starts a new interval in each world whose `mask` entry is true (all if `mask` is None).
    #[pyo3(signature = (seeds=None, mask=None, options=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: Option<Vec<Option<u64>>>,
        mask: Option<Vec<bool>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<()> {
        let n = self.worlds.len();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        let mask = mask.unwrap_or_else(|| vec![true; n]);
        if seeds.len() != n || mask.len() != n {
            return Err(PyValueError::new_err(format!(
                "seeds and mask need one entry per world ({n})"
            )));
        }
        let change = SetupOverride::from_options(options)?;
        self.each(py, |i, w| {
            if let Some(seed) = seeds[i] {
                w.reseed(seed)?;
            }
            if mask[i] {
                w.begin_interval(&change)?;
            }
            Ok(())
        })
    }

    /// One iteration in every world: `actions` is `(n, joints)` float64, the joint changes in
    /// the order of `action_sets` (deg, deg/s^2). Worlds whose `reset_mask` entry is true start
    /// a new interval instead (Gymnasium's next-step autoreset).
    #[pyo3(signature = (actions, reset_mask=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        reset_mask: Option<Vec<bool>>,
    ) -> PyResult<()> {
        let n = self.worlds.len();
        let joints = self.joints().len();
        let actions = actions
            .cast::<numpy::PyArray2<f64>>()
            .map_err(|_| PyValueError::new_err("actions must be a float64 array (worlds, joints)"))?
            .readonly();
        let actions = actions.as_array();
        if actions.shape() != [n, joints] {
            return Err(PyValueError::new_err(format!(
                "actions has shape {:?}, expected ({n}, {joints})",
                actions.shape()
            )));
        }
        if actions.iter().any(|a| !a.is_finite()) {
            return Err(PyValueError::new_err("actions must be finite"));
        }
        let commands: Vec<EyeCommand> = actions
            .rows()
            .into_iter()
            .map(|row| self.command(row.iter().copied()))
            .collect();
        let mask = reset_mask.unwrap_or_else(|| vec![false; n]);
        if mask.len() != n {
            return Err(PyValueError::new_err(format!(
                "reset_mask needs one entry per world ({n})"
            )));
        }
        let change = SetupOverride::default();
        self.each(py, |i, w| {
            if mask[i] {
                w.begin_interval(&change)
            } else {
                w.advance(commands[i])
            }
        })
    }

    /// Per world, the actions the agent's learner takes for the current observation in testing
    /// (`aec test`): greedy, on the features centred by the model's running mean
    /// (`agent.feature_centering`), the vergence actor restricted to changes within the joint
    /// range (`agent.vergence_mask`). Indices into `action_sets`, int64 `(n, joints)`. Nothing
    /// learns; the learner is the trained run's, or the seed's untrained one without `run`.
    fn greedy_actions<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<i64>>> {
        let (n, joints) = (self.worlds.len(), self.joints().len());
        let mut actions = Vec::with_capacity(n * joints);
        for (i, world) in self.worlds.iter_mut().enumerate() {
            let chosen = world.greedy().map_err(|e| worlds_error(i, e))?;
            actions.extend(chosen.iter().map(|&a| a as i64));
        }
        PyArray1::from_vec(py, actions).reshape([n, joints])
    }

    /// The observations of every world after the last reset or step, batched on the first
    /// axis: `left`, `right` (float32 `(n, view, view)`, in [0, 1]), with `whitened` the
    /// whitened views instead, with `patches` each scale's patches (`patches_<scale>`,
    /// float32 `(n, P, dim)`), with `features` the AEC state (float32 `(n, n_features)`).
    #[pyo3(signature = (whitened=false, patches=false, features=false))]
    fn observations<'py>(
        &self,
        py: Python<'py>,
        whitened: bool,
        patches: bool,
        features: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.worlds.len();
        let view = self.config.config().agent.view;
        let out = PyDict::new(py);
        for (eye, name) in ["left", "right"].into_iter().enumerate() {
            let mut data = Vec::with_capacity(n * view * view);
            for w in &self.worlds {
                let image = if whitened {
                    w.agent.whitened_views()[eye]
                } else if eye == 0 {
                    &w.left
                } else {
                    &w.right
                };
                data.extend_from_slice(image);
            }
            out.set_item(name, PyArray1::from_vec(py, data).reshape([n, view, view])?)?;
        }
        if patches {
            for (index, (name, count, dim)) in self.scales().into_iter().enumerate() {
                let mut data = Vec::with_capacity(n * count * dim);
                for w in &self.worlds {
                    data.extend_from_slice(w.agent.patches(index).unwrap_or_default());
                }
                out.set_item(
                    format!("patches_{name}"),
                    PyArray1::from_vec(py, data).reshape([n, count, dim])?,
                )?;
            }
        }
        if features {
            let k = self.n_features();
            let mut data = Vec::with_capacity(n * k);
            for w in &self.worlds {
                data.extend_from_slice(w.agent.features());
            }
            out.set_item("features", PyArray1::from_vec(py, data).reshape([n, k])?)?;
        }
        Ok(out)
    }

    /// Per world after the last reset or step: `reward` (the AEC reward, `-sum_S e_S` of the
    /// coders' reconstruction errors), `reconstruction_errors` (`(n, scales)`, eq. 2),
    /// `truncated` (the interval is over), `gaze_reset` (a joint left its range and the gaze
    /// was reset), and the ground truth: `vergence_error` (deg, eq. 15), `pan_error` and
    /// `tilt_error` (deg/iteration), `object_distance` (m), `azimuth_error` and
    /// `elevation_error` (deg), `vergence` (deg), `vergence_headroom` (`(n, 2)`: the vergence
    /// changes that keep the vergence within its joint range, deg) and `step` (iterations into
    /// the interval).
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let column =
            |f: &dyn Fn(&World) -> f64| -> Vec<f64> { self.worlds.iter().map(f).collect() };
        let gt: Vec<GroundTruth> = self.worlds.iter().map(World::ground_truth).collect();
        let from_gt = |f: fn(&GroundTruth) -> f64| -> Vec<f64> { gt.iter().map(f).collect() };
        out.set_item(
            "reward",
            PyArray1::from_vec(py, column(&|w| w.agent.perception().reward)),
        )?;
        let scales = self.config.config().scales.len();
        let errors: Vec<f32> = self
            .worlds
            .iter()
            .flat_map(|w| w.agent.perception().errors.iter().copied())
            .collect();
        out.set_item(
            "reconstruction_errors",
            PyArray1::from_vec(py, errors).reshape([self.worlds.len(), scales])?,
        )?;
        let flags = |f: fn(&World) -> bool| -> Vec<bool> { self.worlds.iter().map(f).collect() };
        out.set_item("truncated", PyArray1::from_vec(py, flags(World::truncated)))?;
        out.set_item(
            "gaze_reset",
            PyArray1::from_vec(py, flags(|w| w.gaze_reset)),
        )?;
        out.set_item(
            "vergence_error",
            PyArray1::from_vec(py, from_gt(|g| g.vergence_error_deg)),
        )?;
        out.set_item(
            "pan_error",
            PyArray1::from_vec(py, from_gt(|g| g.pan_velocity_error)),
        )?;
        out.set_item(
            "tilt_error",
            PyArray1::from_vec(py, from_gt(|g| g.tilt_velocity_error)),
        )?;
        out.set_item(
            "object_distance",
            PyArray1::from_vec(py, from_gt(|g| g.object_distance)),
        )?;
        out.set_item(
            "azimuth_error",
            PyArray1::from_vec(py, from_gt(|g| g.azimuth_error_deg)),
        )?;
        out.set_item(
            "elevation_error",
            PyArray1::from_vec(py, from_gt(|g| g.elevation_error_deg)),
        )?;
        out.set_item(
            "vergence",
            PyArray1::from_vec(py, column(&|w| w.env.world().rig().state().vergence)),
        )?;
        let headroom: Vec<f64> = self
            .worlds
            .iter()
            .flat_map(|w| {
                w.env
                    .vergence_headroom()
                    .map_or([f64::NEG_INFINITY, f64::INFINITY], |b| [b.min, b.max])
            })
            .collect();
        out.set_item(
            "vergence_headroom",
            PyArray1::from_vec(py, headroom).reshape([self.worlds.len(), 2])?,
        )?;
        out.set_item(
            "step",
            PyArray1::from_vec(py, self.worlds.iter().map(|w| w.step).collect::<Vec<u64>>()),
        )?;
        Ok(out)
    }
}
