//! `shoal._shoal`: the native half of the Python package. It holds the batched CPU environment
//! (`sim::env::BatchedEnv`), trained policies (`learn::policy`) and the open-loop simulator
//! (`sim::simulate`), and moves whole batches across as NumPy arrays with the GIL released while
//! Rust steps. The Gymnasium API (`shoal.FormationVecEnv`), role names and spaces live in Python
//! (`python/shoal/`); this layer stays flat arrays and plain types.
//!
//! Every input error of the Rust side (a config key, a policy folder, a schedule) arrives as
//! `ValueError` with the same one-line message the CLI prints.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use shoal::config::{Config, Overrides, role_of};
use shoal::error::InputError;
use shoal::sim::env::BatchedEnv;

fn value_error(e: InputError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The resolved configuration: `config` (a TOML file, or the embedded default), then `seed`,
/// `num_envs` and `--set`-style overrides, validated as the CLI validates them.
fn resolve(
    config: Option<PathBuf>,
    num_envs: Option<u32>,
    seed: Option<u64>,
    sets: Vec<String>,
) -> PyResult<Config> {
    let o = Overrides {
        seed,
        envs: num_envs,
        sets,
        ..Default::default()
    };
    Config::resolve(config.as_deref(), &o).map_err(value_error)
}

/// `num_envs` formations stepped together on the CPU reference (rayon threads).
#[pyclass(module = "shoal._shoal")]
struct BatchedEnvCore {
    cfg: Config,
    threads: usize,
    env: BatchedEnv,
}

#[pymethods]
impl BatchedEnvCore {
    #[new]
    #[pyo3(signature = (config=None, num_envs=None, seed=None, sets=Vec::new(), threads=0))]
    fn new(
        config: Option<PathBuf>,
        num_envs: Option<u32>,
        seed: Option<u64>,
        sets: Vec<String>,
        threads: usize,
    ) -> PyResult<Self> {
        if threads > shoal::sim::env::MAX_THREADS {
            return Err(PyValueError::new_err(format!(
                "threads: must be in [0, {}] (0 = one per core; got {threads})",
                shoal::sim::env::MAX_THREADS
            )));
        }
        let cfg = resolve(config, num_envs, seed, sets)?;
        let env = BatchedEnv::new(&cfg, cfg.envs as usize, threads).map_err(value_error)?;
        Ok(BatchedEnvCore { cfg, threads, env })
    }

    /// Rows stepped together.
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.len()
    }

    /// Vehicles per formation.
    #[getter]
    fn nveh(&self) -> usize {
        self.env.params().nveh
    }

    /// Observation length of each vehicle.
    #[getter]
    fn obs_dims(&self) -> Vec<usize> {
        self.env.params().obs_dim.clone()
    }

    /// Offset of each vehicle's observation in a row of the flat observation array.
    #[getter]
    fn obs_offsets(&self) -> Vec<usize> {
        self.env.params().obs_offset.clone()
    }

    /// The learner role of each vehicle: 0 leader, 1 left follower, 2 right follower.
    #[getter]
    fn roles(&self) -> Vec<usize> {
        (0..self.env.params().nveh)
            .map(|v| role_of(&self.cfg, v))
            .collect()
    }

    /// Seconds between decisions.
    #[getter]
    fn decision_interval(&self) -> f32 {
        self.cfg.env.decision_interval
    }

    /// Decisions per episode before truncation.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.cfg.env.max_steps
    }

    /// The run seed the generator is keyed by.
    #[getter]
    fn seed(&self) -> u64 {
        self.cfg.seed
    }

    /// The resolved configuration as TOML.
    fn config_toml(&self) -> String {
        self.cfg.to_toml()
    }

    /// Starts every row afresh; with `seed`, rebuilds the batch keyed by that seed (so the same
    /// seed gives the same episodes). Returns the observations, `num_envs × obs_row`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        match seed {
            Some(s) => {
                let mut cfg = self.cfg.clone();
                cfg.seed = s;
                let (n, threads) = (self.env.len(), self.threads);
                self.env = py
                    .detach(|| BatchedEnv::new(&cfg, n, threads))
                    .map_err(value_error)?;
                self.cfg = cfg;
            }
            None => py.detach(|| self.env.reset_all()),
        }
        let p = self.env.params();
        let obs = self.env.output().obs.clone();
        Ok(Array2::from_shape_vec((self.env.len(), p.obs_row), obs)
            .expect("obs shape")
            .into_pyarray(py))
    }

    /// One decision for every row. `actions` is `num_envs × nveh × 2` in [-1, 1] (thrust, rudder;
    /// clamped). Returns `(obs, final_obs, reward, terminated, truncated, events, episode_return,
    /// episode_length)`: observations after the same-step reset, those of the state each row
    /// reached, reward per vehicle, the two end flags kept apart, the event bits, and the return
    /// and length of episodes that ended at this step (0 elsewhere).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray3<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<u32>>,
    )> {
        let (n, nveh, row) = (
            self.env.len(),
            self.env.params().nveh,
            self.env.params().obs_row,
        );
        let shape = actions.shape();
        if shape != [n, nveh, 2] {
            return Err(PyValueError::new_err(format!(
                "actions: expected shape ({n}, {nveh}, 2) (num_envs, vehicles, [thrust, rudder]), got {shape:?}"
            )));
        }
        let a: Vec<f32> = match actions.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        if let Some(i) = a.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "actions: non-finite value in env {} vehicle {}",
                i / (nveh * 2),
                (i / 2) % nveh
            )));
        }
        let env = &mut self.env;
        let out = py.detach(|| {
            let o = env.step(&a);
            Step {
                obs: o.obs.clone(),
                final_obs: o.final_obs.clone(),
                reward: o.reward.clone(),
                terminated: o.terminated.clone(),
                truncated: o.truncated.clone(),
                events: o.events.clone(),
                episode_return: o.episode_return.clone(),
                episode_length: o.episode_length.clone(),
            }
        });
        if let Some(i) = out
            .events
            .iter()
            .position(|e| e & shoal::sim::env::event::NONFINITE != 0)
        {
            return Err(PyValueError::new_err(format!(
                "non-finite vehicle state in env {i}: the physics diverged (check vehicle.dt and the coefficients)"
            )));
        }
        let m2 = |v: Vec<f32>, c: usize| {
            Array2::from_shape_vec((n, c), v)
                .expect("shape")
                .into_pyarray(py)
        };
        Ok((
            m2(out.obs, row),
            m2(out.final_obs, row),
            m2(out.reward, nveh),
            Array1::from_vec(out.terminated).into_pyarray(py),
            Array1::from_vec(out.truncated).into_pyarray(py),
            Array1::from_vec(out.events).into_pyarray(py),
            m2(out.episode_return, nveh),
            Array1::from_vec(out.episode_length).into_pyarray(py),
        ))
    }
}

