//! `marl._core`: Python bindings of the `cdpr` core.
//!
//! This crate only converts between Python/numpy and the core and maps core errors to
//! Python exceptions; no physics lives here. Stepping releases the GIL. The public
//! Python API is defined in the `marl` package on top of this module (typed by
//! `marl/_core.pyi`).

mod batch;
mod control;
mod convert;
mod env;
mod errors;
mod infos;
mod robot;
mod trajectory;
mod workspace;

use cdpr::batch::env_seed;
use cdpr::outputs::{central_observation_dim, state_dim, OUTPUT_FIELDS};
use cdpr::{shipped, EnvOptions, ObservationLayout, RewardMode, TrajectoryKind};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{config_err, guard};

/// Seed of env `index` in a batch seeded `seed` (SplitMix64; see `cdpr::batch::env_seed`).
#[pyfunction(name = "env_seed")]
fn py_env_seed(seed: u64, index: usize) -> u64 {
    env_seed(seed, index)
}

#[pyfunction]
fn shipped_robots() -> Vec<&'static str> {
    shipped::names()
}

#[pyfunction]
fn shipped_robot_yaml(name: &str) -> PyResult<&'static str> {
    guard(|| shipped::yaml(name).map_err(config_err))
}

#[pyfunction]
fn trajectory_names() -> Vec<&'static str> {
    TrajectoryKind::NAMES.to_vec()
}

#[pyfunction]
fn reward_modes() -> Vec<&'static str> {
    RewardMode::NAMES.to_vec()
}

/// Validate an env's options (reward mode, trajectory, max_cycles) without building one.
#[pyfunction]
fn check_env_options(reward_mode: &str, trajectory: &str, max_cycles: i64) -> PyResult<()> {
    guard(|| EnvOptions::parse(reward_mode, trajectory, max_cycles, 0).map(|_| ()).map_err(config_err))
}

/// The robot-wide episode parameters, in order (the per-cable offsets follow them).
#[pyfunction]
fn episode_scalar_parameters() -> Vec<&'static str> {
    cdpr::randomize::SCALAR_PARAMETERS.to_vec()
}

/// Every `observation.layout` with its per-cable entries, in order.
#[pyfunction]
fn observation_layouts() -> Vec<(&'static str, Vec<&'static str>)> {
    ObservationLayout::ALL.iter().map(|layout| (layout.name(), layout.entries())).collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // marl.__version__: the workspace version the package is built with (Cargo.toml).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<robot::PyRobot>()?;
    m.add_class::<env::PyEnv>()?;
    m.add_class::<control::PyPidController>()?;
    m.add_function(wrap_pyfunction!(control::default_pid_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(control::pid_config, m)?)?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<batch::PyBatchGroup>()?;
    m.add_function(wrap_pyfunction!(py_env_seed, m)?)?;
    m.add("ConfigError", m.py().get_type::<errors::ConfigError>())?;
    m.add("EnvStateError", m.py().get_type::<errors::EnvStateError>())?;
    m.add("InternalError", m.py().get_type::<errors::InternalError>())?;
    m.add_function(wrap_pyfunction!(errors::_force_panic, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_robots, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_robot_yaml, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory_names, m)?)?;
    m.add_function(wrap_pyfunction!(reward_modes, m)?)?;
    m.add_function(wrap_pyfunction!(check_env_options, m)?)?;
    m.add_function(wrap_pyfunction!(observation_layouts, m)?)?;
    m.add_function(wrap_pyfunction!(episode_scalar_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::synthesize_insect_csv, m)?)?;
    m.add_function(wrap_pyfunction!(central_dims, m)?)?;
    m.add_function(wrap_pyfunction!(output_fields, m)?)?;
    m.add_function(wrap_pyfunction!(workspace::workspace_map, m)?)?;
    Ok(())
}

/// The core's outputs in table order (`cdpr::outputs`): name, dtype, shape (`scalar`,
/// `cable`, `point`, ...), whether the envs report it among the infos, and its doc.
#[pyfunction]
fn output_fields(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    OUTPUT_FIELDS
        .iter()
        .map(|field| {
            let dict = PyDict::new(py);
            dict.set_item("name", field.name)?;
            dict.set_item("dtype", field.dtype)?;
            dict.set_item("shape", field.shape.name())?;
            dict.set_item("info", field.info)?;
            let doc: Vec<&str> = field.doc.lines().map(str::trim).collect();
            dict.set_item("doc", doc.join(" "))?;
            Ok(dict)
        })
        .collect()
}

/// (central observation length, state length) for n cables and dof.
#[pyfunction]
fn central_dims(n: usize, dof: usize) -> (usize, usize) {
    (central_observation_dim(n, dof), state_dim(n, dof))
}
