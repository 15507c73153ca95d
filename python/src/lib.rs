//! `flightschool._core`: the Rust side of the Python package. Thin wrappers over the crate's
//! worlds ([`World`], [`VecEnv`] with its autoreset rule), its config loader (the same
//! `section.key=value` overrides as `--set`) and its checkpoint loader. The Gymnasium classes
//! are written in Python on top of these (`python/flightschool/`). Each world also shows what
//! a replay draws of it ([`ReplayView`]), which the Python side renders as an image.

use flightschool::checkpoint::load_policy;
use flightschool::config::Config;
use flightschool::parallel::Lanes;
use flightschool::policy::ActorCritic;
use flightschool::snapshot::Snapshot;
use flightschool::worlds::{kind, make_world, ActionSpace, Outcome, ReplayView, VecEnv, World};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

/// Resolves a config as the command line does: `config` (a TOML file), or `config_text` (TOML
/// itself, e.g. a checkpoint's resolved config), or the embedded default that `train` uses, then
/// `overrides` (`section.key=value`), then the world `env` when given. `evaluation` turns the
/// training-only curricula off, as held-out evaluation does.
fn resolve_config(
    env: Option<&str>,
    config: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    evaluation: bool,
) -> PyResult<Config> {
    let mut overrides = overrides;
    if let Some(name) = env {
        overrides.push(format!("env.name=\"{name}\""));
    }
    let resolved = match (config, config_text) {
        (Some(path), _) => flightschool::memory::load_config(Some(Path::new(path)), &overrides),
        (None, Some(text)) => {
            flightschool::memory::config_from_toml_str(text, "<config text>", &overrides)
        }
        (None, None) => flightschool::memory::load_config(None, &overrides),
    };
    let config = resolved.map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(if evaluation {
        config.for_evaluation()
    } else {
        config
    })
}

/// A world's action space as a tuple the Python side turns into a Gymnasium space:
/// `("multi_binary", n, [], [])`, `("discrete", n, [], [])` or `("box", n, low, high)`.
fn space_tuple(space: &ActionSpace) -> (&'static str, usize, Vec<f32>, Vec<f32>) {
    match space {
        ActionSpace::MultiBinary(n) => ("multi_binary", *n, vec![], vec![]),
        ActionSpace::Discrete(n) => ("discrete", *n, vec![], vec![]),
        ActionSpace::Box { low, high } => ("box", low.len(), low.clone(), high.clone()),
    }
}

/// The index of `outcome` in [`Outcome::ALL`], or −1 for none.
fn outcome_code(outcome: Option<Outcome>) -> i8 {
    outcome
        .and_then(|o| Outcome::ALL.iter().position(|&x| x == o))
        .map_or(-1, |i| i as i8)
}

/// A plain value that travels to Python as its native-endian bytes.
trait Pod: Copy {
    /// Bytes per value.
    const SIZE: usize;
    /// Writes the value's bytes into `out` (`SIZE` long).
    fn put(self, out: &mut [u8]);
}

macro_rules! pod {
    ($($t:ty),*) => {$(
        impl Pod for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut [u8]) {
                out.copy_from_slice(&self.to_ne_bytes());
            }
        }
    )*};
}
pod!(f32, i8, u32);

impl Pod for bool {
    const SIZE: usize = 1;
    fn put(self, out: &mut [u8]) {
        out[0] = self as u8;
    }
}

/// `values` as one new `bytearray` (one copy), which the Python side views with
/// `numpy.frombuffer` without copying again: a writable array that Rust never touches later.
fn bytes<'py, T: Pod>(
    py: Python<'py>,
    values: impl ExactSizeIterator<Item = T>,
) -> PyResult<Bound<'py, PyByteArray>> {
    PyByteArray::new_with(py, values.len() * T::SIZE, |buf| {
        for (chunk, v) in buf.chunks_exact_mut(T::SIZE).zip(values) {
            v.put(chunk);
        }
        Ok(())
    })
}