/// The parts of a step's output that cross to Python (not the reward terms).
struct Step {
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    events: Vec<u32>,
    episode_return: Vec<f32>,
    episode_length: Vec<u32>,
}

/// The uniform random actions `trainer rollout` flies at batched step `step` (1-based) of a run
/// with `seed`: `n × nveh × 2` in [-1, 1].
#[pyfunction]
fn random_actions<'py>(
    py: Python<'py>,
    seed: u64,
    step: u32,
    n: usize,
    nveh: usize,
) -> Bound<'py, PyArray3<f32>> {
    let mut out = vec![0.0; n * nveh * 2];
    shoal::sim::env::random_actions(seed, step, n, nveh, &mut out);
    Array3::from_shape_vec((n, nveh, 2), out)
        .expect("shape")
        .into_pyarray(py)
}

/// A trained policy: a shipped policy folder, a run directory (its best checkpoint on validation,
/// else its latest) or one checkpoint.
#[pyclass(module = "shoal._shoal")]
struct PolicyCore {
    policy: shoal::learn::policy::Policy,
    device: burn::tensor::Device,
}

#[pymethods]
impl PolicyCore {
    #[new]
    fn new(dir: PathBuf) -> PyResult<Self> {
        let device = burn::tensor::Device::flex();
        let policy =
            shoal::learn::policy::load_as(&dir, &device, "Policy.load").map_err(value_error)?;
        Ok(PolicyCore { policy, device })
    }

    /// The configuration it was trained with, as TOML.
    fn config_toml(&self) -> String {
        self.policy.meta.config.to_toml()
    }