/// The native-endian `float32` values of a `bytes` object, as the Python side sends arrays
/// (`numpy.ndarray.tobytes()`: the stable ABI has no buffer protocol before Python 3.11).
fn floats(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
    let raw = obj.cast::<PyBytes>()?.as_bytes();
    if !raw.len().is_multiple_of(4) {
        return Err(PyValueError::new_err(format!(
            "expected float32 bytes, got {} bytes",
            raw.len()
        )));
    }
    Ok(raw
        .chunks_exact(4)
        .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Locks a wrapper's state (a panic elsewhere never poisons it for good).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// An error of the crate as a Python `RuntimeError`.
fn runtime(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// Checks that a flat action buffer has `expected` values.
fn check_len(found: usize, expected: usize, what: &str) -> PyResult<()> {
    if found != expected {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {expected} action values, got {found}"
        )));
    }
    Ok(())
}

/// The description every world wrapper shares.
fn describe<'py, W: World + ?Sized>(
    py: Python<'py>,
    config: &Config,
    world: &W,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("env", config.env.name.as_str())?;
    d.set_item("obs_dim", world.obs_dim())?;
    d.set_item("action_space", space_tuple(&world.action_space()))?;
    d.set_item("reward_terms", world.reward_terms().to_vec())?;
    d.set_item("config", config.to_toml())?;
    Ok(d)
}

/// One world of the config's kind, as a replay views it (the same world [`make_world`] builds).
fn make_view(config: &Config) -> Box<dyn ReplayView> {
    (kind(config.env.name).make)(config)
}

/// `(scene, control_dt)`: what every episode of the config's world shares, as the replay's JSON
/// (`dim`, extent, obstacles, vehicle, actuators), and the seconds per control step.
fn scene_of(config: &Config) -> (String, f32) {
    let world = make_view(config);
    (world.scene(config).to_string(), world.control_dt())
}

/// What a replay draws of `world` now, after a step with `action` (empty after a reset), with
/// its episode's geometry (JSON, read at the reset): `pos`, `angle`, `quat`, `speed`,
/// `tilt_deg`, `act`, `fuel` and `target` (`None` where the world has none), `geometry`.
fn view_dict<'py>(
    py: Python<'py>,
    world: &dyn ReplayView,
    action: &[f32],
    geometry: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let v = world.sample(action);
    let d = PyDict::new(py);
    d.set_item("pos", v.pos.to_vec())?;
    d.set_item("angle", v.angle)?;
    d.set_item("quat", v.quat.to_vec())?;
    d.set_item("speed", v.speed)?;
    d.set_item("tilt_deg", v.tilt_deg)?;
    d.set_item("act", v.act.to_vec())?;
    d.set_item("fuel", v.fuel)?;
    d.set_item("target", v.target.map(|t| t.to_vec()))?;
    d.set_item("geometry", geometry)?;
    Ok(d)
}

/// The state of one world: the world itself, the generator its episode seeds come from, and
/// what its view needs (the episode's geometry, the latest action).
struct OneWorld {
    world: Box<dyn ReplayView>,
    rng: ChaCha8Rng,
    obs: Vec<f32>,
    geometry: String,
    action: Vec<f32>,
}

/// One world, reset and stepped by hand (what `gymnasium.Env` wraps). Episode seeds are drawn
/// exactly as a one-world `VecEnv` draws them: `reset(seed)` restarts the stream from `seed`
/// and takes its first draw; every later `reset(None)` takes the next draw.
#[pyclass(module = "flightschool._core")]
struct SingleWorld {
    config: Config,
    state: Mutex<OneWorld>,
}

#[pymethods]
impl SingleWorld {
    /// Builds the world `env` of a config resolved as [`resolve_config`] describes.
    #[new]
    #[pyo3(signature = (env=None, config=None, config_text=None, overrides=Vec::new(), evaluation=false))]
    fn new(
        env: Option<&str>,
        config: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
        evaluation: bool,
    ) -> PyResult<Self> {
        let config = resolve_config(env, config, config_text, overrides, evaluation)?;
        let world = make_view(&config);
        let obs = vec![0.0; world.obs_dim()];
        Ok(SingleWorld {
            config,
            state: Mutex::new(OneWorld {
                world,
                rng: ChaCha8Rng::seed_from_u64(rand::random()),
                obs,
                geometry: "{}".to_string(),
                action: Vec::new(),
            }),
        })
    }

    /// `(scene, control_dt)`: the world's scene JSON and its seconds per control step.
    fn scene(&self) -> (String, f32) {
        scene_of(&self.config)
    }

    /// What a replay draws of the world now (see [`view_dict`]).
    fn view<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = lock(&self.state);
        view_dict(py, s.world.as_ref(), &s.action, &s.geometry)
    }

    /// The world's name, observation size, action space, reward term names and resolved config.
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = lock(&self.state);
        describe(py, &self.config, s.world.as_ref())
    }

    /// Starts an episode (seed stream restarted from `seed` when given); returns the first
    /// observation's `float32` bytes.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyByteArray>> {
        let mut guard = lock(&self.state);
        let s = &mut *guard;
        if let Some(seed) = seed {
            s.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let episode_seed = s.rng.random::<u64>();
        s.world.reset(episode_seed, &mut s.obs);
        s.geometry = s.world.episode_geometry().to_string();
        s.action.clear();
        bytes(py, s.obs.iter().copied())
    }

    /// One step with `action` (`float32` bytes): `(obs, reward, terminated, truncated,
    /// terms, outcome, success, targets)`, where `obs` and `terms` (the named reward terms) are
    /// `float32` bytes and `outcome` indexes `OUTCOMES` (−1: none).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyByteArray>,
        f32,
        bool,
        bool,
        Bound<'py, PyByteArray>,
        i8,
        bool,
        u32,
    )> {
        let action = floats(action)?;
        let mut guard = lock(&self.state);
        let s = &mut *guard;
        check_len(action.len(), s.world.action_space().width(), "step")?;
        let step = s.world.step(&action, &mut s.obs);
        let k = s.world.reward_terms().len();
        s.action = action;
        Ok((
            bytes(py, s.obs.iter().copied())?,
            step.reward,
            step.terminated,
            step.truncated,
            bytes(py, step.info.terms[..k].iter().copied())?,
            outcome_code(step.info.outcome),
            step.info.success,
            step.info.targets,
        ))
    }
}

/// Many worlds in one Rust `VecEnv`: one call steps them all, resets the ones that ended (the
/// Stable-Baselines3 rule: the last observation goes to `final_obs`, `obs` holds the next
/// episode's first) and returns whole-batch numpy arrays.
#[pyclass(module = "flightschool._core")]
struct VecWorld {
    config: Config,
    num_envs: usize,
    lanes: Option<Arc<Lanes>>,
    env: Mutex<VecEnv>,
    /// Per world, a copy rebuilt for its view (see [`VecWorld::view`]); `None` until asked.
    shadows: Mutex<Vec<Option<Shadow>>>,
    /// Per world, its own stream of episode seeds, once [`VecWorld::reset_each`] asked for
    /// them (the seeding of Stable-Baselines3's `DummyVecEnv`); `None`: one stream for all.
    streams: Mutex<Option<Vec<ChaCha8Rng>>>,
}

/// A copy of one world of a [`VecWorld`] that follows it for its view: reset from the same
/// episode seed and stepped with the same actions (worlds are deterministic).
struct Shadow {
    world: Box<dyn ReplayView>,
    seed: u64,
    /// Action values applied since the reset.
    applied: usize,
    geometry: String,
}

impl VecWorld {
    /// A fresh `VecEnv` of `num_envs` worlds, seeded from `seed`.
    fn build(&self, seed: u64) -> VecEnv {
        VecEnv::from_config(&self.config, self.num_envs, seed, self.lanes.clone())
    }

    /// Steps every world with its row of `actions` (`float32` bytes), resets the ended ones
    /// (from their own streams after [`VecWorld::reset_each`]) and hands back the vector.
    fn advance(
        &self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
    ) -> PyResult<MutexGuard<'_, VecEnv>> {
        let actions = floats(actions)?;
        let mut guard = lock(&self.env);
        let env = &mut *guard;
        check_len(
            actions.len(),
            self.num_envs * env.action_space().width(),
            "step",
        )?;
        py.detach(|| env.step(&actions));
        env.take_finished();
        if let Some(streams) = lock(&self.streams).as_mut() {
            // The vector reset the ended worlds from its one stream: start them again from theirs.
            for (i, stream) in streams.iter_mut().enumerate() {
                if env.done(i) {
                    env.reset_world(i, stream.random::<u64>());
                }
            }
        }
        Ok(guard)
    }
}