    /// Observation length of each role (leader, left, right).
    #[getter]
    fn role_dims(&self) -> Vec<usize> {
        shoal::learn::policy::role_dims(&self.policy.meta.config).to_vec()
    }

    /// Batched steps it trained for.
    #[getter]
    fn steps(&self) -> u64 {
        self.policy.meta.steps
    }

    /// The deterministic actions of role `role` (0 leader, 1 left, 2 right) for `obs`, one row per
    /// vehicle: `rows × 2` in [-1, 1] (thrust, rudder).
    fn act<'py>(
        &self,
        py: Python<'py>,
        role: usize,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        use burn::tensor::{Tensor, TensorData};
        if role > 2 {
            return Err(PyValueError::new_err(format!(
                "role: must be 0 (leader), 1 (left) or 2 (right) (got {role})"
            )));
        }
        let dim = shoal::learn::policy::role_dims(&self.policy.meta.config)[role];
        let [rows, cols] = [obs.shape()[0], obs.shape()[1]];
        if cols != dim {
            return Err(PyValueError::new_err(format!(
                "obs: role {} expects {dim} values per row, got {cols}",
                shoal::config::ROLES[role]
            )));
        }
        let x: Vec<f32> = obs.as_array().iter().copied().collect();
        let (policy, device) = (&self.policy, &self.device);
        let y: Vec<f32> = py.detach(|| {
            let t = Tensor::<2>::from_data(TensorData::new(x, [rows, cols]), device);
            policy
                .act(role, t)
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32 actions")
        });
        Ok(Array2::from_shape_vec((rows, 2), y)
            .expect("shape")
            .into_pyarray(py))
    }
}

/// One vehicle, open loop, from rest at the origin, as `trainer simulate`: `schedule` rows
/// `(t_end, x_prop N, rudder deg)`; returns rows `(t, x, y, psi, u, v, r)`.
#[pyfunction]
#[pyo3(signature = (schedule, preset="paper", dt=0.1, current=(0.0, 0.0)))]
fn simulate<'py>(
    py: Python<'py>,
    schedule: PyReadonlyArray2<'py, f64>,
    preset: &str,
    dt: f32,
    current: (f32, f32),
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    use shoal::sim::simulate as sim;
    use shoal::sim::vehicle::Preset;
    if !(dt.is_finite() && (sim::MIN_DT..=sim::MAX_DT).contains(&dt)) {
        return Err(PyValueError::new_err(format!(
            "dt: must be in [{}, {}] s (got {dt})",
            sim::MIN_DT,
            sim::MAX_DT
        )));
    }
    let preset = match preset {
        "paper" => Preset::Paper,
        "prestero" => Preset::Prestero,
        other => {
            return Err(PyValueError::new_err(format!(
                "preset: expected \"paper\" or \"prestero\" (got {other:?})"
            )));
        }
    };
    if schedule.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "schedule: expected rows (t_end, x_prop, rudder_deg), got {} columns",
            schedule.shape()[1]
        )));
    }
    // The CLI's parser checks the schedule (limits, order, length), so both refuse the same rows.
    let a = schedule.as_array();
    let text: String = a
        .rows()
        .into_iter()
        .map(|r| format!("{},{},{}\n", r[0], r[1], r[2]))
        .collect();
    let segs = sim::parse_schedule(&text, "schedule", dt).map_err(value_error)?;
    let cur = sim::parse_current(&format!("{},{}", current.0, current.1)).map_err(value_error)?;
    let plant = sim::plant_of(preset);
    let rows = py.detach(|| sim::simulate(&plant, &segs, dt, cur));
    let mut flat = Vec::with_capacity(rows.len() * 7);
    for (t, s) in &rows {
        if s.iter().any(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "the state became non-finite at t = {t} s (check dt)"
            )));
        }
        flat.push(*t);
        flat.extend_from_slice(s);
    }
    Ok(Array2::from_shape_vec((rows.len(), 7), flat)
        .expect("shape")
        .into_pyarray(py))
}

/// The crate version of the Rust side.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _shoal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<BatchedEnvCore>()?;
    m.add_class::<PolicyCore>()?;
    m.add_function(wrap_pyfunction!(random_actions, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