#[pymethods]
impl VecWorld {
    /// `num_envs` copies of the world `env` of a config resolved as [`resolve_config`]
    /// describes, stepped on `threads` threads (1: the calling thread).
    #[new]
    #[pyo3(signature = (num_envs, env=None, config=None, config_text=None, overrides=Vec::new(), evaluation=false, threads=1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_envs: usize,
        env: Option<&str>,
        config: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
        evaluation: bool,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err(
                "num_envs: expected an integer >= 1, got 0",
            ));
        }
        let config = resolve_config(env, config, config_text, overrides, evaluation)?;
        let lanes = if threads > 1 {
            Some(Arc::new(
                Lanes::new(threads).map_err(PyRuntimeError::new_err)?,
            ))
        } else {
            None
        };
        let env = VecEnv::from_config(&config, num_envs, rand::random(), lanes.clone());
        Ok(VecWorld {
            config,
            num_envs,
            lanes,
            env: Mutex::new(env),
            shadows: Mutex::new((0..num_envs).map(|_| None).collect()),
            streams: Mutex::new(None),
        })
    }

    /// Resets every world from its own stream of episode seeds, as one `World` per process
    /// seeded on its own would be (and as Stable-Baselines3's `DummyVecEnv` seeds its envs):
    /// world `i`'s stream restarts from `seeds[i]` where given and continues otherwise, and
    /// from now on each world's later episodes draw their seeds from its stream too. Returns
    /// the first observations (`num_envs × obs_dim` `float32` bytes).
    fn reset_each<'py>(
        &self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
    ) -> PyResult<Bound<'py, PyByteArray>> {
        if seeds.len() != self.num_envs {
            return Err(PyValueError::new_err(format!(
                "reset_each: expected {} seeds, got {}",
                self.num_envs,
                seeds.len()
            )));
        }
        let mut guard = lock(&self.env);
        let env = &mut *guard;
        let mut streams = lock(&self.streams);
        let streams = streams.get_or_insert_with(|| {
            (0..self.num_envs)
                .map(|_| ChaCha8Rng::seed_from_u64(rand::random()))
                .collect()
        });
        for (i, (stream, seed)) in streams.iter_mut().zip(seeds).enumerate() {
            if let Some(seed) = seed {
                *stream = ChaCha8Rng::seed_from_u64(seed);
            }
            env.reset_world(i, stream.random::<u64>());
        }
        lock(&self.shadows).iter_mut().for_each(|s| *s = None);
        bytes(py, env.obs.iter().copied())
    }

    /// `(scene, control_dt)`: the world's scene JSON and its seconds per control step.
    fn scene(&self) -> (String, f32) {
        scene_of(&self.config)
    }

    /// What a replay draws of world `index` now (see [`view_dict`]). The vector's worlds keep
    /// no view, so a copy follows each one asked for: reset from its episode's seed and stepped
    /// with the actions taken since (as resuming a run rebuilds them), only the new ones when
    /// it is asked again in the same episode.
    fn view<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        if index >= self.num_envs {
            return Err(PyValueError::new_err(format!(
                "view: world {index} of {}",
                self.num_envs
            )));
        }
        let mut saved = Snapshot::new();
        lock(&self.env).save_state(&mut saved, "");
        let seeds = saved.get::<u64>("episode_seeds").map_err(runtime)?;
        let counts = saved.get::<u64>("episode_action_counts").map_err(runtime)?;
        let actions = saved.get::<f32>("episode_actions").map_err(runtime)?;
        let start = counts[..index].iter().sum::<u64>() as usize;
        let episode = &actions[start..start + counts[index] as usize];
        let strength = if saved.contains("episode_strengths") {
            saved.get::<f32>("episode_strengths").map_err(runtime)?[index]
        } else {
            1.0
        };
        let mut shadows = lock(&self.shadows);
        let slot = &mut shadows[index];
        let fresh = match slot {
            Some(s) => s.seed != seeds[index] || s.applied > episode.len(),
            None => true,
        };
        if fresh {
            let mut world = make_view(&self.config);
            world.set_randomize_strength(strength);
            let mut obs = vec![0.0; world.obs_dim()];
            world.reset(seeds[index], &mut obs);
            let geometry = world.episode_geometry().to_string();
            *slot = Some(Shadow {
                world,
                seed: seeds[index],
                applied: 0,
                geometry,
            });
        }
        let shadow = slot.as_mut().expect("a shadow was just built");
        let width = shadow.world.action_space().width();
        let mut obs = vec![0.0; shadow.world.obs_dim()];
        for action in episode[shadow.applied..].chunks(width) {
            shadow.world.step(action, &mut obs);
        }
        shadow.applied = episode.len();
        let last = &episode[episode.len().saturating_sub(width)..];
        view_dict(py, shadow.world.as_ref(), last, &shadow.geometry)
    }

    /// The world's name, observation size, action space, reward term names and resolved config.
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let world = make_world(&self.config);
        describe(py, &self.config, world.as_ref())
    }

    /// Rebuilds every world and resets them from episode seeds drawn from `seed` (as
    /// training's `VecEnv` does); returns the first observations (`num_envs × obs_dim`
    /// `float32` bytes, row-major).
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyByteArray>> {
        let env = py.detach(|| self.build(seed));
        let mut guard = lock(&self.env);
        *guard = env;
        lock(&self.shadows).iter_mut().for_each(|s| *s = None);
        *lock(&self.streams) = None;
        bytes(py, guard.obs.iter().copied())
    }

    /// Steps every world with its row of `actions` (`float32` bytes, `num_envs × action
    /// width`): `(obs, rewards, terminated, truncated, terms, outcomes, success, targets,
    /// final_obs)` as bytes (`float32`, `float32`, `bool`, `bool`, `float32` `num_envs ×
    /// terms`, `int8`, `bool`, `uint32`, `float32`). `final_obs` rows are meaningful where an
    /// episode ended; `outcomes` index `OUTCOMES` (−1: none).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
    )> {
        let guard = self.advance(py, actions)?;
        let env = &*guard;
        let k = env.reward_terms().len();
        let steps = &env.steps;
        let terms = steps.iter().flat_map(|s| s.info.terms[..k].iter().copied());
        let terms: Vec<f32> = terms.collect();
        Ok((
            bytes(py, env.obs.iter().copied())?,
            bytes(py, steps.iter().map(|s| s.reward))?,
            bytes(py, steps.iter().map(|s| s.terminated))?,
            bytes(py, steps.iter().map(|s| s.truncated))?,
            bytes(py, terms.into_iter())?,
            bytes(py, steps.iter().map(|s| outcome_code(s.info.outcome)))?,
            bytes(py, steps.iter().map(|s| s.info.success))?,
            bytes(py, steps.iter().map(|s| s.info.targets))?,
            bytes(py, env.final_obs.iter().copied())?,
        ))
    }

    /// Steps as [`VecWorld::step`] does and returns what Stable-Baselines3's `VecEnv` reads,
    /// shaped for the usual step where no episode ended: `(obs, rewards, dones, terms, ended)`,
    /// the first four as bytes (`float32`, `float32`, `bool`, `float32` `num_envs × terms`),
    /// `ended` one `(world, time_limit, final_obs, outcome, success, targets)` per world whose
    /// episode ended (`time_limit`: truncated and not terminated; `final_obs` as `float32`
    /// bytes; `outcome` indexes `OUTCOMES`, −1: none).
    #[allow(clippy::type_complexity)]
    fn step_ends<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Bound<'py, PyByteArray>,
        Vec<(usize, bool, Bound<'py, PyByteArray>, i8, bool, u32)>,
    )> {
        let guard = self.advance(py, actions)?;
        let env = &*guard;
        let (d, k) = (env.obs_dim(), env.reward_terms().len());
        let steps = &env.steps;
        let mut ended = Vec::new();
        for (i, s) in steps.iter().enumerate() {
            if s.terminated || s.truncated {
                let last = env.final_obs[i * d..(i + 1) * d].iter().copied();
                ended.push((
                    i,
                    s.truncated && !s.terminated,
                    bytes(py, last)?,
                    outcome_code(s.info.outcome),
                    s.info.success,
                    s.info.targets,
                ));
            }
        }
        let terms = steps.iter().flat_map(|s| s.info.terms[..k].iter().copied());
        Ok((
            bytes(py, env.obs.iter().copied())?,
            bytes(py, steps.iter().map(|s| s.reward))?,
            bytes(py, steps.iter().map(|s| s.terminated || s.truncated))?,
            bytes(py, terms.collect::<Vec<f32>>().into_iter())?,
            ended,
        ))
    }
}

/// A trained flightschool policy loaded from its checkpoint.
#[pyclass(module = "flightschool._core")]
struct Policy {
    config: Config,
    metadata: BTreeMap<String, String>,
    state: Mutex<(ActorCritic, ChaCha8Rng, Vec<f32>)>,
}

impl Policy {
    /// Normalises raw observations (`batch × obs_dim`) as the checkpoint's normaliser does.
    fn prepared(
        &self,
        obs: &[f32],
    ) -> PyResult<MutexGuard<'_, (ActorCritic, ChaCha8Rng, Vec<f32>)>> {
        let mut guard = lock(&self.state);
        let (policy, _, buf) = &mut *guard;
        if obs.is_empty() || !obs.len().is_multiple_of(policy.obs_dim) {
            return Err(PyValueError::new_err(format!(
                "observations: expected rows of {} values, got {} values",
                policy.obs_dim,
                obs.len()
            )));
        }
        policy.prepare_obs(obs, false, buf);
        Ok(guard)
    }
}

#[pymethods]
impl Policy {
    /// Loads the checkpoint at `path`; `seed` seeds the sampling of stochastic actions.
    #[new]
    #[pyo3(signature = (path, seed=0))]
    fn new(path: &str, seed: u64) -> PyResult<Self> {
        let (policy, config, ckpt) =
            load_policy(Path::new(path)).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Policy {
            config,
            metadata: ckpt.metadata,
            state: Mutex::new((policy, ChaCha8Rng::seed_from_u64(seed), Vec::new())),
        })
    }

    /// The world, observation size, action space, distribution, resolved config and the
    /// checkpoint's metadata.
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = lock(&self.state);
        let d = PyDict::new(py);
        d.set_item("env", self.config.env.name.as_str())?;
        d.set_item("obs_dim", s.0.obs_dim)?;
        d.set_item("action_space", space_tuple(&s.0.action_space))?;
        d.set_item("kind", s.0.kind.as_str())?;
        d.set_item("config", self.config.to_toml())?;
        d.set_item("metadata", self.metadata.clone())?;
        Ok(d)
    }

    /// Actions for raw observations (`float32` bytes, `batch × obs_dim`), as the world takes
    /// them (`float32` bytes, `batch × action width`, clipped to the action space): the
    /// deterministic ones, or samples.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        deterministic: bool,
    ) -> PyResult<Bound<'py, PyByteArray>> {
        let obs = floats(obs)?;
        let mut guard = self.prepared(&obs)?;
        let (policy, rng, buf) = &mut *guard;
        let out = policy
            .act(buf, deterministic, rng)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let mut actions = out.actions;
        policy.clip_actions(&mut actions);
        bytes(py, actions.into_iter())
    }

    /// `(params, values)` for raw observations (`float32` bytes, `batch × obs_dim`), as
    /// `flightschool act` prints them, as `float32` bytes: per row the action probabilities (or
    /// Gaussian means then stds), and V(s).
    fn distribution<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyByteArray>, Bound<'py, PyByteArray>)> {
        let obs = floats(obs)?;
        let guard = self.prepared(&obs)?;
        let (policy, _, buf) = &*guard;
        let (params, values) = policy
            .distribution(buf)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let params = params.into_iter().flatten().collect::<Vec<f32>>();
        Ok((
            bytes(py, params.into_iter())?,
            bytes(py, values.into_iter())?,
        ))
    }
}

/// The Rust core of the `flightschool` Python package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<SingleWorld>()?;
    m.add_class::<VecWorld>()?;
    m.add_class::<Policy>()?;
    let outcomes: Vec<&str> = Outcome::ALL.iter().map(|o| o.as_str()).collect();
    m.add("OUTCOMES", outcomes)?;
    m.add("MAX_REWARD_TERMS", flightschool::worlds::MAX_REWARD_TERMS)?;
    Ok(())
}
